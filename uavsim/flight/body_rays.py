"""Rays fixed to the airframe at a pose inside the last physics step, and their exact cull, compiled (numba):
the per-tick geometry of ``sensors.devices.laser_group.LaserGroupHook``, here (below the sensors) so that
the compiled physics loop (``uavsim.flight.loop_kernel``) can run a laser tick that sees nothing without
returning to Python. ``sensors.devices.laser_kernel`` re-exports it.

At 388 Hz per LW20/C most laser ticks see nothing: ``laser_tick_geometry``
does, in one compiled call, what ``LaserGroupHook`` needs before it
decides whether to cast at all:

1. the body pose at the tick time t inside the last physics step [t0, t1]:
   position linear, orientation by slerp (the same interpolation as
   ``uavsim.flight.runner.Runner.pose_floats_at``);
2. each laser's origin p = x + R o and unit boresight d = R b;
3. the exact cull: the segment
   [p, p + r_max d] crosses a plane, enters a static box (tested as the box,
   its half sizes inflated by ``CULL_EPS_M``) or a bounding sphere (other
   static geoms, and straight-line movers' spheres at time t). mj_ray culls
   by the same geom bounding spheres and tests boxes exactly, so a culled ray
   is a miss.

It returns a bit mask of the lasers to cast (bit k: laser k), or -1 when t
lies outside [t0, t1] (the caller raises). ``radar_quiet`` is the same for a radar
(``sensors.devices.radar``): its boresight is a ray fixed to the airframe, and a tick whose
cull leaves no obstacle candidate sees nothing. ``tests/sensors/devices/test_laser_group.py``
checks it against the Python reference on random rays.
"""

from __future__ import annotations

import math
import sys

import numba
import numpy as np

from uavsim import fastpath

CULL_EPS_M = 1e-6  # a ray within this of a bounding sphere or a plane is cast


@numba.njit(cache=True)
def laser_tick_geometry(t: float, t0: float, t1: float, qa: np.ndarray, qb: np.ndarray, lasers: np.ndarray,
                        cull: bool, planes: np.ndarray, spheres: np.ndarray, boxes: np.ndarray, movers: np.ndarray,
                        rot: np.ndarray, rays: np.ndarray) -> int:
    """Pose at t, laser rays and their cull (module docstring).

    qa, qb: free-joint qpos (x, y, z, qw, qx, qy, qz) at t0 and t1; lasers (n, 8):
    body-frame offset o (3), body-frame boresight b (3, unit), r_min, r_max [m];
    planes (k, 6): point, unit normal; spheres (k, 4): centre, radius (+eps);
    boxes (k, 15): static boxes, centre, rotation (row-major, world <- box), half sizes (+eps);
    movers (k, 7): centre at t = 0, velocity, radius (+eps). Writes the body
    rotation (row-major, 9) into ``rot`` and each laser's (p, d) into ``rays``
    (n, 6).
    """
    tol = 1e-9 * max(1.0, t1)
    if not (t0 - tol <= t <= t1 + tol):
        return -1
    f = 0.0
    if t1 > t0:
        f = min(1.0, max(0.0, (t - t0) / (t1 - t0)))
    x = qa[0] + f * (qb[0] - qa[0])
    y = qa[1] + f * (qb[1] - qa[1])
    z = qa[2] + f * (qb[2] - qa[2])
    aw, ai, aj, ak = qa[3], qa[4], qa[5], qa[6]
    bw, bi, bj, bk = qb[3], qb[4], qb[5], qb[6]
    dot = aw * bw + ai * bi + aj * bj + ak * bk
    if dot < 0.0:
        bw, bi, bj, bk, dot = -bw, -bi, -bj, -bk, -dot
    if dot > 0.9995:
        w, i, j, k = aw + f * (bw - aw), ai + f * (bi - ai), aj + f * (bj - aj), ak + f * (bk - ak)
    else:
        th = math.acos(dot)
        s = math.sin(th)
        c0, c1 = math.sin((1 - f) * th) / s, math.sin(f * th) / s
        w, i, j, k = c0 * aw + c1 * bw, c0 * ai + c1 * bi, c0 * aj + c1 * bj, c0 * ak + c1 * bk
    nq = math.sqrt(w * w + i * i + j * j + k * k)
    w, i, j, k = w / nq, i / nq, j / nq, k / nq
    ii, jj, kk, ij, ik, jk, wi, wj, wk = i * i, j * j, k * k, i * j, i * k, j * k, w * i, w * j, w * k
    R0, R1, R2 = 1 - 2 * (jj + kk), 2 * (ij - wk), 2 * (ik + wj)
    R3, R4, R5 = 2 * (ij + wk), 1 - 2 * (ii + kk), 2 * (jk - wi)
    R6, R7, R8 = 2 * (ik - wj), 2 * (jk + wi), 1 - 2 * (ii + jj)
    rot[0], rot[1], rot[2], rot[3], rot[4], rot[5], rot[6], rot[7], rot[8] = R0, R1, R2, R3, R4, R5, R6, R7, R8
    mask = 0
    for n in range(lasers.shape[0]):
        ox, oy, oz, bx, by, bz, rmax = lasers[n, 0], lasers[n, 1], lasers[n, 2], lasers[n, 3], lasers[n, 4], \
            lasers[n, 5], lasers[n, 7]
        px, py, pz = x + R0 * ox + R1 * oy + R2 * oz, y + R3 * ox + R4 * oy + R5 * oz, z + R6 * ox + R7 * oy + R8 * oz
        dx, dy, dz = R0 * bx + R1 * by + R2 * bz, R3 * bx + R4 * by + R5 * bz, R6 * bx + R7 * by + R8 * bz
        rays[n, 0], rays[n, 1], rays[n, 2], rays[n, 3], rays[n, 4], rays[n, 5] = px, py, pz, dx, dy, dz
        if not cull or segment_may_hit(px, py, pz, dx, dy, dz, rmax, t, planes, spheres, boxes, movers):
            mask |= 1 << n
    return mask


@numba.njit(cache=True)
def segment_may_hit(px: float, py: float, pz: float, dx: float, dy: float, dz: float, rmax: float, t: float,
                    planes: np.ndarray, spheres: np.ndarray, boxes: np.ndarray, movers: np.ndarray) -> bool:
    """Whether [p, p + rmax d] (d unit) crosses a plane, enters a static sphere, a static box (its half sizes
    inflated by the caller) or a mover's sphere at t. A box is tested exactly (slabs in its own axes, the
    segment's parameter range widened by ``CULL_EPS_M``), not by its bounding sphere: a tall mast's sphere
    is tens of metres wide, and mj_ray's exact box test misses what the inflated box misses."""
    eps = CULL_EPS_M
    for m in range(planes.shape[0]):
        cx, cy, cz, nx, ny, nz = planes[m, 0], planes[m, 1], planes[m, 2], planes[m, 3], planes[m, 4], planes[m, 5]
        h0 = (px - cx) * nx + (py - cy) * ny + (pz - cz) * nz
        h1 = h0 + rmax * (dx * nx + dy * ny + dz * nz)
        if min(h0, h1) <= eps and max(h0, h1) >= -eps:
            return True
    for m in range(boxes.shape[0]):
        rx, ry, rz = px - boxes[m, 0], py - boxes[m, 1], pz - boxes[m, 2]
        lo, hi = -eps, rmax + eps
        for a in range(3):   # axis a of the box: column a of its rotation
            ca, cb, cc = boxes[m, 3 + a], boxes[m, 6 + a], boxes[m, 9 + a]
            o = ca * rx + cb * ry + cc * rz
            v = ca * dx + cb * dy + cc * dz
            h = boxes[m, 12 + a]
            if v == 0.0:
                if o > h or o < -h:
                    lo, hi = 1.0, 0.0
                    break
                continue
            s1, s2 = (-h - o) / v, (h - o) / v
            if s1 > s2:
                s1, s2 = s2, s1
            lo, hi = max(lo, s1), min(hi, s2)
            if lo > hi:
                break
        if lo <= hi:
            return True
    for m in range(spheres.shape[0] + movers.shape[0]):
        if m < spheres.shape[0]:
            cx, cy, cz, r = spheres[m, 0], spheres[m, 1], spheres[m, 2], spheres[m, 3]
        else:
            q = m - spheres.shape[0]
            cx, cy, cz = movers[q, 0] + movers[q, 3] * t, movers[q, 1] + movers[q, 4] * t, movers[q, 2] + movers[q, 5] * t
            r = movers[q, 6]
        rx, ry, rz = cx - px, cy - py, cz - pz
        tca = rx * dx + ry * dy + rz * dz
        s = 0.0 if tca < 0.0 else (rmax if tca > rmax else tca)
        gx, gy, gz = rx - s * dx, ry - s * dy, rz - s * dz
        if gx * gx + gy * gy + gz * gz <= r * r:
            return True
    return False


@numba.njit(cache=True)
def sensor_pose(t: float, t0: float, t1: float, qa: np.ndarray, qb: np.ndarray, mount: np.ndarray, rbs: np.ndarray,
                rot: np.ndarray, rays: np.ndarray, out: np.ndarray) -> int:
    """A sensor's position (out[0:3]) and rotation (out[3:12], row-major, world <- sensor) at t inside the
    step: the body pose by ``laser_tick_geometry`` (mount (1, 8): the sensor offset in body axes first), the
    rotation R_body R_body_sensor (rbs, row-major) summed as ``SensorHook.pose_from_floats`` sums it.
    Returns 0, or -1 when t lies outside [t0, t1] (out untouched)."""
    if laser_tick_geometry(t, t0, t1, qa, qb, mount, False, np.zeros((0, 6)), np.zeros((0, 4)), np.zeros((0, 15)),
                           np.zeros((0, 7)), rot, rays) < 0:
        return -1
    out[0], out[1], out[2] = rays[0, 0], rays[0, 1], rays[0, 2]
    for i in range(3):
        a, b, c = rot[3 * i], rot[3 * i + 1], rot[3 * i + 2]
        for j in range(3):
            out[3 + 3 * i + j] = a * rbs[j] + b * rbs[3 + j] + c * rbs[6 + j]
    return 0


@numba.njit(cache=True)
def radar_quiet(t: float, t0: float, t1: float, qa: np.ndarray, qb: np.ndarray, mount: np.ndarray,
                par: np.ndarray, obs: np.ndarray, rot: np.ndarray, rays: np.ndarray) -> int:
    """Whether a radar tick at t sees nothing by its cull alone (``sensors.devices.radar_kernels.cull``
    with no candidate: ``Radar.measure`` then returns no detection, draws no noise and casts nothing).

    The sensor's position and boresight (the first column of its rotation) at t are those of a ray fixed
    to the airframe: ``mount`` (1, 8) is (offset, boresight column of the body-to-sensor rotation, 0,
    max range), through ``laser_tick_geometry`` (the arithmetic of ``SensorHook.pose_from_runner``).
    par: min range, max range, cone half-angle (< 0: none) [m, m, rad]; obs (n, >= 7): per obstacle
    A (0:3), V (3:6) of its centre A + V t and its bounding radius (6). Returns 1 (quiet), 0 (a
    candidate: the tick runs in Python) or -1 (t outside [t0, t1]: Python raises)."""
    if laser_tick_geometry(t, t0, t1, qa, qb, mount, False, np.zeros((0, 6)), np.zeros((0, 4)), np.zeros((0, 15)),
                           np.zeros((0, 7)), rot, rays) < 0:
        return -1
    px, py, pz, bx, by, bz = rays[0, 0], rays[0, 1], rays[0, 2], rays[0, 3], rays[0, 4], rays[0, 5]
    rmin, rmax, cone = par[0], par[1], par[2]
    for i in range(obs.shape[0]):
        cx = obs[i, 0] + obs[i, 3] * t
        cy = obs[i, 1] + obs[i, 4] * t
        cz = obs[i, 2] + obs[i, 5] * t
        rx, ry, rz = cx - px, cy - py, cz - pz
        d = math.sqrt(rx * rx + ry * ry + rz * rz)
        r = obs[i, 6]
        if d - r > rmax or d + r < rmin:
            continue
        if cone >= 0.0 and d > r:
            c = max(-1.0, min(1.0, (rx * bx + ry * by + rz * bz) / d))
            if math.acos(c) > cone + math.asin(min(r / d, 1.0)):
                continue
        return 0
    return 1


def _probe():
    """Two lasers between two poses, culled against a plane, a sphere and a mover."""
    k = sys.modules[__name__]
    qa = np.array([0.0, 0.0, 100.0, 1.0, 0.0, 0.0, 0.0])
    qb = np.array([0.3, 0.1, 100.05, 0.995, 0.0, 0.0, 0.0998])
    lasers = np.array([[0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.1, 50.0], [0.5, 0.1, 0.0, 0.0, 0.6, -0.8, 0.1, 50.0]])
    planes = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 1.0]])
    spheres = np.array([[30.0, 2.0, 100.0, 3.0]])
    c, s = np.cos(0.3), np.sin(0.3)
    boxes = np.array([[20.0, 6.0, 95.0, c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0, 1.0, 2.0, 8.0]])
    movers = np.array([[40.0, -5.0, 99.0, 0.0, 2.0, 0.0, 1.5]])
    rot, rays = np.zeros(9), np.zeros((2, 6))
    mask = k.laser_tick_geometry(0.01, 0.0, 0.02, qa, qb, lasers, True, planes, spheres, np.zeros((0, 15)), movers, rot,
                                 rays)
    mask = mask * 4 + k.laser_tick_geometry(0.01, 0.0, 0.02, qa, qb, lasers, True, planes[:0], spheres[:0], boxes,
                                            movers[:0], rot, rays)
    mount = np.array([[0.4, 0.0, -0.1, 0.999, 0.0, 0.0447, 0.0, 120.0]])
    obs = np.array([[30.0, 2.0, 100.0, 0.0, 0.0, 0.0, 3.0], [-50.0, 0.0, 100.0, 1.0, 0.0, 0.0, 2.0]])
    par = np.array([0.3, 120.0, 0.9])
    rrot, rrays = np.zeros(9), np.zeros((1, 6))
    quiet = [k.radar_quiet(0.01, 0.0, 0.02, qa, qb, mount, par, obs[i:], rrot, rrays) for i in range(2)]
    pose = np.zeros(12)
    k.sensor_pose(0.013, 0.0, 0.02, qa, qb, mount, np.array([0.0, 0.2, 0.98, -1.0, 0.0, 0.0, 0.0, -0.98, 0.2]),
                  rrot, rrays, pose)
    return mask, rot, rays, np.array(quiet), rrot, rrays, pose


FAST = fastpath.kernel_family("laser", "the laser tick's pose interpolation, rays and cull (and the radar's quiet test)",
                              [__name__], _probe, users=["sensors.devices.laser_kernel", "sensors.devices.laser_group",
                                                       "sensors.devices.base"])
