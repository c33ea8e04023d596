"""Compiled kernels of TrackManager's array mode (sensors.tracking.track_rows; numba, no fastmath).

The LOS-EKF tracks of a manager as rows of arrays: X (cap, 6) states [m, m/s], P (cap, 6, 6)
covariances, F (cap, 3) = (filter time, last update, creation) [s], I (cap, 3) = (updates, track id, sensor),
B (cap, 2) uint8 = (coasting, confirmed); rows 0..n-1 in use, in the order of the manager's entries. Each
kernel is a step of the manager's object path over those rows, built from the one-track kernels of
``sensors.tracking.kernels`` called in the same order with the same arguments, so the results are
the object path's bit for bit (tests/sensors/tracking/test_track_rows.py).
"""

from __future__ import annotations

import math
import sys

import numba
import numpy as np

from sensors.tracking.kernels import (
    cv_predict_into,
    gate_d2,
    los_update_into,
    mo1998_world_into,
    separate_pairs,
    spd_ok,
)
from uavsim import fastpath

# numba's on-disk cache keys each kernel on its own file: these kernels hold the one-track kernels of
# sensors.tracking.kernels compiled in, so a change there with this file untouched loads the old copies
# (touch this file, and uavsim/encounter/radar_tick.py, after editing them)


@numba.njit(cache=True)
def rows_predict(X, P, F, n, t, q):
    """``kalman.batch_predict`` of rows 0..n-1 to t [s] with PSD q, in place: ``cv_predict_into`` of
    each row with dt = t - F[i, 0] > 0, then F[i, 0] = t."""
    xn = np.empty(6)
    Pn = np.empty((6, 6))
    for i in range(n):
        dt = t - F[i, 0]
        if dt > 0.0:
            cv_predict_into(X[i], P[i], dt, q, xn, Pn)
            X[i] = xn
            P[i] = Pn
        F[i, 0] = t


@numba.njit(cache=True)
def rows_update_one(X, P, F, I, B, keep, n, t, val, cov, pos, rot, par):
    """``TrackManager._update_one`` of one SPHERICAL detection (val (3,), cov (3, 3), sensor pos (3,),
    rot (3, 3)) over LOS-EKF rows 0..n-1, count confirmation; par = (q, gate, exclusion gate, confirm
    updates, max coast, tentative max coast, tracker time before the batch). Validate (finite, r > 0,
    ``spd_ok``), predict every row to t (``rows_predict``), gate (``mo1998_world_into``, ``gate_d2``),
    take the cheapest gated row (the first of equal minima), mark the others coasting, update the taken
    one (``los_update_into``), then, unless a track is to start (no row taken, none within the exclusion
    gate), prune (``rows_prune``). Returns (best row, or -1 if a track is to start, or -3 if none is
    taken and none starts; the rows left; whether it pruned); (-2, n, False) with nothing changed if
    the detection fails validation (the caller's checks name it)."""
    r, az, el = val[0], val[1], val[2]
    if not (math.isfinite(r) and math.isfinite(az) and math.isfinite(el) and r > 0.0 and spd_ok(cov)):
        return -2, n, False
    rows_predict(X, P, F, n, t, par[0])
    sr, sa, se = math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1]), math.sqrt(cov[2, 2])
    z = np.empty(3)
    R = np.empty((3, 3))
    mo1998_world_into(r, az, el, sr, sa, se, pos, rot, z, R)
    best, best_d2 = -1, math.inf
    near = False
    for i in range(n):
        v = gate_d2(z, R, X[i], P[i])
        if v <= par[1] and v < best_d2:
            best, best_d2 = i, v
        if v <= par[2]:
            near = True
    for i in range(n):
        if i != best:
            B[i, 0] = True
    if best >= 0:
        rows_take(X, P, F, I, B, best, val, sr, sa, se, pos, rot, t, par[3])
    elif not near:
        return -1, n, False
    m = rows_prune(X, P, F, I, B, keep, n, max(par[6], t), par[4], par[5])
    return (best if best >= 0 else -3), m, True



@numba.njit(cache=True)
def rows_update_scan(X, P, F, I, B, keep, n, t, val, cov, pos, rot, par, d2, flag, dry):
    """``TrackManager._update_many`` of a radar scan of k SPHERICAL detections (val (k, 3), cov (k, 3, 3),
    sensor pos (k, 3), rot (k, 3, 3)) over LOS-EKF rows 0..n-1, count confirmation; par as
    ``rows_update_one``. Validate every detection (``radar_gate``'s checks), predict every row to t,
    convert and gate each pair (``radar_gate``'s arithmetic) into d2 (>= n, k). Where no two gated
    pairs compete (``separate_pairs`` status 0 or 1, ``gnn_associate``'s conflict-free case) set flag[j]:
    0 taken, 1 left within a row's exclusion gate, 2 left to start a track; update the pairs
    (``los_update_into``, the sigmas of ``radar_gate``), mark the other rows coasting and, if no track is
    to start, prune. With ``dry``, a scan with a track to start stops before its updates. Returns
    (status: 1 done, 2 the assignment needs the solver, 3 (dry) a track is to start, -2 a detection fails
    validation (nothing changed; 2 and 3: the rows predicted and d2 set, nothing else); rows left;
    whether it pruned)."""
    k = val.shape[0]
    for j in range(k):
        r, az, el = val[j, 0], val[j, 1], val[j, 2]
        if not (math.isfinite(r) and math.isfinite(az) and math.isfinite(el) and r > 0.0 and spd_ok(cov[j])):
            return -2, n, False
    rows_predict(X, P, F, n, t, par[0])
    z = np.empty((k, 3))
    R = np.empty((k, 3, 3))
    sig = np.empty((k, 3))
    for j in range(k):
        sr, sa, se = math.sqrt(cov[j, 0, 0]), math.sqrt(cov[j, 1, 1]), math.sqrt(cov[j, 2, 2])
        sig[j, 0], sig[j, 1], sig[j, 2] = sr, sa, se
        mo1998_world_into(val[j, 0], val[j, 1], val[j, 2], sr, sa, se, pos[j], rot[j], z[j], R[j])
    for i in range(n):
        for j in range(k):
            d2[i, j] = gate_d2(z[j], R[j], X[i], P[i])
    status, ti, dj = separate_pairs(d2[:n], par[1])
    if status == 2:
        return 2, n, False
    for j in range(k):
        flag[j] = 2
    for m in range(dj.shape[0]):
        flag[dj[m]] = 0
    start = False
    for j in range(k):   # (the exclusion test reads the gate's d2, taken before any update)
        if flag[j] == 2:
            for i in range(n):
                if d2[i, j] <= par[2]:
                    flag[j] = 1
                    break
            if flag[j] == 2:
                start = True
    if start and dry:
        return 3, n, False
    for i in range(n):
        B[i, 0] = True
    for m in range(ti.shape[0]):
        j = dj[m]
        rows_take(X, P, F, I, B, ti[m], val[j], sig[j, 0], sig[j, 1], sig[j, 2], pos[j], rot[j], t, par[3])
    if start:
        return 1, n, False
    return 1, rows_prune(X, P, F, I, B, keep, n, max(par[6], t), par[4], par[5]), True


@numba.njit(cache=True)
def rows_take(X, P, F, I, B, i, val, sr, sa, se, pos, rot, t, confirm):
    """Row i takes a SPHERICAL detection at t: ``ConvertedMeasurementFilter._update_los`` in place
    (``los_update_into``), its last update t, one update more, not coasting, confirmed at ``confirm``
    updates (the manager's bookkeeping of a taken detection)."""
    xn = np.empty(6)
    Pn = np.empty((6, 6))
    los_update_into(X[i], P[i], val, sr, sa, se, pos, rot, xn, Pn)
    X[i] = xn
    P[i] = Pn
    F[i, 1] = t
    I[i, 0] += 1
    B[i, 0] = False
    if I[i, 0] >= confirm:
        B[i, 1] = True


@numba.njit(cache=True)
def rows_prune(X, P, F, I, B, keep, n, t, max_coast, tentative_max_coast):
    """``TrackManager._prune`` of rows 0..n-1 at tracker time t: keep a row while t - its last update
    <= its limit (confirmed: max_coast, else tentative_max_coast), compacted in order; keep[:n] marks
    the rows kept. Returns the number kept."""
    m = 0
    for i in range(n):
        limit = max_coast if B[i, 1] else tentative_max_coast
        keep[i] = t - F[i, 1] <= limit
        if keep[i]:
            if m != i:
                X[m] = X[i]
                P[m] = P[i]
                F[m] = F[i]
                I[m] = I[i]
                B[m] = B[i]
            m += 1
    return m


@numba.njit(cache=True)
def rows_snapshot(X, P, F, B, n, t, q, confirmed_only, Xs, Ps, Ts, idx):
    """The states of ``TrackManager._snapshot`` for rows 0..n-1 (only the confirmed with
    confirmed_only): each at max(t, its filter time), predicted by ``cv_predict_into`` when that is
    later, else copied, into Xs[k], Ps[k] (time Ts[k]; idx[k] = i). Returns the number k written."""
    k = 0
    for i in range(n):
        if confirmed_only and not B[i, 1]:
            continue
        tt = max(t, F[i, 0])
        if tt > F[i, 0]:
            cv_predict_into(X[i], P[i], tt - F[i, 0], q, Xs[k], Ps[k])
        else:
            Xs[k] = X[i]
            Ps[k] = P[i]
        Ts[k] = tt
        idx[k] = i
        k += 1
    return k


def _probe():
    """Three rows, one of them stale: a detection, a scan, a prune and a snapshot (looked up through
    this module: the self-check runs it compiled and as Python)."""
    k = sys.modules[__name__]
    X = np.array([[50.0, 0.0, 0.0, -5.0, 0.0, 0.0], [60.0, 8.0, 1.0, -4.0, 1.0, 0.0], [90.0, -6.0, 0.0, 0.0, 0.0, 0.0]])
    P = np.stack([np.eye(6) * (1.0 + i) for i in range(3)])
    F = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, -2.0, -2.0]])
    I = np.array([[3, 1, 0], [1, 2, 1], [5, 3, 0]])
    B, keep = np.array([[0, 1], [0, 0], [1, 1]], np.uint8), np.zeros(3, np.uint8)
    par = np.array([1.0, 20.0, 60.0, 3.0, 1.5, 0.5, 0.0])
    cov = np.diag([0.07 ** 2, 3e-3 ** 2, 3e-3 ** 2])
    one = k.rows_update_one(X, P, F, I, B, keep, 3, 0.05, np.array([49.8, 0.0, 0.0]), cov, np.zeros(3), np.eye(3), par)
    d2, flag = np.zeros((3, 2)), np.zeros(2, np.int64)   # (zeros: the rows a kernel leaves unset compare equal)
    val = np.array([[60.5, 0.135, 0.015], [30.0, -0.5, 0.0]])
    scan = k.rows_update_scan(X, P, F, I, B, keep, one[1], 0.1, val, np.stack([cov, cov]), np.zeros((2, 3)),
                              np.stack([np.eye(3)] * 2), par, d2, flag, True)
    Xs, Ps, Ts, idx = np.zeros((3, 6)), np.zeros((3, 6, 6)), np.zeros(3), np.zeros(3, np.int64)
    n = k.rows_snapshot(X, P, F, B, scan[1], 0.2, 1.0, False, Xs, Ps, Ts, idx)
    return one, scan, d2, flag, X, P, F, I, B, n, Xs, Ps, Ts, idx


FAST = fastpath.kernel_family("tracking_rows", "the tracker's array mode (predict, gate, assign, update, prune of "
                              "LOS-EKF rows)", [__name__], _probe)
