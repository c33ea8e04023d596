"""The closed loop's radar tick in compiled code, run inside the physics loop (``uavsim.flight.loop_kernel``).

A radar tick of the closed loop measures (``Radar.measure``), drops returns with a non-positive range,
books the detections (``ClosedLoop._take``) and hands them to the tracker (``TrackManager.update``).
When the radar takes its common path (``Radar.measure``'s one kernel call, ``update_packed``) and the
tracker is in array mode (``sensors.tracking.track_rows``), every step of that tick but the booking
is a compiled kernel already; ``tick`` calls them in the same order on the same arrays, as a C
function (``numba.cfunc``) the physics loop calls at the radar's tick times (``Slot.R_TICK``):

1. the sensor pose at t (``body_rays.sensor_pose``, as ``SensorHook.pose_from_runner``);
2. the radar update (``radar_kernels.update_packed``, the noise pool read from the radar's index);
3. with detections: the tracker's update (``rows_update_one``, or ``rows_update_scan`` for a scan);
4. the detections kept as rows for Python's booking.

It returns 0, leaving the tick to Python, wherever the Python tick would do something else or more: a
pose outside the step, a pool that needs drawing, a non-positive range, a full row buffer, a tracker
batch that array mode does not take (older than a row; a scan with no rows, more than 16 returns or more
than 64 pairs), a track to start or a contested assignment (the rows then predicted to t and marked
coasting, which the Python tick redoes alike). The fan runs here (its movers put back as the Python tick
puts them back). An exception in its compiled code also returns 0 (what numba's cfunc returns): the
Python tick then raises it. ``sync`` then does, before anything else in
Python, what the tick leaves to Python: the radar's pool index, the tracker's time and rows, and the
booking of each tick's detections (the same Detection values, ``fast_detections``; ``ClosedLoop._take``).
The trajectories, tracks and records are the Python loop's bit for bit (tests/flight/test_loop_kernel.py
and tests/encounter/test_radar_tick.py).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numba import types

from sensors.detection import Frame, fast_detections
from sensors.devices.mjc import multi_ray
from sensors.devices.radar_kernels import (
    PACK,
    _f64p,
    _i32p,
    _i64p,
    _u8p,
    compact,
    fan_dirs,
    fan_finish,
    fan_init,
    fan_update,
    update_packed,
)
from sensors.tracking import kernels as tracking_kernels
from sensors.tracking import rows_kernels
from sensors.tracking.rows_kernels import rows_update_one, rows_update_scan
from uavsim.flight.body_rays import sensor_pose
from uavsim.world.raycast_kernels import restore_kernel

# numba's on-disk cache keys each kernel on its own file: the tick holds the radar's, the tracker rows' and the
# pose kernels compiled in, so a change of theirs with this file untouched loads the old copies (touch it)


class A:
    """Slots of the tick's int64 argument block (addresses, sizes, counters)."""
    PACK, TV, MOUNT, RBS, ROT, RAYS, OUT, POOL, N_POOL, POOL_I, NOISE, N_OBS, COV = range(13)
    X, P, F, I, B, KEEP, CAP, N_ROWS, PAR, FB, BUF, BUF_CAP, BUF_N = range(13, 26)
    # the fan's buffers (radar: S (9, m), res (m, 4); here: directions (81 m, 3), distances, geom ids) and the
    # detections compacted after it ((m, 3), (m,)); the fan's results counted (Radar.n_fallback)
    S_FAN, RES, FVEC, FDIST, FGID, VALS, TRUTH, N_FALLBACK = range(26, 34)
    SIZE = 36


# what the tick returns: done here, or the tick left to Python. 0 is the latter, because a cfunc whose
# compiled code raises returns 0 (numba prints the exception): Python then redoes the tick and raises it
_DONE, _PYTHON = 1, 0
W = 17   # a detection's row: t, (r, az, el), truth id, sensor position (3), rotation (9, row-major)
_BUF_ROWS = 256


# (numba reads module-level ints as constants, not class attributes)
_PACK_SIZE, _P_P, _P_R, _P_Z, _P_N_Z, _P_Z0, _P_NOISE = PACK.SIZE, PACK.P, PACK.R, PACK.Z, PACK.N_Z, PACK.Z0, PACK.NOISE
_P_M, _P_OWN, _P_K_XP, _P_XP, _P_K_XI, _P_XI, _P_S, _P_OUT, _P_TRUTH = (PACK.M, PACK.OWN, PACK.K_XP, PACK.XP, PACK.K_XI,
                                                                      PACK.XI, PACK.S, PACK.OUT, PACK.TRUTH)
_P_IA, _P_N, _P_O, _P_I, _P_F, _P_PAR, _P_GG, _P_SIG = PACK.IA, PACK.N, PACK.O, PACK.I, PACK.F, PACK.PAR, PACK.GG, PACK.SIG
(_A_PACK, _A_TV, _A_MOUNT, _A_RBS, _A_ROT, _A_RAYS, _A_OUT, _A_POOL, _A_N_POOL, _A_POOL_I, _A_NOISE, _A_N_OBS,
 _A_COV, _A_X, _A_P, _A_F, _A_I, _A_B, _A_KEEP, _A_CAP, _A_N_ROWS, _A_PAR, _A_FB, _A_BUF, _A_BUF_CAP,
 _A_BUF_N, _A_S_FAN, _A_RES, _A_FVEC, _A_FDIST, _A_FGID, _A_VALS, _A_TRUTH, _A_N_FALLBACK) = range(34)
_A_SIZE = A.SIZE


@numba.njit(cache=True)
def tick_body(a, t, t0, t1, qa, qb):  # pragma: no cover - compiled
    """The tick (module docstring) with its block ``a`` (int64, ``A``) and the step's end poses qa, qb (7,)."""
    mount, rbs = numba.carray(_f64p(a[_A_MOUNT]), (1, 8)), numba.carray(_f64p(a[_A_RBS]), (9,))
    rot, rays = numba.carray(_f64p(a[_A_ROT]), (9,)), numba.carray(_f64p(a[_A_RAYS]), (1, 6))
    out = numba.carray(_f64p(a[_A_OUT]), (12,))
    if sensor_pose(t, t0, t1, qa, qb, mount, rbs, rot, rays, out) != 0:
        return _PYTHON
    ar = numba.carray(_i64p(a[_A_PACK]), (_PACK_SIZE,))
    noise = a[_A_NOISE] != 0
    i0 = a[_A_POOL_I]
    if noise and i0 + 3 * a[_A_N_OBS] > a[_A_N_POOL]:
        return _PYTHON   # the pool needs drawing (Python: Radar._ready)
    pb, Rb = numba.carray(_f64p(ar[_P_P]), (3,)), numba.carray(_f64p(ar[_P_R]), (3, 3))
    for i in range(3):
        pb[i] = out[i]
        for j in range(3):
            Rb[i, j] = out[3 + 3 * i + j]
    tv = numba.carray(_f64p(a[_A_TV]), (1,))
    tv[0] = t
    ar[_P_Z], ar[_P_N_Z], ar[_P_Z0], ar[_P_NOISE] = a[_A_POOL], a[_A_N_POOL], i0, 1 if noise else 0
    n_c, n_los, n_fan = update_packed(ar, tv)
    m = ar[_P_M]
    if n_fan:   # Radar._fan_fallback, the movers put back, then Radar._tail (its noise drawn ahead: measure's check)
        n_res = _fan(ar, a, n_c, m, tv[0])
        if ar[_P_OWN] != 0:
            k = ar[_P_K_XP]
            restore_kernel(numba.carray(_f64p(ar[_P_XP]), (k, 3)), numba.carray(_f64p(ar[_P_XI]), (ar[_P_K_XI], 3)),
                           numba.carray(_f64p(ar[_P_S]), (2, k, 3)))
        I = numba.carray(_i64p(ar[_P_I]), (5, m))
        n_det = 0
        for c in range(n_c):
            if I[3, c] == 3:
                n_det += 1
        vb, tb = numba.carray(_f64p(a[_A_VALS]), (m, 3)), numba.carray(_i64p(a[_A_TRUTH]), (m,))
        if n_det:
            compact(n_c, I, numba.carray(_f64p(ar[_P_F]), (m, 17)), numba.carray(_f64p(a[_A_POOL]), (a[_A_N_POOL],)),
                    i0, numba.carray(_f64p(ar[_P_SIG]), (3,)), noise, vb, tb)
        status = _track(a, t, vb, tb, n_det, out, noise, i0)
        if status == _DONE:
            a[_A_N_FALLBACK] += n_res
        return status
    if n_los == 0:
        return _DONE
    return _track(a, t, numba.carray(_f64p(ar[_P_OUT]), (m, 3)), numba.carray(_i64p(ar[_P_TRUTH]), (m,)), n_los, out,
                  noise, i0)


@numba.njit(cache=True)
def _fan(ar, a, n_c, m, t):  # pragma: no cover - compiled
    """``Radar._fan_fallback`` (the same kernels; its rays cast by mj_multiRay at its C address, as the
    bindings cast them for ``RayCaster.fan_buffer``); returns the fan's results."""
    O, I = numba.carray(_f64p(ar[_P_O]), (ar[_P_N], 11)), numba.carray(_i64p(ar[_P_I]), (5, m))
    par, F = numba.carray(_f64p(ar[_P_PAR]), (11,)), numba.carray(_f64p(ar[_P_F]), (m, 17))
    p0, R = numba.carray(_f64p(ar[_P_P]), (3,)), numba.carray(_f64p(ar[_P_R]), (3, 3))
    S, res = numba.carray(_f64p(a[_A_S_FAN]), (9, m)), numba.carray(_f64p(a[_A_RES]), (m, 4))
    vec = numba.carray(_f64p(a[_A_FVEC]), (243 * m,))
    dist, gid = numba.carray(_f64p(a[_A_FDIST]), (81 * m,)), numba.carray(_i32p(a[_A_FGID]), (81 * m,))
    ia = numba.carray(_i64p(ar[_P_IA]), (6,))
    k = fan_init(n_c, O, I, p0, R, par, S)
    n_res = 0
    for stage in range(16):
        if not k:
            break
        fan_dirs(S, k, R, vec[:243 * k])
        multi_ray(ia[1], ia[2], ia[3], ar[_P_P], a[_A_FVEC], ar[_P_GG], ia[5], a[_A_FGID], a[_A_FDIST], 81 * k, par[1])
        k, n_res = fan_update(S, k, dist[:81 * k], gid[:81 * k], par, res, n_res, stage == 15)
    fan_finish(res, n_res, I, F)
    return n_res


@numba.njit(cache=True)
def _track(a, t, vb, tb, n_los, out, noise, i0):  # pragma: no cover - compiled
    """Steps 3-4 of the tick for its n_los detections vb (n, 3), truth ids tb: 0 done, 1 for Python."""
    if n_los == 0:
        return _DONE
    nb, cap_b = a[_A_BUF_N], a[_A_BUF_CAP]
    if nb + n_los > cap_b:
        return _PYTHON
    for j in range(n_los):
        if vb[j, 0] <= 0.0:
            return _PYTHON   # a non-positive range: Python drops and counts it
    cap, n = a[_A_CAP], a[_A_N_ROWS]
    X, P = numba.carray(_f64p(a[_A_X]), (cap, 6)), numba.carray(_f64p(a[_A_P]), (cap, 6, 6))
    F, I = numba.carray(_f64p(a[_A_F]), (cap, 3)), numba.carray(_i64p(a[_A_I]), (cap, 3))
    B, keep = numba.carray(_u8p(a[_A_B]), (cap, 2)), numba.carray(_u8p(a[_A_KEEP]), (cap,))
    par, fb = numba.carray(_f64p(a[_A_PAR]), (7,)), numba.carray(_f64p(a[_A_FB]), (1,))
    cov = numba.carray(_f64p(a[_A_COV]), (3, 3))
    if t < fb[0]:
        for i in range(n):
            if F[i, 0] > t:
                return _PYTHON   # older than a row: the object path judges it
    p0, R = out[0:3], out[3:12].reshape((3, 3))
    if n_los == 1:
        best, n_new, done = rows_update_one(X, P, F, I, B, keep, n, t, vb[0], cov, p0, R, par)
    else:
        if n == 0 or n_los > 16 or n * n_los > 64:
            return _PYTHON
        covs, pos, rots = np.empty((n_los, 3, 3)), np.empty((n_los, 3)), np.empty((n_los, 3, 3))
        for j in range(n_los):
            covs[j] = cov
            pos[j] = p0
            rots[j] = R
        d2, flag = np.empty((n, n_los)), np.empty(n_los, np.int64)
        status, n_new, done = rows_update_scan(X, P, F, I, B, keep, n, t, vb[:n_los], covs, pos, rots, par, d2, flag,
                                               True)
        done = done and status == 1
    if not done:
        return _PYTHON
    a[_A_N_ROWS] = n_new
    par[6] = max(par[6], t)
    fb[0] = max(fb[0], t)
    if noise:
        a[_A_POOL_I] = i0 + 3 * n_los
    buf = numba.carray(_f64p(a[_A_BUF]), (cap_b, W))
    for j in range(n_los):
        row = buf[nb + j]
        row[0] = t
        row[1], row[2], row[3] = vb[j, 0], vb[j, 1], vb[j, 2]
        row[4] = tb[j]
        for i in range(12):
            row[5 + i] = out[i]
    a[_A_BUF_N] = nb + n_los
    return _DONE


@numba.cfunc(types.int64(types.int64, types.float64, types.float64, types.float64, types.int64, types.int64),
             cache=True)
def _tick(a, t, t0, t1, qa, qb):  # pragma: no cover - compiled
    return tick_body(numba.carray(_i64p(a), (_A_SIZE,)), t, t0, t1, numba.carray(_f64p(qa), (7,)),
                     numba.carray(_f64p(qb), (7,)))


class RadarTick:
    """The compiled tick of one radar hook of a closed loop (``ready``, ``args``, ``sync``: what
    ``uavsim.flight.compiled_loop`` asks of a ``quiet_test["compiled_tick"]``)."""

    def __init__(self, loop: Any, hook: Any) -> None:
        self.loop, self.hook, self.radar = loop, hook, hook.sensor
        self.args = np.zeros(A.SIZE, np.int64)
        self.buf = np.zeros((_BUF_ROWS, W))
        self.fb = np.zeros(1)
        self._pool = self._pk = self._X = self._fan = self._pose_k = self._cov = None   # (what the block's
        # addresses point into, kept alive)
        self.n_booked = 0   # ticks with detections done here (booked by ``sync``)
        a = self.args
        for slot, arr in ((A.BUF, self.buf), (A.FB, self.fb), (A.COV, self.radar._cov)):
            if arr.dtype != np.float64 or not arr.flags["C_CONTIGUOUS"]:
                raise ValueError("RadarTick: a covariance or buffer array is not contiguous float64")
            a[slot] = arr.ctypes.data
        self._out = np.zeros(12)
        a[A.OUT], a[A.BUF_CAP] = self._out.ctypes.data, _BUF_ROWS
        self.address = _tick.address

    @staticmethod
    def applies(loop: Any, hook: Any) -> bool:
        """Whether a closed loop's sensor hook may tick here: a lone radar without latency or range rate,
        the tracker in array mode, no fusion stage and no rays fitter (they read each detection)."""
        from sensors.devices.radar import Radar

        sensor = getattr(hook, "sensor", None)
        return (type(sensor) is Radar and getattr(hook, "hooks", None) == [hook] and sensor.config.latency_s == 0.0
                and not sensor.config.gives_range_rate and loop.fusion is None and loop.rays is None
                and loop.tracker._rows is not None)

    def ready(self) -> int:
        """The tick's address with its block filled for this entry into the kernel, or 0 if it may not run
        now (the radar off its common path, the tracker out of array mode, a tracking fast path off: the
        tick is their compiled kernels). Addresses are written when their arrays change (``ndarray.ctypes``
        costs about a microsecond)."""
        radar, rows = self.radar, self.loop.tracker._rows
        fz, pk = radar._fused, radar._pack
        if rows is None or fz is None or pk is None or fz[1]._held or not radar.compiled_calls \
                or fz[0] is not self.hook.world or not (rows_kernels.FAST.is_on() and tracking_kernels.FAST.is_on()):
            return 0
        a, noise = self.args, radar.config.noise
        k = self.hook._pose_k   # (the mount's constants: made anew by SensorHook.remount)
        if k is not self._pose_k:
            for slot, arr in zip((A.MOUNT, A.RBS, A.ROT, A.RAYS), k):
                if arr.dtype != np.float64 or not arr.flags["C_CONTIGUOUS"]:
                    raise ValueError("RadarTick: the sensor hook's pose constants are not contiguous float64")
                a[slot] = arr.ctypes.data
            self._pose_k = k
        if radar._cov is not self._cov:
            self._cov, a[A.COV] = radar._cov, radar._cov.ctypes.data
        if pk is not self._pk:
            self._pk = pk
            a[A.PACK], a[A.TV], a[A.N_OBS], a[A.NOISE] = pk[0].ctypes.data, pk[4].ctypes.data, len(fz[3]), bool(noise)
            m = fz[5].shape[0]   # the radar's candidates at most (F (m, 17))
            S, res = radar._bufs[13], radar._bufs[14]
            if S.shape != (9, m) or res.shape != (m, 4) or not (S.flags["C_CONTIGUOUS"] and res.flags["C_CONTIGUOUS"]):
                raise ValueError("RadarTick: the radar's fan buffers are not (9, m) and (m, 4) contiguous")
            self._fan = (S, res, np.zeros(243 * m), np.zeros(81 * m), np.zeros(81 * m, np.int32), np.zeros((m, 3)),
                         np.zeros(m, np.int64))
            for slot, arr in zip((A.S_FAN, A.RES, A.FVEC, A.FDIST, A.FGID, A.VALS, A.TRUTH), self._fan):
                a[slot] = arr.ctypes.data
        pool = radar._pool if noise else fz[-1]
        if pool is not self._pool:   # (the pack points at it too, as Radar.measure points it: held_pool)
            self._pool = pk[5][0] = pool
            a[A.POOL], a[A.N_POOL] = pool.ctypes.data, len(pool)
            pk[0][PACK.Z], pk[0][PACK.N_Z] = a[A.POOL], a[A.N_POOL]
        a[A.POOL_I] = radar._pool_i if noise else 0
        if rows.X is not self._X:   # (the rows' arrays are made anew together when they grow)
            self._X = rows.X
            a[A.X], a[A.P], a[A.F], a[A.I] = (rows.X.ctypes.data, rows.P.ctypes.data, rows.F.ctypes.data,
                                              rows.I.ctypes.data)
            a[A.B], a[A.KEEP], a[A.PAR] = rows.B.ctypes.data, rows.keep.ctypes.data, rows.par.ctypes.data
            a[A.CAP] = rows.X.shape[0]
        a[A.N_ROWS] = rows.n
        rows.par[6] = self.loop.tracker.t_s
        self.fb[0] = rows.t_max
        return self.address

    def sync(self) -> None:
        """After the kernel returns: the radar's pool index, the tracker's time and rows, and the booking of
        the detections of the ticks done (``ClosedLoop._take``, per tick in order)."""
        a, loop = self.args, self.loop
        if self.radar.config.noise:
            self.radar._pool_i = int(a[A.POOL_I])
        if a[A.N_FALLBACK]:
            self.radar.n_fallback += int(a[A.N_FALLBACK])
            a[A.N_FALLBACK] = 0
        rows = loop.tracker._rows
        rows.n, loop.tracker.t_s, rows.t_max = int(a[A.N_ROWS]), float(rows.par[6]), float(self.fb[0])
        nb = int(a[A.BUF_N])
        if not nb:
            return
        a[A.BUF_N] = 0
        block = self.buf[:nb]
        ts = block[:, 0].tolist()
        name, cov, take = self.radar.config.name, self.radar._cov, loop._take
        i = 0
        while i < nb:
            j = i + 1
            while j < nb and ts[j] == ts[i]:
                j += 1
            pose = block[i, 5:17].copy()
            self.n_booked += 1
            take(fast_detections(ts[i], name, Frame.SPHERICAL, block[i:j, 1:4].copy(), cov, pose[:3],
                                 pose[3:].reshape(3, 3), None, [int(v) for v in block[i:j, 4].tolist()]))
            i = j

