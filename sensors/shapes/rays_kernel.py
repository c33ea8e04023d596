"""Compiled (numba) free-space tests of the safe fit: how deep ray segments and points enter superellipsoids.

The fast path of ``rays.ray_penetration_many`` (its numpy version,
``rays.ray_penetration_many_numpy``, is the reference the tests compare it
with) and of the hit-ray end test of ``safe_fit._Constraints``. Scalar loops
over K candidate shapes x N rays: the numpy version spends most of its time
allocating (K N, samples, 3) temporaries. ``numba.njit(cache=True)``, no
fastmath (deterministic: the same inputs give the same bits on every call);
the depth is the supporting-plane distance of ``fit_problem._plane_distance``
(thesis eq. 4.40 model), an upper bound of the true depth inside.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from uavsim import fastpath

__all__ = ["penetration_kn", "first_deeper", "points_depth_k", "nearest_to_lines"]


@numba.njit(cache=True)
def _plane_d(x0, x1, x2, a0, a1, a2, e0, e1, e2, deep):  # pragma: no cover - compiled
    """Supporting-plane signed distance n . (x - x/s) (``fit_problem._plane_distance``); ``deep`` where it
    is undefined (the centre itself)."""
    au0, au1, au2 = abs(x0 / a0), abs(x1 / a1), abs(x2 / a2)
    f0, f1, f2 = 2.0 * e0, 2.0 * e1, 2.0 * e2
    lu0 = math.log(max(au0, 1e-300))
    lu1 = math.log(max(au1, 1e-300))
    lu2 = math.log(max(au2, 1e-300))
    p0, p1, p2 = math.exp(f0 * lu0), math.exp(f1 * lu1), math.exp(f2 * lu2)
    gam = p0 + p1 + p2
    if not (gam > 0.0) or gam == math.inf:
        return deep
    ew2 = (f0 * p0 + f1 * p1 + f2 * p2) / gam
    ls = math.log(gam) / ew2
    q0 = math.exp((f0 - 1.0) * (lu0 - ls))
    q1 = math.exp((f1 - 1.0) * (lu1 - ls))
    q2 = math.exp((f2 - 1.0) * (lu2 - ls))
    g0, g1, g2 = (f0 / a0) * q0, (f1 / a1) * q1, (f2 / a2) * q2
    gn = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    gx = f0 * q0 * au0 + f1 * q1 * au1 + f2 * q2 * au2
    d = (1.0 - math.exp(-ls)) * gx / gn
    if math.isnan(d):
        return deep
    return d


@numba.njit(cache=True)
def _ray_depth(c0, c1, c2, cy, sy, a0, a1, a2, e0, e1, e2, ox, oy, oz, bx, by, bz, length, samples,
               refine):  # pragma: no cover - compiled
    """Depth [m] one ray segment enters one shape (``penetration_kn``)."""
    deep = -max(a0, max(a1, a2))
    vx, vy, vz = ox - c0, oy - c1, oz - c2
    o0, o1, o2 = vx * cy + vy * sy, -vx * sy + vy * cy, vz
    d0, d1, d2 = bx * cy + by * sy, -bx * sy + by * cy, bz
    lo, hi = 0.0, length
    for ax in range(3):
        o_ = o0 if ax == 0 else (o1 if ax == 1 else o2)
        d_ = d0 if ax == 0 else (d1 if ax == 1 else d2)
        s_ = a0 if ax == 0 else (a1 if ax == 1 else a2)
        if d_ == 0.0:
            if abs(o_) > s_:
                return 0.0
            continue
        t1, t2 = (-s_ - o_) / d_, (s_ - o_) / d_
        lo = max(lo, min(t1, t2))
        hi = min(hi, max(t1, t2))
    if not (hi > lo):
        return 0.0
    ns = samples if samples > 0 else 7
    if samples > 0:
        step = (hi - lo) / samples
        tc0 = 0.0
    else:
        u0, u1, u2 = o0 / a0, o1 / a1, o2 / a2
        w0, w1, w2 = d0 / a0, d1 / a1, d2 / a2
        dd = w0 * w0 + w1 * w1 + w2 * w2
        tc0 = min(max(-(u0 * w0 + u1 * w1 + u2 * w2) / dd, lo), hi)
        step = min(0.2 / math.sqrt(dd), 0.25 * (hi - lo))
    best = math.inf
    t_best = lo
    for i in range(ns):
        if samples > 0:
            t = lo + ((i + 0.5) / samples) * (hi - lo)
        else:
            t = min(max(tc0 + (i - 3) * step, lo), hi)
        dist = _plane_d(o0 + t * d0, o1 + t * d1, o2 + t * d2, a0, a1, a2, e0, e1, e2, deep)
        if dist < best:
            best, t_best = dist, t
    for i in range(refine):
        g = -1.0 + 2.0 * i / (refine - 1) if refine > 1 else -1.0
        t = min(max(t_best + g * step, lo), hi)
        dist = _plane_d(o0 + t * d0, o1 + t * d1, o2 + t * d2, a0, a1, a2, e0, e1, e2, deep)
        if dist < best:
            best = dist
    return max(-best, 0.0)


@numba.njit(cache=True)
def penetration_kn(centers, cy, sy, sizes, exps, org, dirs, lengths, samples, refine):  # pragma: no cover
    """Depth [m] (K, N) each ray segment org + t dirs (0 <= t <= lengths) enters each of K shapes (centres,
    sizes, exponents (K, 3), one yaw given by cos ``cy``, sin ``sy``): the segment clipped to the shape's
    box (slab test), ``samples`` even samples (0: 7 samples 0.2 normalised units apart round the closest
    approach to the centre), then ``refine`` points round the deepest one (``rays.ray_penetration_m``)."""
    K = centers.shape[0]
    n = org.shape[0]
    out = np.zeros((K, n))
    for k in range(K):
        for j in range(n):
            out[k, j] = _ray_depth(centers[k, 0], centers[k, 1], centers[k, 2], cy, sy, sizes[k, 0], sizes[k, 1],
                                   sizes[k, 2], exps[k, 0], exps[k, 1], exps[k, 2], org[j, 0], org[j, 1], org[j, 2],
                                   dirs[j, 0], dirs[j, 1], dirs[j, 2], lengths[j], samples, refine)
    return out


@numba.njit(cache=True)
def first_deeper(center, cy, sy, size, exp, org, dirs, lengths, samples, refine, tol, first):  # pragma: no cover
    """Index of a ray entering the one shape (centre, sizes, exponents (3,)) deeper than ``tol`` [m], ray
    ``first`` tried first (the one that stopped the last candidate usually stops the next), or -1."""
    n = org.shape[0]
    for m in range(-1, n):
        j = first if m < 0 else m
        if j < 0 or j >= n or (m >= 0 and m == first):
            continue
        if _ray_depth(center[0], center[1], center[2], cy, sy, size[0], size[1], size[2], exp[0], exp[1], exp[2],
                      org[j, 0], org[j, 1], org[j, 2], dirs[j, 0], dirs[j, 1], dirs[j, 2], lengths[j], samples,
                      refine) > tol:
            return j
    return -1


@numba.njit(cache=True)
def points_depth_k(centers, cy, sy, sizes, exps, pts):  # pragma: no cover - compiled
    """Deepest entry [m] (K,) of the points (N, 3) into each of K shapes: max(0, -min d), d the
    supporting-plane distance (the centre itself counts as the largest semi-axis deep)."""
    K = centers.shape[0]
    out = np.zeros(K)
    for k in range(K):
        a0, a1, a2 = sizes[k, 0], sizes[k, 1], sizes[k, 2]
        deep = -max(a0, max(a1, a2))
        worst = 0.0
        for j in range(pts.shape[0]):
            vx, vy, vz = pts[j, 0] - centers[k, 0], pts[j, 1] - centers[k, 1], pts[j, 2] - centers[k, 2]
            x0, x1 = vx * cy + vy * sy, -vx * sy + vy * cy
            if abs(x0) >= a0 or abs(x1) >= a1 or abs(vz) >= a2:
                continue  # outside the box: outside the shape
            d = _plane_d(x0, x1, vz, a0, a1, a2, exps[k, 0], exps[k, 1], exps[k, 2], deep)
            if -d > worst:
                worst = -d
        out[k] = worst
    return out


@numba.njit(cache=True)
def nearest_to_lines(so, sd, pts, rel_tol, abs_tol):  # pragma: no cover - compiled
    """For each line so[s] + t sd[s] (unit sd): the index of the point (H, 3) nearest to it (the first of
    equals; squared distance |v - (v . sd) sd|^2, v = p - so, summed over x, y, z in that order) and
    whether another point lies within ``rel_tol`` x that + ``abs_tol`` [m^2] of it (a near tie, which a
    different summation order may break the other way) -> (index (S,), near tie (S,))."""
    S, H = so.shape[0], pts.shape[0]
    out = np.zeros(S, np.int64)
    tie = np.zeros(S, np.bool_)
    for s in range(S):
        best = math.inf
        second = math.inf
        for h in range(H):
            v0, v1, v2 = pts[h, 0] - so[s, 0], pts[h, 1] - so[s, 1], pts[h, 2] - so[s, 2]
            t = v0 * sd[s, 0]
            t += v1 * sd[s, 1]
            t += v2 * sd[s, 2]
            p0, p1, p2 = v0 - t * sd[s, 0], v1 - t * sd[s, 1], v2 - t * sd[s, 2]
            d = p0 * p0
            d += p1 * p1
            d += p2 * p2
            if d < best or h == 0:
                second = best
                best, out[s] = d, h
            elif d < second:
                second = d
        tie[s] = not (second > best * (1.0 + rel_tol) + abs_tol)
    return out, tie

def _probe():
    """A box-like and a round shape, rays through, grazing, parallel to an axis and missing, sampled both
    ways; hit-ray ends inside and out."""
    centers = np.array([[0.0, 0.0, 0.0], [1.0, -0.5, 0.2]])
    sizes = np.array([[2.0, 1.0, 0.5], [1.0, 1.0, 3.0]])
    exps = np.array([[6.0, 6.0, 3.0], [1.0, 1.0, 1.5]])
    org = np.array([[-10.0, 0.1, 0.0], [-10.0, 0.95, 0.3], [0.0, -10.0, 0.0], [-10.0, 5.0, 0.0]])
    dirs = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.8, 0.6, 0.0]])
    lengths = np.array([20.0, 20.0, 9.5, 20.0])
    c, s = math.cos(0.3), math.sin(0.3)
    a = penetration_kn(centers, c, s, sizes, exps, org, dirs, lengths, 6, 4)
    b = penetration_kn(centers, c, s, sizes, exps, org, dirs, lengths, 0, 0)
    pts = np.array([[0.5, 0.2, 0.1], [1.0, -0.5, 0.2], [5.0, 5.0, 5.0]])
    hit = [first_deeper(centers[k], c, s, sizes[k], exps[k], org, dirs, lengths, 6, 4, 0.05, 2) for k in range(2)]
    near, tie = nearest_to_lines(org, dirs / np.linalg.norm(dirs, axis=1)[:, None], np.vstack([pts, centers]),
                                 1e-9, 1e-15)
    return np.concatenate([a.ravel(), b.ravel(), points_depth_k(centers, c, s, sizes, exps, pts), hit, near, tie])


FAST = fastpath.kernel_family("rays", "the safe fit's free-space tests (ray and point depth into candidate shapes)",
                              [__name__], _probe, users=("sensors.shapes.rays", "sensors.shapes.safe_fit"),
                              rtol=1e-12, atol=1e-12, lazy=True)
