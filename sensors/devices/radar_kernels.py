"""Compiled per-obstacle loops of one radar update (sensors.devices.radar.Radar.measure).

Plain scalar loops over preallocated arrays, ``numba.njit(cache=True)``, no
fastmath: the same IEEE operations as the reference float code
(``Radar.measure_reference``). The MuJoCo calls stay in Python between them
(one mj_geomDistance per candidate, one mj_multiRay for the line of sight).
Few arguments per kernel (a call costs ~40 ns per argument), so the
buffers are packed:

- O (n_obstacles, 11) per obstacle: A (0:3), V (3:6) of p(t) = A + V t [m, m/s],
  bounding radius (6) [m], line-of-sight tolerance (7) [m], centre at t (8:11) [m].
- I (5, m) int64: candidate obstacle index (0), its geom id (1), line-of-sight
  ray -> candidate (2), candidate status (3: 0 out of range, 1 line of sight to
  check, 2 needs the fan, 3 detected), geom id of every obstacle (4).
- F (m, 17) per candidate: mj_geomDistance's return (0), its fromto (1:7),
  per line-of-sight ray j: range and sensor-axes unit direction (7:11), per
  candidate: (range, az, el) (11:14) and sensor-axes unit direction (14:17).
- par: min range, max range, cone half-angle (< 0: none), half FOV h, v (+1e-12),
  distmax of mj_geomDistance, the fan's constants (below), mjMAXVAL (10).
"""

from __future__ import annotations

import math

import numba
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from sensors.devices.mjc import geom_distance, multi_ray
from uavsim.world.raycast_kernels import hold_kernel, restore_kernel

__all__ = ["cull", "line_of_sight", "confirm", "compact", "fan_init", "fan_dirs", "fan_update", "fan_finish",
           "update", "update_packed", "PACK"]


@numba.njit(cache=True)
def cull(t, O, I, par, p, R, probe, probe_saved, hold, xp, xi, S, AVO):  # pragma: no cover - compiled
    """Centres at t of all obstacles; the candidates whose bounding sphere reaches into the
    range interval and the cone about the boresight R[:, 0]; if there are any, the probe geom
    saved and moved to p and, if ``hold``, the movers placed at t (``RayCaster.hold_parts``).
    Returns the number of candidates."""
    rmin, rmax, cone = par[0], par[1], par[2]
    px, py, pz = p[0], p[1], p[2]
    n_c = 0
    for i in range(O.shape[0]):
        cx = O[i, 0] + O[i, 3] * t
        cy = O[i, 1] + O[i, 4] * t
        cz = O[i, 2] + O[i, 5] * t
        O[i, 8], O[i, 9], O[i, 10] = cx, cy, cz
        rx, ry, rz = cx - px, cy - py, cz - pz
        d = math.sqrt(rx * rx + ry * ry + rz * rz)
        r = O[i, 6]
        if d - r > rmax or d + r < rmin:
            continue
        if cone >= 0.0 and d > r:
            c = max(-1.0, min(1.0, (rx * R[0, 0] + ry * R[1, 0] + rz * R[2, 0]) / d))
            if math.acos(c) > cone + math.asin(min(r / d, 1.0)):
                continue
        I[0, n_c] = i
        I[1, n_c] = I[4, i]
        n_c += 1
    if n_c:
        for c in range(3):
            probe_saved[c] = probe[c]
            probe[c] = p[c]
        if hold:
            hold_kernel(xp, xi, S, AVO, t)
    return n_c


@numba.njit(cache=True)
def line_of_sight(n_c, O, I, F, par, p, R, vec, probe, probe_saved):  # pragma: no cover - compiled
    """Steps 1-2 of the radar: from the nearest points, the line-of-sight unit directions (to
    vec, flat) of the candidates in range and in the FOV; the others out of range (status 0) or
    to the fan (2). Puts the probe back. Returns the number of line-of-sight rays."""
    for c in range(3):
        probe[c] = probe_saved[c]
    rmin, rmax, hh, hv, dm = par[0], par[1], par[3], par[4], par[5]
    px, py, pz = p[0], p[1], p[2]
    n = 0
    for k in range(n_c):
        qx, qy, qz = F[k, 4], F[k, 5], F[k, 6]
        dk = F[k, 0]
        if dk < dm:   # mj_geomDistance measures from the probe's surface: the range from p
            dk = math.sqrt((qx - px) * (qx - px) + (qy - py) * (qy - py) + (qz - pz) * (qz - pz))
        I[3, k] = 0
        if dk > rmax:
            continue
        if dk < rmin or dk <= 0.0:
            I[3, k] = 2
            continue
        i = I[0, k]
        if O[i, 7] > 1e-6:
            # a mesh: the nearest point is often a vertex, where a ray can slip between the
            # triangles; aim 1e-6 m towards the centre so the ray crosses a face's interior
            ex, ey, ez = O[i, 8] - qx, O[i, 9] - qy, O[i, 10] - qz
            en = math.sqrt(ex * ex + ey * ey + ez * ez)
            if en == 0.0:
                en = 1.0
            qx, qy, qz = qx + 1e-6 * ex / en, qy + 1e-6 * ey / en, qz + 1e-6 * ez / en
            dk = math.sqrt((qx - px) * (qx - px) + (qy - py) * (qy - py) + (qz - pz) * (qz - pz))
        ux, uy, uz = (qx - px) / dk, (qy - py) / dk, (qz - pz) / dk
        lx = R[0, 0] * ux + R[1, 0] * uy + R[2, 0] * uz   # sensor axes: R^T u
        ly = R[0, 1] * ux + R[1, 1] * uy + R[2, 1] * uz
        lz = R[0, 2] * ux + R[1, 2] * uy + R[2, 2] * uz
        if abs(math.atan2(ly, lx)) > hh or abs(math.asin(max(-1.0, min(1.0, lz)))) > hv:
            I[3, k] = 2
            continue
        I[3, k] = 1
        I[2, n] = k
        F[n, 7], F[n, 8], F[n, 9], F[n, 10] = dk, lx, ly, lz
        vec[3 * n], vec[3 * n + 1], vec[3 * n + 2] = ux, uy, uz
        n += 1
    return n


@numba.njit(cache=True)
def confirm(n_c, n_los, O, I, F, hit_d, hit_g, held, xp, xi, S, z, z0, sig, noise, out, truth):  # pragma: no cover
    """Step 2's check: a line-of-sight ray that hits its own obstacle first, within the tolerance
    of the nearest-point range, is the detection (range = the ray's hit on the surface, status 3);
    otherwise the fan (status 2). If none needs the fan: the movers put back (if ``held``) and
    the n_los detections compacted into out, truth (``compact``). Returns the number of
    candidates needing the fan."""
    for j in range(n_los):
        k = I[2, j]
        hd, dk = hit_d[j], F[j, 7]
        if hit_g[j] >= 0 and hit_g[j] == I[1, k] and abs(hd - dk) <= O[I[0, k], 7] + 1e-6 * dk:
            lx, ly, lz = F[j, 8], F[j, 9], F[j, 10]
            F[k, 11] = hd
            F[k, 12] = math.atan2(ly, lx)
            F[k, 13] = math.atan2(lz, math.hypot(lx, ly))
            F[k, 14], F[k, 15], F[k, 16] = lx, ly, lz
            I[3, k] = 3
        else:
            I[3, k] = 2
    n_fan = 0
    for k in range(n_c):
        if I[3, k] == 2:
            n_fan += 1
    if n_fan == 0:
        if held:
            restore_kernel(xp, xi, S)
        compact(n_c, I, F, z, z0, sig, noise, out, truth)
    return n_fan


@numba.njit(cache=True)
def compact(n_c, I, F, z, z0, sig, noise, out, truth):  # pragma: no cover - compiled
    """The detections in candidate order: out[j] = (r, az, el) (+ z[z0 + 3 j:z0 + 3 j + 3] * sig
    when noise: standard normals) and truth[j] = the obstacle index, for the candidates with status 3."""
    j = 0
    for k in range(n_c):
        if I[3, k] != 3:
            continue
        for c in range(3):
            out[j, c] = F[k, 11 + c] + z[z0 + 3 * j + c] * sig[c] if noise else F[k, 11 + c]
        truth[j] = I[0, k]
        j += 1
    return j


# ---------------------------------------------------------------- step 3: the fan fallback
# S (9, m): per live obstacle, lo az (0), lo el (1), hi az (2), hi el (3) of its window [rad, sensor
# axes], best range (4) [m] and its az (5), el (6), geom id (7), candidate position (8).
# par[6]: the final step (fan_step_deg) [rad]; par[7]: 1 if the FOV is < 360 deg wide; par[8], par[9]:
# the half FOV h, v [rad].


@numba.njit(cache=True)
def fan_init(n_f, O, I, p, R, par, S):  # pragma: no cover - compiled
    """The first windows of the candidates with status 2: each one's bounding sphere seen from p,
    clipped to the FOV (those left empty are dropped). Returns the number of live obstacles."""
    hh, hv, clip_h = par[8], par[9], par[7] > 0.0
    k = 0
    for c in range(n_f):
        if I[3, c] != 2:
            continue
        i = I[0, c]
        rx, ry, rz = O[i, 8] - p[0], O[i, 9] - p[1], O[i, 10] - p[2]
        x = rx * R[0, 0] + ry * R[1, 0] + rz * R[2, 0]
        y = rx * R[0, 1] + ry * R[1, 1] + rz * R[2, 1]
        z = rx * R[0, 2] + ry * R[1, 2] + rz * R[2, 2]
        rho = math.hypot(x, y)
        r_c = math.hypot(rho, z)
        az_c, el_c = math.atan2(y, x), math.atan2(z, rho)
        rb = O[i, 6]
        if r_c > rb:
            half = math.asin(min(max(rb / max(r_c, 1e-12), 0.0), 1.0))
            az_half = min(half / max(math.cos(min(abs(el_c) + half, math.pi / 2 - 1e-3)), 1e-3), math.pi)
        else:
            half = az_half = math.pi
        lo_a, hi_a = az_c - az_half, az_c + az_half
        lo_e, hi_e = max(el_c - half, -hv), min(el_c + half, hv)
        if clip_h:
            lo_a, hi_a = max(lo_a, -hh), min(hi_a, hh)
        if not (lo_a <= hi_a and lo_e <= hi_e):
            continue
        S[0, k], S[1, k], S[2, k], S[3, k] = lo_a, lo_e, hi_a, hi_e
        S[4, k], S[5, k], S[6, k], S[7, k], S[8, k] = math.inf, 0.0, 0.0, I[1, c], c
        k += 1
    return k


@numba.njit(cache=True)
def fan_dirs(S, k, R, vec):  # pragma: no cover - compiled
    """The 9 x 9 fan of each live window as world unit directions (flat, [obstacle, el, az])."""
    n = 0
    for o in range(k):
        wa, we = S[2, o] - S[0, o], S[3, o] - S[1, o]
        for i in range(9):
            el = S[1, o] + we * (i / 8.0)
            ce, se = math.cos(el), math.sin(el)
            for j in range(9):
                az = S[0, o] + wa * (j / 8.0)
                lx, ly, lz = ce * math.cos(az), ce * math.sin(az), se
                vec[n] = R[0, 0] * lx + R[0, 1] * ly + R[0, 2] * lz
                vec[n + 1] = R[1, 0] * lx + R[1, 1] * ly + R[1, 2] * lz
                vec[n + 2] = R[2, 0] * lx + R[2, 1] * ly + R[2, 2] * lz
                n += 3


@numba.njit(cache=True)
def fan_update(S, k, dist, gid, par, res, n_res, last):  # pragma: no cover - compiled
    """One stage's results: each live obstacle's nearest ray on itself in range; windows shrunk
    by 4 about the best ray (clipped to the FOV); an obstacle with nothing visible dropped, one
    whose spacing is <= the final step (or every finite one at the ``last`` stage) moved to res
    (range, az, el, candidate position). Returns (live obstacles, results)."""
    rmin, rmax, hh, hv, step, clip_h = par[0], par[1], par[8], par[9], par[6], par[7] > 0.0
    kn = 0
    for o in range(k):
        best, bi = math.inf, 0
        g = S[7, o]
        for r in range(81):
            dd = dist[81 * o + r]
            if gid[81 * o + r] == g and dd >= rmin and dd <= rmax and dd < best:
                best, bi = dd, r
        wa, we = S[2, o] - S[0, o], S[3, o] - S[1, o]
        if best < S[4, o]:
            S[4, o] = best
            S[5, o] = S[0, o] + wa * ((bi % 9) / 8.0)
            S[6, o] = S[1, o] + we * ((bi // 9) / 8.0)
        wa, we = wa / 8.0, we / 8.0
        if not S[4, o] < math.inf:
            continue   # nothing of it visible: dropped
        if max(wa, we) <= step or last:
            res[n_res, 0], res[n_res, 1], res[n_res, 2], res[n_res, 3] = S[4, o], S[5, o], S[6, o], S[8, o]
            n_res += 1
            continue
        for q in range(9):
            S[q, kn] = S[q, o]
        lo_a, hi_a = S[5, kn] - wa, S[5, kn] + wa
        lo_e, hi_e = max(S[6, kn] - we, -hv), min(S[6, kn] + we, hv)
        if clip_h:
            lo_a, hi_a = max(lo_a, -hh), min(hi_a, hh)
        S[0, kn], S[1, kn], S[2, kn], S[3, kn] = lo_a, lo_e, hi_a, hi_e
        kn += 1
    return kn, n_res


@numba.njit(cache=True)
def fan_finish(res, n_res, I, F):  # pragma: no cover - compiled
    """The fan's results as detections: F[c, 11:17] = (range, az, el, unit direction), status 3."""
    for q in range(n_res):
        c = int(res[q, 3])
        az, el = res[q, 1], res[q, 2]
        ce = math.cos(el)
        lx, ly, lz = ce * math.cos(az), ce * math.sin(az), math.sin(el)
        F[c, 11], F[c, 12], F[c, 13] = res[q, 0], math.atan2(ly, lx), math.atan2(lz, math.hypot(lx, ly))
        F[c, 14], F[c, 15], F[c, 16] = lx, ly, lz
        I[3, c] = 3


# ---------------------------------------------------------------- steps 1-2 in one call
# (MuJoCo's C functions called directly, sensors.devices.mjc)


@numba.njit(cache=True)
def update(ia, t, O, I, F, par, p, R, probe, probe_saved, own, xp, xi, S, AVO, pc, vec, dist, gid, gg,
           z, z0, sig, noise, out, truth):  # pragma: no cover - compiled
    """cull, the nearest points (mj_geomDistance per candidate), line_of_sight, its rays (one
    mj_multiRay) and confirm in one call. ia: addresses of mj_geomDistance, mj_multiRay, the
    mjModel and the mjData, the probe geom id, bodyexclude. pc (3,), vec (3 m,), dist (m,),
    gid (m,) int32: the rays' buffers; gg the geomgroup mask. The movers are left held
    when the fan is needed. Returns (candidates, line-of-sight rays, candidates needing the fan)."""
    n_c = cull(t, O, I, par, p, R, probe, probe_saved, own, xp, xi, S, AVO)
    if n_c == 0:
        return 0, 0, 0
    base = F.ctypes.data
    for k in range(n_c):
        F[k, 0] = geom_distance(ia[0], ia[2], ia[3], ia[4], I[1, k], par[5], base + 8 * (17 * k + 1))
    n_los = line_of_sight(n_c, O, I, F, par, p, R, vec, probe, probe_saved)
    if n_los:
        pc[0], pc[1], pc[2] = p[0], p[1], p[2]
        multi_ray(ia[1], ia[2], ia[3], pc.ctypes.data, vec.ctypes.data, gg.ctypes.data, ia[5], gid.ctypes.data,
                  dist.ctypes.data, n_los, par[10])
    n_fan = confirm(n_c, n_los, O, I, F, dist, gid, own, xp, xi, S, z, z0, sig, noise, out, truth)
    return n_c, n_los, n_fan


# ---------------------------------------------------------------- update with one argument
# numba checks the type of every argument of a call (~0.2 us each): update's 26 cost ~5 us, more than a
# quiet update's work. update_packed takes them as addresses and sizes in one int64 vector (PACK: the
# slots) and t in a float64 vector; the arrays are the caller's own (C-contiguous), kept alive by it.


class PACK:
    """Slots of update_packed's int64 vector."""
    IA, N, M, O, I, F, PAR, P, R, PROBE, PROBE_SAVED, OWN, K_XP, XP, K_XI, XI, S, AVO = range(18)
    PC, VEC, DIST, GID, GG, N_GG, Z, N_Z, Z0, SIG, NOISE, OUT, TRUTH = range(18, 31)
    SIZE = 32


def _pointer(ty, llty):
    @intrinsic
    def cast(typingctx, addr):
        sig = types.CPointer(ty)(addr)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], llty.as_pointer())

        return sig, codegen

    return cast


_f64p = _pointer(types.float64, ir.DoubleType())
_i64p = _pointer(types.int64, ir.IntType(64))
_i32p = _pointer(types.int32, ir.IntType(32))
_u8p = _pointer(types.uint8, ir.IntType(8))


@numba.njit(cache=True)
def update_packed(a, t):  # pragma: no cover - compiled
    """``update`` with its arguments unpacked from a (int64, PACK) and t[0] (the same kernels, so the same
    results)."""
    n, m = a[1], a[2]
    k, kb = a[12], a[14]
    return update(numba.carray(_i64p(a[0]), (6,)), t[0], numba.carray(_f64p(a[3]), (n, 11)),
                  numba.carray(_i64p(a[4]), (5, m)), numba.carray(_f64p(a[5]), (m, 17)),
                  numba.carray(_f64p(a[6]), (11,)), numba.carray(_f64p(a[7]), (3,)),
                  numba.carray(_f64p(a[8]), (3, 3)), numba.carray(_f64p(a[9]), (3,)),
                  numba.carray(_f64p(a[10]), (3,)), a[11] != 0, numba.carray(_f64p(a[13]), (k, 3)),
                  numba.carray(_f64p(a[15]), (kb, 3)), numba.carray(_f64p(a[16]), (2, k, 3)),
                  numba.carray(_f64p(a[17]), (3, k, 3)), numba.carray(_f64p(a[18]), (3,)),
                  numba.carray(_f64p(a[19]), (3 * m,)), numba.carray(_f64p(a[20]), (m,)),
                  numba.carray(_i32p(a[21]), (m,)), numba.carray(_u8p(a[22]), (a[23],)),
                  numba.carray(_f64p(a[24]), (a[25],)), a[26], numba.carray(_f64p(a[27]), (3,)), a[28] != 0,
                  numba.carray(_f64p(a[29]), (m, 3)), numba.carray(_i64p(a[30]), (m,)))
