"""Compiled one-track kernels of the tracker's hot path (numba, no fastmath).

Each kernel is the plain scalar-loop form of a reference written with
broadcasting numpy elsewhere; tests/test_tracking_kernels.py checks each
against its reference to ~1e-12:

- ``cv_predict``: kalman.predict (F P F^T + Q, eqs 4.4-4.5 in 3-D);
- ``cv_predict_into``, ``los_update_into``, ``mo1998_world_into``: the same kernels writing into
  arrays the caller made (cheaper from Python than returned arrays);
- ``los_update``: los_ekf.angle_update then los_ekf.range_update;
- ``mo1998_world``: converted.mo1998 rotated to the world (world_conversion);
- ``gate_d2``: nu^T (P_pp + R)^-1 nu of a Cartesian position measurement;
- ``spd_ok``: validation.check_spd's finite, symmetric and Cholesky tests;
- ``cv_predict_many``, ``separate_pairs``: cv_predict of k tracks; the GNN's conflict-free case;
- ``radar_gate``: a radar scan's validation, ``mo1998_world`` and ``gate_d2`` against k tracks in one call.

All return new arrays (the inputs are not modified). Compiled on first use
and cached on disk (cache=True). Callers pass outside arrays (a
detection's) through ``c64`` so that each kernel is built for one layout
only (C-contiguous, writable float64); a filter's own x and P always are
(another layout would only compile another specialisation, same results).
"""

from __future__ import annotations

import math
import sys

import numba
import numpy as np

from uavsim import fastpath

_F64, _NDARRAY = np.dtype(np.float64), np.ndarray


def c64(a) -> np.ndarray:
    """``a`` itself if it is a C-contiguous writable float64 array, else a copy that is."""
    if type(a) is _NDARRAY and a.dtype is _F64:   # the common case, one flags object
        fl = a.flags
        if fl.c_contiguous and fl.writeable:
            return a
    if isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C")


@numba.njit(cache=True)
def cv_predict(x, P, dt, q):
    """(x (6,), P (6, 6)) predicted over dt [s] with white-noise-acceleration PSD q [m^2/s^3]."""
    xn = np.empty(6)
    Pn = np.empty((6, 6))
    cv_predict_into(x, P, dt, q, xn, Pn)
    return xn, Pn


@numba.njit(cache=True)
def cv_predict_into(x, P, dt, q, xn, Pn):
    """``cv_predict`` written into xn (6,) and Pn (6, 6) (new arrays, no alias of x or P): the callers
    from Python make them, as numba's boxing of each returned array costs ~0.7 us."""
    dt2 = dt * dt
    for i in range(3):
        xn[i] = x[i] + dt * x[i + 3]
        xn[i + 3] = x[i + 3]
        for j in range(3):
            # F P F^T by blocks, F = [[I, dt I], [0, I]]; symmetric if P is.
            Pn[i, j] = P[i, j] + dt * (P[i + 3, j] + P[i, j + 3]) + dt2 * P[i + 3, j + 3]
            Pn[i, j + 3] = P[i, j + 3] + dt * P[i + 3, j + 3]
            Pn[i + 3, j] = P[i + 3, j] + dt * P[i + 3, j + 3]
            Pn[i + 3, j + 3] = P[i + 3, j + 3]
    for i in range(3):
        Pn[i, i] += q * dt * dt2 / 3.0
        Pn[i, i + 3] += q * dt2 / 2.0
        Pn[i + 3, i] += q * dt2 / 2.0
        Pn[i + 3, i + 3] += q * dt


@numba.njit(cache=True)
def _symmetrise(P):
    for i in range(6):
        for j in range(i + 1, 6):
            m = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = m
            P[j, i] = m


@numba.njit(cache=True)
def los_update(x, P, z, sr, sa, se, pos, rot):
    """Line-of-sight EKF update of one track (los_ekf.los_update): angles, then second-order range.

    x (6,), P (6, 6) [m, m/s]; z = (r [m], az, el [rad]), (sr [m], sa, se [rad]) their sigmas;
    pos (3,) [m] and rot (3, 3) the world-from-sensor pose. Returns (x+, P+).
    """
    xn = np.empty(6)
    Pn = np.empty((6, 6))
    los_update_into(x, P, z, sr, sa, se, pos, rot, xn, Pn)
    return xn, Pn


@numba.njit(cache=True)
def los_update_into(x, P, z, sr, sa, se, pos, rot, xn, Pn):
    """``los_update`` written into xn (6,) and Pn (6, 6) (new arrays, no alias of the inputs)."""
    # Angles: EKF update with the (az, el) rows.
    d0, d1, d2 = x[0] - pos[0], x[1] - pos[1], x[2] - pos[2]
    xs = rot[0, 0] * d0 + rot[1, 0] * d1 + rot[2, 0] * d2
    ys = rot[0, 1] * d0 + rot[1, 1] * d1 + rot[2, 1] * d2
    zs = rot[0, 2] * d0 + rot[1, 2] * d1 + rot[2, 2] * d2
    rho2 = xs * xs + ys * ys
    rho = math.sqrt(rho2)
    r2 = rho2 + zs * zs
    nu_a = z[1] - math.atan2(ys, xs)
    nu_a = (nu_a + math.pi) % (2.0 * math.pi) - math.pi
    nu_e = z[2] - math.atan2(zs, rho)
    J = np.empty((2, 3))
    J[0, 0], J[0, 1], J[0, 2] = -ys / rho2, xs / rho2, 0.0
    J[1, 0], J[1, 1], J[1, 2] = -xs * zs / (r2 * rho), -ys * zs / (r2 * rho), rho / r2
    Hp = np.empty((2, 3))  # J rot^T
    for a in range(2):
        for k in range(3):
            Hp[a, k] = J[a, 0] * rot[k, 0] + J[a, 1] * rot[k, 1] + J[a, 2] * rot[k, 2]
    PHt = np.empty((6, 2))
    for i in range(6):
        for a in range(2):
            PHt[i, a] = P[i, 0] * Hp[a, 0] + P[i, 1] * Hp[a, 1] + P[i, 2] * Hp[a, 2]
    s00 = Hp[0, 0] * PHt[0, 0] + Hp[0, 1] * PHt[1, 0] + Hp[0, 2] * PHt[2, 0] + sa * sa
    s01 = Hp[0, 0] * PHt[0, 1] + Hp[0, 1] * PHt[1, 1] + Hp[0, 2] * PHt[2, 1]
    s10 = Hp[1, 0] * PHt[0, 0] + Hp[1, 1] * PHt[1, 0] + Hp[1, 2] * PHt[2, 0]
    s11 = Hp[1, 0] * PHt[0, 1] + Hp[1, 1] * PHt[1, 1] + Hp[1, 2] * PHt[2, 1] + se * se
    det = s00 * s11 - s01 * s10
    i00, i01, i10, i11 = s11 / det, -s01 / det, -s10 / det, s00 / det
    K = np.empty((6, 2))
    for i in range(6):
        K[i, 0] = PHt[i, 0] * i00 + PHt[i, 1] * i10
        K[i, 1] = PHt[i, 0] * i01 + PHt[i, 1] * i11
        xn[i] = x[i] + (K[i, 0] * nu_a + K[i, 1] * nu_e)
    for i in range(6):
        for j in range(6):
            Pn[i, j] = P[i, j] - (K[i, 0] * PHt[j, 0] + K[i, 1] * PHt[j, 1])
    _symmetrise(Pn)
    # Range, second order, gain along the line of sight (los_ekf.range_update).
    e0, e1, e2 = xn[0] - pos[0], xn[1] - pos[1], xn[2] - pos[2]
    r = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    u = np.empty(3)
    u[0], u[1], u[2] = e0 / r, e1 / r, e2 / r
    PH = np.empty(6)  # P H^T with H = [u 0]
    for i in range(6):
        PH[i] = Pn[i, 0] * u[0] + Pn[i, 1] * u[1] + Pn[i, 2] * u[2]
    uPu = u[0] * PH[0] + u[1] * PH[1] + u[2] * PH[2]
    tr = Pn[0, 0] + Pn[1, 1] + Pn[2, 2]
    pp = 0.0  # sum of squares of P_perp = Pi P_pp Pi, Pi = I - u u^T
    for i in range(3):
        for j in range(3):
            v = Pn[i, j] - u[i] * PH[j] - PH[i] * u[j] + uPu * u[i] * u[j]
            pp += v * v
    nu_r = z[0] - (r + 0.5 * (tr - uPu) / r)
    S = uPu + (sr * sr + 0.5 * pp / (r * r))
    kp = uPu / S
    kv = (u[0] * PH[3] + u[1] * PH[4] + u[2] * PH[5]) / S
    Kp = np.empty(6)
    for i in range(3):
        Kp[i] = u[i] * kp
        Kp[i + 3] = u[i] * kv
    for i in range(6):
        xn[i] += Kp[i] * nu_r
    # Joseph form (I - K'H) P (I - K'H)^T + var K'K'^T, expanded.
    for i in range(6):
        for j in range(6):
            Pn[i, j] = Pn[i, j] - Kp[i] * PH[j] - PH[i] * Kp[j] + S * Kp[i] * Kp[j]
    _symmetrise(Pn)


@numba.njit(cache=True)
def _moments(R2, A1c, A1s, A2c, A2s, E2c, E2s):
    """Entries (xx, yy, zz, xy, xz, yz) of converted._moments."""
    ce2 = 0.5 * (1.0 + E2c)
    return (R2 * 0.5 * (1.0 + A2c) * ce2, R2 * 0.5 * (1.0 - A2c) * ce2, R2 * 0.5 * (1.0 - E2c),
            R2 * 0.5 * A2s * ce2, R2 * 0.5 * A1c * E2s, R2 * 0.5 * A1s * E2s)


@numba.njit(cache=True)
def mo1998_world(r, az, el, sr, sa, se, pos, rot):
    """Mo 1998 converted point and covariance (converted.mo1998) rotated to the world: (z (3,) [m], R (3, 3) [m^2])."""
    z = np.empty(3)
    R = np.empty((3, 3))
    mo1998_world_into(r, az, el, sr, sa, se, pos, rot, z, R)
    return z, R


@numba.njit(cache=True)
def mo1998_world_into(r, az, el, sr, sa, se, pos, rot, z, R):
    """``mo1998_world`` written into z (3,) and R (3, 3) (new arrays)."""
    la, le = math.exp(-0.5 * sa * sa), math.exp(-0.5 * se * se)
    sxy, sz = 1.0 / (la * le), 1.0 / le
    ca, s_a, ce, s_e = math.cos(az), math.sin(az), math.cos(el), math.sin(el)
    c2a, s2a, c2e, s2e = math.cos(2 * az), math.sin(2 * az), math.cos(2 * el), math.sin(2 * el)
    zs = np.empty(3)
    zs[0], zs[1], zs[2] = sxy * r * ce * ca, sxy * r * ce * s_a, sz * r * s_e
    la2, le2 = la * la, le * le
    la4, le4 = la2 * la2, le2 * le2
    la8, le8 = la4 * la4, le4 * le4
    r2, sr2 = r * r, sr * sr
    m = _moments(r2 + sr2 + sr2, la2 * ca, la2 * s_a, la8 * c2a, la8 * s2a, le8 * c2e, le8 * s2e)
    p = _moments(r2 + sr2, la * ca, la * s_a, la4 * c2a, la4 * s2a, le4 * c2e, le4 * s2e)
    Rs = np.empty((3, 3))
    Rs[0, 0] = sxy * sxy * m[0] - p[0]
    Rs[1, 1] = sxy * sxy * m[1] - p[1]
    Rs[2, 2] = sz * sz * m[2] - p[2]
    Rs[0, 1] = Rs[1, 0] = sxy * sxy * m[3] - p[3]
    Rs[0, 2] = Rs[2, 0] = sxy * sz * m[4] - p[4]
    Rs[1, 2] = Rs[2, 1] = sxy * sz * m[5] - p[5]
    for i in range(3):
        z[i] = pos[i] + (rot[i, 0] * zs[0] + rot[i, 1] * zs[1] + rot[i, 2] * zs[2])
    T = np.empty((3, 3))  # rot Rs
    for i in range(3):
        for j in range(3):
            T[i, j] = rot[i, 0] * Rs[0, j] + rot[i, 1] * Rs[1, j] + rot[i, 2] * Rs[2, j]
    for i in range(3):  # R = rot Rs rot^T, symmetric by construction
        for j in range(i, 3):
            R[i, j] = T[i, 0] * rot[j, 0] + T[i, 1] * rot[j, 1] + T[i, 2] * rot[j, 2]
            R[j, i] = R[i, j]


@numba.njit(cache=True)
def gate_d2(z, R, x, P):
    """Squared Mahalanobis distance nu^T S^-1 nu, nu = z - x[:3], S = P[:3, :3] + R (3x3 adjugate inverse)."""
    a, b, c = P[0, 0] + R[0, 0], P[0, 1] + R[0, 1], P[0, 2] + R[0, 2]
    d, e, f = P[1, 0] + R[1, 0], P[1, 1] + R[1, 1], P[1, 2] + R[1, 2]
    g, h, i = P[2, 0] + R[2, 0], P[2, 1] + R[2, 1], P[2, 2] + R[2, 2]
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    rdet = 1.0 / (a * A + b * B + c * C)
    n0, n1, n2 = z[0] - x[0], z[1] - x[1], z[2] - x[2]
    w0 = A * n0 + (c * h - b * i) * n1 + (b * f - c * e) * n2
    w1 = B * n0 + (a * i - c * g) * n1 + (c * d - a * f) * n2
    w2 = C * n0 + (b * g - a * h) * n1 + (a * e - b * d) * n2
    return (n0 * w0 + n1 * w1 + n2 * w2) * rdet


@numba.njit(cache=True)
def spd_ok(c):
    """True if the square matrix c is finite, symmetric to 1e-9 max(1, max |c|) and has a Cholesky factor."""
    n = c.shape[0]
    m = 1.0
    for i in range(n):
        for j in range(n):
            v = c[i, j]
            if not math.isfinite(v):
                return False
            m = max(m, abs(v))
    tol = 1e-9 * m
    for i in range(n):
        for j in range(i + 1, n):
            if abs(c[i, j] - c[j, i]) > tol:
                return False
    L = np.zeros((n, n))  # Cholesky-Banachiewicz on the lower triangle (LAPACK's test: every pivot > 0)
    for i in range(n):
        for j in range(i + 1):
            s = c[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if not s > 0.0:
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    return True


@numba.njit(cache=True)
def radar_gate(val, cov, pos, rot, X, P):
    """A radar scan against Cartesian tracks: each detection validated (finite, r > 0, ``spd_ok``),
    converted (``mo1998_world``) and gated (``gate_d2``) against each track, the same arithmetic as
    those kernels one by one. val (n, 3), cov (n, 3, 3), pos (n, 3), rot (n, 3, 3) of the detections;
    X (k, 6), P (k, 6, 6) of the tracks. Returns (ok, z (n, 3), R (n, 3, 3), sigmas (n, 3), d2 (k, n));
    ok False (the rest unset) if any detection fails validation (the caller's checks name it)."""
    n, k = val.shape[0], X.shape[0]
    z = np.empty((n, 3))
    R = np.empty((n, 3, 3))
    sig = np.empty((n, 3))
    d2 = np.empty((k, n))
    for j in range(n):
        r, az, el = val[j, 0], val[j, 1], val[j, 2]
        if not (math.isfinite(r) and math.isfinite(az) and math.isfinite(el) and r > 0.0 and spd_ok(cov[j])):
            return False, z, R, sig, d2
        sr, sa, se = math.sqrt(cov[j, 0, 0]), math.sqrt(cov[j, 1, 1]), math.sqrt(cov[j, 2, 2])
        sig[j, 0], sig[j, 1], sig[j, 2] = sr, sa, se
        zj, Rj = mo1998_world(r, az, el, sr, sa, se, pos[j], rot[j])
        z[j] = zj
        R[j] = Rj
    for i in range(k):
        for j in range(n):
            d2[i, j] = gate_d2(z[j], R[j], X[i], P[i])
    return True, z, R, sig, d2


@numba.njit(cache=True)
def cv_predict_many(X, P, dt, q):
    """``cv_predict`` of k tracks (X (k, 6), P (k, 6, 6), dt (k,) [s], q (k,)), the same arithmetic
    track by track; a track with dt <= 0 is copied unchanged."""
    Xn = X.copy()
    Pn = P.copy()
    for i in range(X.shape[0]):
        if dt[i] > 0.0:
            xn, pn = cv_predict(X[i], P[i], dt[i], q[i])
            Xn[i] = xn
            Pn[i] = pn
    return Xn, Pn


@numba.njit(cache=True)
def separate_pairs(d2, gate):
    """The allowed pairs (d2 <= gate) of a gated cost matrix when no two share a row or a column and
    each is strictly inside the gate: (1, rows, cols) in row order; (0, ...) when none is allowed;
    (2, ...) otherwise (the assignment needs the solver)."""
    n_t, n_d = d2.shape
    col_used = np.zeros(n_d, np.bool_)
    rows = np.empty(min(n_t, n_d), np.int64)
    cols = np.empty(min(n_t, n_d), np.int64)
    m = 0
    for i in range(n_t):
        row_used = False
        for j in range(n_d):
            v = d2[i, j]
            if v <= gate and math.isfinite(v):
                if row_used or col_used[j] or not v < gate:
                    return 2, rows[:0], cols[:0]
                row_used = True
                col_used[j] = True
                rows[m] = i
                cols[m] = j
                m += 1
    return (1 if m else 0), rows[:m], cols[:m]


def warm_up() -> None:
    """Load (on a fresh machine: compile, ~2.5 s once, then cached) every kernel above.

    Their first call in a process costs ~0.4 s of loading from the on-disk cache; a caller that
    times the tracker (the closed loop) can call this once at set-up so no update is charged for it.
    """
    x, P, v3, m3 = np.zeros(6), np.eye(6), np.array([50.0, 0.0, 0.0]), np.eye(3)
    cv_predict(x, P, 0.01, 1.0)
    los_update(np.array([50.0, 0.0, 0.0, 0.0, 0.0, 0.0]), P, v3, 0.07, 1e-3, 1e-3, np.zeros(3), m3)
    mo1998_world(50.0, 0.0, 0.0, 0.07, 1e-3, 1e-3, np.zeros(3), m3)
    gate_d2(v3, m3, x, P)
    spd_ok(m3)
    cv_predict_many(x[None, :], P[None, :, :], np.array([0.01]), np.array([1.0]))
    separate_pairs(np.zeros((2, 2)), 1.0)
    radar_gate(v3[None, :], m3[None, :, :], np.zeros((1, 3)), m3[None, :, :], x[None, :], P[None, :, :])


def _probe():
    """Every kernel on a small, non-trivial input (looked up through this module: the self-check
    runs it compiled and as Python)."""
    k = sys.modules[__name__]
    rng = np.random.default_rng(7)
    a = rng.normal(size=(6, 6))
    P = a @ a.T + 6.0 * np.eye(6)
    x = np.array([52.0, 3.0, -2.0, -9.0, 1.5, 0.4])
    rot = np.array([[0.8, -0.6, 0.0], [0.6, 0.8, 0.0], [0.0, 0.0, 1.0]])
    z = np.array([53.0, 0.07, -0.04])
    m, R = k.mo1998_world(53.0, 0.07, -0.04, 0.07, 2e-3, 3e-3, np.array([1.0, 2.0, 3.0]), rot)
    cov = np.diag([0.07 ** 2, 2e-3 ** 2, 3e-3 ** 2])[None, :, :]
    return (k.cv_predict(x, P, 0.011, 2.0), k.los_update(x, P, z, 0.07, 2e-3, 3e-3, np.array([1.0, 2.0, 3.0]), rot),
            m, R, k.gate_d2(m, R, x, P), k.spd_ok(P), k.spd_ok(-P),
            k.cv_predict_many(np.stack([x, x]), np.stack([P, P]), np.array([0.011, 0.0]), np.array([2.0, 1.0])),
            k.separate_pairs(np.array([[1.0, 9.0], [9.0, 2.0]]), 3.0), k.separate_pairs(np.array([[1.0, 2.0]]), 3.0),
            k.radar_gate(z[None, :], cov, np.array([[1.0, 2.0, 3.0]]), rot[None, :, :], x[None, :], P[None, :, :]),
            _into(k.cv_predict_into, (x, P, 0.013, 2.0), (6,)),
            _into(k.los_update_into, (x, P, z, 0.07, 2e-3, 3e-3, np.array([1.0, 2.0, 3.0]), rot), (6,)),
            _into(k.mo1998_world_into, (53.0, 0.07, -0.04, 0.07, 2e-3, 3e-3, np.zeros(3), rot), (3,)))


def _into(kernel, args, n):
    """An ``*_into`` kernel's outputs (a vector of shape n and its square matrix) on ``args``."""
    v, m = np.empty(n), np.empty(n + n)
    kernel(*args, v, m)
    return v, m


FAST = fastpath.kernel_family("tracking", "the tracker's predict, LOS-EKF update, conversion, gate and SPD kernels",
                              [__name__], _probe)
