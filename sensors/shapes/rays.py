"""Rays as cast, for the safe fit (``safe_fit``): hits and misses, the silhouette they bracket, and how deep
a shape lets a ray in.

A ray is (origin, unit direction, range): a finite range is a return, a
non-finite one a miss (the beam left the sensor's reach ``max_range_m``
without a return). Nothing here infers one beam spacing: the silhouette
is taken between each miss and the hit next to it, so azimuth and
elevation steps may differ (and vary across the pattern).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from sensors.shapes import rays_kernel
from sensors.shapes.fit_problem import signed_distance_local

__all__ = ["RaySet", "border_silhouette", "ray_penetration_m", "ray_penetration_many", "ray_penetration_many_numpy"]


@dataclass(frozen=True)
class RaySet:
    """Validated rays: origins (N, 3) [m], unit directions (N, 3), ranges (N,) [m] (nan: miss), scan ids (N,)."""

    origins: np.ndarray
    directions: np.ndarray
    ranges: np.ndarray
    scan_ids: np.ndarray
    max_range_m: float

    @classmethod
    def build(cls, origins, directions, ranges, max_range_m: float, scan_ids=None) -> RaySet:
        d = np.asarray(directions, float)
        if d.ndim != 2 or d.shape[1] != 3 or len(d) == 0:
            raise ValueError(f"fit_rays.directions has shape {d.shape}: must be a non-empty (N, 3) array")
        n = len(d)
        o = np.asarray(origins, float)
        if o.shape == (3,):
            o = np.broadcast_to(o, d.shape).copy()
        if o.shape != d.shape:
            raise ValueError(f"fit_rays.origins has shape {o.shape}: must be (3,) or {d.shape}")
        r = np.asarray(ranges, float).reshape(-1)
        if r.shape != (n,):
            raise ValueError(f"fit_rays.ranges has shape {r.shape}: must be ({n},) (nan or inf for a miss)")
        if not (math.isfinite(max_range_m) and max_range_m > 0):
            raise ValueError(f"fit_rays.max_range_m = {max_range_m!r}: must be a finite range > 0 (m)")
        if not (np.all(np.isfinite(o)) and np.all(np.isfinite(d))):
            raise ValueError("fit_rays.origins/directions: must be finite")
        norm = np.linalg.norm(d, axis=1)
        if np.any(norm < 1e-9):
            raise ValueError("fit_rays.directions: a direction has zero length")
        d = d / norm[:, None]
        r = np.where(np.isfinite(r), r, np.nan)
        if np.any(r[np.isfinite(r)] <= 0):
            raise ValueError("fit_rays.ranges: a return range is <= 0 (m)")
        if scan_ids is None:
            _, ids = np.unique(np.round(o, 3), axis=0, return_inverse=True)
        else:
            ids = np.asarray(scan_ids).reshape(-1)
            if ids.shape != (n,):
                raise ValueError(f"fit_rays.scan_ids has shape {ids.shape}: must be ({n},)")
        return cls(o, d, r, ids.reshape(-1), float(max_range_m))

    @property
    def hit(self) -> np.ndarray:
        return np.isfinite(self.ranges)

    @property
    def points(self) -> np.ndarray:
        """Hit points (N_hit, 3) [m]."""
        h = self.hit
        return self.origins[h] + self.directions[h] * self.ranges[h, None]


def _chart(d: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Gnomonic chart coordinates (N, 2) of unit directions about the unit direction m."""
    e1 = np.cross([0.0, 0.0, 1.0], m)
    if np.linalg.norm(e1) < 1e-6:
        e1 = np.cross([1.0, 0.0, 0.0], m)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(m, e1)
    dm = np.maximum(d @ m, 1e-6)
    return np.column_stack([d @ e1, d @ e2]) / dm[:, None]


def border_silhouette(rays: RaySet, range_sigma_m: float, neighbours: int = 8, near_spacings: float = 3.0,
                      max_rays: int | None = None, cache: dict | None = None, with_sides: bool = False):
    """Silhouette rays between each miss and its nearest hit, and the misses near the obstacle.

    Per scan, in a gnomonic chart about the mean hit direction: a miss is on
    the border if one of its ``neighbours`` nearest rays (hits or misses)
    is a hit. The silhouette crosses the gap between that miss and its
    nearest hit at an unknown place, uniform across it: the virtual ray is
    the gap's bisector, with sigma = gap angle x hit range / sqrt(12) (at
    least the range sigma; where the miss left from another point than the
    hit, the gap is at least the miss ray's distance from the hit point). Each gap has its own width, so the azimuth and
    elevation steps of a pattern enter as cast. Returns
    (silhouette (origins, dirs, sigma), near misses (origins, dirs,
    lengths)): near = within ``near_spacings`` x the largest border gap of a
    hit (the misses the estimate's free-space term uses; ``safe_fit`` tests
    all of them). ``max_rays``: at most this many silhouette rays per scan,
    evenly round the silhouette. ``cache``: a dict of per-scan results
    (keyed by scan id) to reuse and fill (a scan's rays do not change:
    ``OnlineRayFitter`` computes each scan's border once). ``with_sides``:
    the silhouette is (origins, dirs, sigma, side, sigma_q) with side an
    integer label of the scan and the grid direction of the gap (4 per scan:
    the larger chart component of miss - hit and its sign; rays of one side
    bracket one edge, whose offset in the grid their quantisation errors
    share) and sigma_q = gap x range / sqrt(12) without the range-sigma
    floor (where the edge lies does not depend on the range noise).
    """
    parts = []
    for n_scan, g in enumerate(np.unique(rays.scan_ids)):
        key = g.item() if hasattr(g, "item") else g
        if cache is not None and key in cache:
            got = cache[key]
        else:
            got = _scan_border(rays, np.flatnonzero(rays.scan_ids == g), range_sigma_m, neighbours,
                               near_spacings, max_rays)
            if cache is not None:
                cache[key] = got
        if got is not None:
            parts.append(got[:6] + (got[6] + 4 * n_scan, got[7]))
    if not parts:
        empty = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
        return (empty + (np.zeros(0, int), np.zeros(0)) if with_sides else empty), empty
    cat = [np.concatenate([p[j] for p in parts]) for j in range(8)]
    sil = (cat[0], cat[1], cat[2]) + ((cat[6], cat[7]) if with_sides else ())
    return sil, (cat[3], cat[4], cat[5])


def _scan_border(rays: RaySet, idx: np.ndarray, range_sigma_m: float, neighbours: int, near_spacings: float,
                 max_rays: int | None):
    """``border_silhouette`` of one scan (ray indices ``idx``) -> its six arrays, or None."""
    hit = rays.hit
    hi, mi = idx[hit[idx]], idx[~hit[idx]]
    if len(hi) < 3 or len(mi) == 0:
        return None
    m = rays.directions[hi].mean(axis=0)
    m /= np.linalg.norm(m)
    q = _chart(rays.directions[idx], m)
    is_hit = hit[idx]
    k = min(neighbours + 1, len(idx))
    _, nn = cKDTree(q).query(q[~is_hit], k=k)
    nn = nn.reshape(len(mi), -1)[:, 1:]
    qh, qm = q[is_hit], q[~is_hit]
    dist, near_hit = cKDTree(qh).query(qm, k=1)
    # a border miss has a hit among its neighbours and no other miss in the gap to its nearest hit
    # (with unequal steps the second column's misses are as near as the next row's hits)
    # (the miss itself is 0.5 gap from the middle: the nearest miss is another one if nearer than 0.45;
    # asked only of the misses with a hit among their neighbours)
    border = np.any(is_hit[nn], axis=1)
    c = np.flatnonzero(border)
    if len(c):
        mid = 0.5 * (qm[c] + qh[near_hit[c]])
        border[c] = cKDTree(qm).query(mid, k=1)[0] >= 0.45 * dist[c]
    if not np.any(border):
        return None
    bm = mi[border]
    bh = hi[near_hit[border]]
    gv = qm[border] - qh[near_hit[border]]  # each gap in the chart (miss - hit)
    if max_rays is not None and len(bm) > max_rays:
        qb = q[~is_hit][border]
        order = np.argsort(np.arctan2(qb[:, 1] - qh[:, 1].mean(), qb[:, 0] - qh[:, 0].mean()))
        pick = order[np.linspace(0, len(order) - 1, max_rays).round().astype(int)]
        bm, bh, gv = bm[pick], bh[pick], gv[pick]
    dv = rays.directions[bm] + rays.directions[bh]
    dv /= np.linalg.norm(dv, axis=1, keepdims=True)
    gap = np.arccos(np.clip(np.sum(rays.directions[bm] * rays.directions[bh], axis=1), -1.0, 1.0))
    near = dist <= near_spacings * float(np.max(dist[border]))
    # the grid direction of each gap (miss - hit in the chart): 0/1 +-first axis, 2/3 +-second axis
    ax = (np.abs(gv[:, 1]) > np.abs(gv[:, 0])).astype(int)
    side = 2 * ax + (gv[np.arange(len(gv)), ax] > 0)
    # the gap across at the hit's range: the angle x range, or, where the miss left from elsewhere (a scan
    # whose rays leave from several points: one direction can give a hit from one and a miss from another),
    # the miss ray's distance from the hit point if larger (for one origin it is range x sin(gap) <= that)
    across = rays.origins[bh] + rays.directions[bh] * rays.ranges[bh, None] - rays.origins[bm]
    along = np.sum(across * rays.directions[bm], axis=1)
    apart = np.sqrt(np.maximum(np.sum(across * across, axis=1) - along * along, 0.0))
    sigma_q = np.maximum(gap * rays.ranges[bh], apart) / math.sqrt(12.0)
    return (rays.origins[bm], dv, np.maximum(sigma_q, range_sigma_m),
            rays.origins[mi[near]], rays.directions[mi[near]], np.full(int(np.sum(near)), rays.max_range_m),
            side, sigma_q)


def ray_penetration_m(center, yaw_rad: float, sizes, exps, origins, dirs, lengths, samples: int = 16,
                      refine: int = 8) -> np.ndarray:
    """How deep [m] each ray segment (origin + t dir, 0 <= t <= length) enters the superellipsoid (0: not).

    The depth of a point inside is taken as -d with d the supporting-plane
    distance (``signed_distance_local``; inside, the plane tangent at the
    radial projection lies beyond the nearest boundary point, so -d is an
    upper bound of the true depth: a segment reported within a tolerance is
    within it). The segment is clipped to the shape's bounding box (slab
    test), sampled at ``samples`` points (0: 7 points 0.2 normalised units
    apart around the closest approach to the centre in the size-normalised
    frame: cheaper, but it can miss the deepest point of a long grazing chord) and refined at ``refine`` points around
    the deepest sample (the depth along a line is concave inside a convex
    body, so the maximum is bracketed).
    """
    return ray_penetration_many(np.asarray(center, float)[None], yaw_rad, np.asarray(sizes, float)[None],
                                np.asarray(exps, float)[None], origins, dirs, lengths, samples, refine)[0]


def ray_penetration_many(centers, yaw_rad: float, sizes, exps, origins, dirs, lengths, samples: int = 16,
                         refine: int = 8) -> np.ndarray:
    """``ray_penetration_m`` of the same rays into K shapes at once (one yaw): centres, sizes, exponents
    (K, 3) -> depths (K, N) [m]. Compiled (``rays_kernel.penetration_kn``; its reference is
    ``ray_penetration_many_numpy``)."""
    if rays_kernel.FAST.state is None:
        rays_kernel.FAST.is_on()  # the compiled kernels' self-check, once per process (uavsim.fastpath)
    org = np.asarray(origins, float).reshape(-1, 3)
    return rays_kernel.penetration_kn(np.ascontiguousarray(np.asarray(centers, float).reshape(-1, 3)),
                                      math.cos(yaw_rad), math.sin(yaw_rad),
                                      np.ascontiguousarray(np.asarray(sizes, float).reshape(-1, 3)),
                                      np.ascontiguousarray(np.asarray(exps, float).reshape(-1, 3)),
                                      np.ascontiguousarray(org),
                                      np.ascontiguousarray(np.asarray(dirs, float).reshape(-1, 3)),
                                      np.ascontiguousarray(np.asarray(lengths, float).reshape(-1)),
                                      int(samples), int(refine))


def ray_penetration_many_numpy(centers, yaw_rad: float, sizes, exps, origins, dirs, lengths, samples: int = 16,
                               refine: int = 8) -> np.ndarray:
    """The vectorised numpy reference of ``ray_penetration_many`` (the same sampling, to rounding)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    K = len(centers)
    org = np.asarray(origins, float)
    n = len(org)
    o = ((org[None] - np.asarray(centers, float)[:, None, :]) @ rot).reshape(-1, 3)
    d = np.broadcast_to(np.asarray(dirs, float) @ rot, (K, n, 3)).reshape(-1, 3)
    sizes = np.repeat(np.asarray(sizes, float), n, axis=0)
    exps = np.repeat(np.asarray(exps, float), n, axis=0)
    tmax = np.tile(np.asarray(lengths, float), K)
    out = np.zeros(K * n)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-sizes - o) / d
        t2 = (sizes - o) / d
    lo = np.where(np.isnan(t1), -np.inf, np.minimum(t1, t2))
    hi = np.where(np.isnan(t1), np.inf, np.maximum(t1, t2))
    # a direction component of 0 inside the slab: no limit; outside it: no crossing
    par = d == 0
    inside_slab = np.abs(o) <= sizes
    lo = np.where(par, np.where(inside_slab, -np.inf, np.inf), lo)
    hi = np.where(par, np.where(inside_slab, np.inf, -np.inf), hi)
    t_in = np.maximum(np.max(lo, axis=1), 0.0)
    t_out = np.minimum(np.min(hi, axis=1), tmax)
    live = np.flatnonzero(t_out > t_in)
    if len(live) == 0:
        return out.reshape(K, n)
    o, d, a, b = o[live], d[live], t_in[live], t_out[live]
    sz, ex = sizes[live], exps[live]
    if samples > 0:  # evenly over the clipped segment
        f = (np.arange(samples) + 0.5) / samples
        t = a[:, None] + f[None, :] * (b - a)[:, None]
        step = (b - a) / samples
    else:  # around the closest approach to the centre in the size-normalised frame (exact for an ellipsoid)
        u0, du = o / sz, d / sz
        dd = np.sum(du * du, axis=1)
        tc = np.clip(-np.sum(u0 * du, axis=1) / dd, a, b)
        step = np.minimum(0.2 / np.sqrt(dd), 0.25 * (b - a))
        t = np.clip(tc[:, None] + np.arange(-3, 4)[None, :] * step[:, None], a[:, None], b[:, None])
    deep = -np.max(sz, axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):  # a sample on the centre itself: deepest possible
        dist = signed_distance_local(o[:, None, :] + t[..., None] * d[:, None, :], sz[:, None, :], ex[:, None, :])
        dist = np.where(np.isnan(dist), deep, dist)
    k = np.argmin(dist, axis=1)
    best = dist[np.arange(len(live)), k]
    if refine:
        tc = t[np.arange(len(live)), k]
        g = np.linspace(-1.0, 1.0, refine)
        t2_ = np.clip(tc[:, None] + g[None, :] * step[:, None], a[:, None], b[:, None])
        with np.errstate(divide="ignore", invalid="ignore"):
            d2 = signed_distance_local(o[:, None, :] + t2_[..., None] * d[:, None, :], sz[:, None, :],
                                       ex[:, None, :])
            d2 = np.where(np.isnan(d2), deep, d2)
        best = np.minimum(best, np.min(d2, axis=1))
    out[live] = np.maximum(-best, 0.0)
    return out.reshape(K, n)
