"""Compiled (numba) residual vector and forward-difference Jacobian of the superellipsoid fit.

The same residuals as ``fitting._Problem.residuals_batch`` (the numpy
reference, thesis eq. 4.40 model; see the ``fitting`` module docstring for
each term), evaluated for one parameter vector in scalar loops: the numpy
version spends most of its time on the overhead of many small array
operations (about 270 hits x 10 parameter vectors per Jacobian). Ordering of
the residual vector: hits (N), free space (N_fs), silhouettes (N_sil, if any),
circular tie (1), depth prior (1), size prior (3, if enabled).

Free-space rays whose tested point has max_i |x_i / a_i| > 1 are outside
(Gamma > 1, so the signed distance is > 0 and the hinge min(0, d) is exactly
0): they are skipped. The Jacobian uses the same steps as the reference,
h_k = 1e-6 max(1, |theta_k|), and reuses the residual at theta.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _plane(x0, x1, x2, a0, a1, a2, e0, e1, e2):
    """(d, n0, n1, n2): the supporting-plane distance and unit normal of ``fitting._plane_distance``."""
    au0, au1, au2 = abs(x0 / a0), abs(x1 / a1), abs(x2 / a2)
    f0, f1, f2 = 2.0 * e0, 2.0 * e1, 2.0 * e2
    lu0 = math.log(max(au0, 1e-300))
    lu1 = math.log(max(au1, 1e-300))
    lu2 = math.log(max(au2, 1e-300))
    p0, p1, p2 = math.exp(f0 * lu0), math.exp(f1 * lu1), math.exp(f2 * lu2)
    gam = p0 + p1 + p2
    ew2 = (f0 * p0 + f1 * p1 + f2 * p2) / gam
    ls = math.log(gam) / ew2
    q0 = math.exp((f0 - 1.0) * (lu0 - ls))
    q1 = math.exp((f1 - 1.0) * (lu1 - ls))
    q2 = math.exp((f2 - 1.0) * (lu2 - ls))
    g0, g1, g2 = (f0 / a0) * q0, (f1 / a1) * q1, (f2 / a2) * q2
    gn = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    gx = f0 * q0 * au0 + f1 * q1 * au1 + f2 * q2 * au2
    n0 = math.copysign(g0 / gn, x0) if x0 != 0.0 else 0.0
    n1 = math.copysign(g1 / gn, x1) if x1 != 0.0 else 0.0
    n2 = math.copysign(g2 / gn, x2) if x2 != 0.0 else 0.0
    return (1.0 - math.exp(-ls)) * gx / gn, n0, n1, n2


@numba.njit(cache=True)
def residuals_one(th, pts, dirs, beam_mode, min_cos, steps, reach_m, fs_org, fs_dir, fs_tmax, closest,
                  fs_weight, sil_o, sil_d, sil_sigma, sil_weight, sil_hinge, tie_weight, view, sph_log, sph_sign,
                  depth_weight, depth_ref, log_prior_m, prior_sigma, sig, out, depth=True):
    """Fill ``out`` with the residual vector at ``th`` (9,) (see the module docstring for its layout).

    ``depth`` False leaves the depth-prior entry of ``out`` as it is (the Jacobian's centre, c and r
    columns: with a horizontal view the support function does not depend on them).
    """
    c0, c1, c2 = th[0], th[1], th[2]
    a0, a1, a2 = math.exp(th[3]), math.exp(th[4]), math.exp(th[5])
    cy, sy = math.cos(th[6]), math.sin(th[6])
    e0, e2 = th[7], th[8]
    n = pts.shape[0]
    for i in range(n):
        vx, vy, vz = pts[i, 0] - c0, pts[i, 1] - c1, pts[i, 2] - c2
        x0, x1, x2 = vx * cy + vy * sy, -vx * sy + vy * cy, vz
        d, m0, m1, m2 = _plane(x0, x1, x2, a0, a1, a2, e0, e0, e2)
        if beam_mode:
            bx, by, bz = dirs[i, 0], dirs[i, 1], dirs[i, 2]
            b0, b1, b2 = bx * cy + by * sy, -bx * sy + by * cy, bz
            tau = d / max(abs(b0 * m0 + b1 * m1 + b2 * m2), min_cos)
            lim = abs(tau) + reach_m
            for _ in range(steps - 1):
                d1, k0, k1, k2 = _plane(x0 + tau * b0, x1 + tau * b1, x2 + tau * b2, a0, a1, a2, e0, e0, e2)
                tau = tau + d1 / max(abs(b0 * k0 + b1 * k1 + b2 * k2), 0.05)
                tau = min(max(tau, -lim), lim)
            d = tau
        out[i] = d / sig
    k = n
    for i in range(fs_org.shape[0]):
        vx, vy, vz = fs_org[i, 0] - c0, fs_org[i, 1] - c1, fs_org[i, 2] - c2
        o0, o1, o2 = vx * cy + vy * sy, -vx * sy + vy * cy, vz
        bx, by, bz = fs_dir[i, 0], fs_dir[i, 1], fs_dir[i, 2]
        b0, b1, b2 = bx * cy + by * sy, -bx * sy + by * cy, bz
        if closest:
            u0, u1, u2 = o0 / a0, o1 / a1, o2 / a2
            w0, w1, w2 = b0 / a0, b1 / a1, b2 / a2
            t = -(u0 * w0 + u1 * w1 + u2 * w2) / (w0 * w0 + w1 * w1 + w2 * w2)
            t = min(max(t, 0.0), fs_tmax[i])
        else:
            t = fs_tmax[i]
        x0, x1, x2 = o0 + t * b0, o1 + t * b1, o2 + t * b2
        if abs(x0 / a0) > 1.0 or abs(x1 / a1) > 1.0 or abs(x2 / a2) > 1.0:
            out[k + i] = 0.0  # outside: d > 0, the hinge is exactly 0
            continue
        d, m0, m1, m2 = _plane(x0, x1, x2, a0, a1, a2, e0, e0, e2)
        out[k + i] = fs_weight * min(d, 0.0) / sig
    k += fs_org.shape[0]
    for i in range(sil_o.shape[0]):
        vx, vy, vz = sil_o[i, 0] - c0, sil_o[i, 1] - c1, sil_o[i, 2] - c2
        o0, o1, o2 = vx * cy + vy * sy, -vx * sy + vy * cy, vz
        bx, by, bz = sil_d[i, 0], sil_d[i, 1], sil_d[i, 2]
        b0, b1, b2 = bx * cy + by * sy, -bx * sy + by * cy, bz
        u0, u1, u2 = o0 / a0, o1 / a1, o2 / a2
        w0, w1, w2 = b0 / a0, b1 / a1, b2 / a2
        dd = w0 * w0 + w1 * w1 + w2 * w2
        tstar = -(u0 * w0 + u1 * w1 + u2 * w2) / dd
        h = 0.35 / math.sqrt(dd)
        t = tstar - h
        y0 = _plane(o0 + t * b0, o1 + t * b1, o2 + t * b2, a0, a1, a2, e0, e0, e2)[0]
        t = tstar
        y1 = _plane(o0 + t * b0, o1 + t * b1, o2 + t * b2, a0, a1, a2, e0, e0, e2)[0]
        t = tstar + h
        y2 = _plane(o0 + t * b0, o1 + t * b1, o2 + t * b2, a0, a1, a2, e0, e0, e2)[0]
        curv = y0 - 2 * y1 + y2
        ref = y1 - (y2 - y0) ** 2 / (8 * curv) if curv > 1e-12 else y1
        ymin = min(min(y0, y1), y2)
        ref = min(max(ref, ymin - 0.5 * abs(y2 - y0)), ymin)
        if sil_hinge:
            ref = min(ref, 0.0)
        out[k + i] = sil_weight * ref / sil_sigma[i]
    k += sil_o.shape[0]
    out[k] = tie_weight * (th[3] - th[4])
    if prior_sigma > 0:
        for j in range(3):
            out[k + 2 + j] = (th[3 + j] - log_prior_m) / prior_sigma
    if not depth:
        return
    # depth: support function along the horizontal view direction on the fixed sphere points
    w0, w1, w2 = view[0] * cy + view[1] * sy, -view[0] * sy + view[1] * cy, view[2]
    i0, i2 = 1.0 / e0, 1.0 / e2
    best = -math.inf
    for j in range(sph_log.shape[0]):
        v = sph_sign[j, 0] * math.exp(sph_log[j, 0] * i0) * a0 * w0 + sph_sign[j, 1] * math.exp(sph_log[j, 1] * i0) * a1 * w1
        if w2 != 0.0:
            v += sph_sign[j, 2] * math.exp(sph_log[j, 2] * i2) * a2 * w2
        if v > best:
            best = v
    out[k + 1] = depth_weight / 0.5 * math.log(2.0 * best / depth_ref)


@numba.njit(cache=True)
def jacobian_fd(th, r0, pts, dirs, beam_mode, min_cos, steps, reach_m, fs_org, fs_dir, fs_tmax, closest,
                fs_weight, sil_o, sil_d, sil_sigma, sil_weight, sil_hinge, tie_weight, view, sph_log, sph_sign,
                depth_weight, depth_ref, log_prior_m, prior_sigma, sig):
    """Forward-difference Jacobian (n_residuals, 9) around ``th`` with residual ``r0`` there."""
    m = r0.shape[0]
    jac = np.empty((m, 9))
    r = np.empty(m)
    th2 = th.copy()
    i_depth = pts.shape[0] + fs_org.shape[0] + sil_o.shape[0] + 1
    for k in range(9):
        hk = 1e-6 * max(1.0, abs(th[k]))
        th2[k] = th[k] + hk
        # the depth prior depends on a, b, yaw, p only (and c, r if the view is not horizontal)
        dep = view[2] != 0.0 or k == 3 or k == 4 or k == 6 or k == 7
        r[i_depth] = r0[i_depth]
        residuals_one(th2, pts, dirs, beam_mode, min_cos, steps, reach_m, fs_org, fs_dir, fs_tmax, closest,
                      fs_weight, sil_o, sil_d, sil_sigma, sil_weight, sil_hinge, tie_weight, view, sph_log,
                      sph_sign, depth_weight, depth_ref, log_prior_m, prior_sigma, sig, r, dep)
        th2[k] = th[k]
        for i in range(m):
            jac[i, k] = (r[i] - r0[i]) / hk
    return jac
