"""The steps of the safe fit (``safe_fit.fit_rays``): the free-space constraints, the observed axes'
margins, the growth of hidden axes and the fallback base (thesis eq. 4.40 model; see the ``safe_fit``
module docstring for the order and the reasons)."""

from __future__ import annotations

import math

import numpy as np

from sensors.shapes import rays_kernel
from sensors.shapes.fit_problem import _fibonacci_sphere
from sensors.shapes.rays import RaySet, ray_penetration_m, ray_penetration_many
from uavsim.world.superellipsoid import Superellipsoid

__all__: list[str] = []  # the safe fit's internals (``safe_fit`` imports them by name)


def _shape(center, yaw, sizes, exps) -> Superellipsoid:
    return Superellipsoid(float(sizes[0]), float(sizes[1]), float(sizes[2]), float(exps[0]), float(exps[1]),
                          float(exps[2]), center_m=tuple(float(v) for v in center), yaw_rad=float(yaw))


class _Constraints:
    """The free space: misses over their length, hit rays up to 3 sigma before the return."""

    def __init__(self, rays: RaySet, sigma: float, tol_m: float) -> None:
        h = rays.hit
        self.o, self.d = rays.origins[~h], rays.directions[~h]
        self.t = np.full(len(self.o), rays.max_range_m)
        back = rays.ranges[h] - 3.0 * sigma
        self.ends = (rays.origins[h] + rays.directions[h] * back[:, None])[back > 0]
        self.tol = tol_m
        self.test_tol = 0.85 * tol_m  # allowance for the fast sampling of the depth (ray_penetration_m)
        self.last_bad = -1  # the ray that rejected the last candidate (``first_ok_ladder`` tries it first)

    def keep_near(self, center, yaw: float, half_m) -> None:
        """Keep only the rays that cross the box of half sizes ``half_m`` about ``center`` (obstacle axes):
        the candidates all lie inside it."""
        pen = ray_penetration_m(center, yaw, half_m, np.full(3, 1e3), self.o, self.d, self.t, samples=1, refine=0)
        k = pen > 0
        self.o, self.d, self.t = self.o[k], self.d[k], self.t[k]
        self.last_bad = -1
        loc = np.abs(_local(self.ends, center, yaw))
        self.ends = self.ends[np.all(loc < np.asarray(half_m), axis=1)]

    def depth(self, center, yaw, sizes, exps, samples: int = 10, refine: int = 6) -> float:
        """Deepest entry [m]: misses over their length; a hit ray at its end (3 sigma before the return:
        the segment enters the shape there at the most, so its deepest point is its end)."""
        pen = ray_penetration_m(center, yaw, sizes, exps, self.o, self.d, self.t, samples=samples, refine=refine)
        worst = float(np.max(pen)) if len(pen) else 0.0
        if len(self.ends):
            worst = max(worst, float(self._ends_depth(np.asarray(center, float)[None], yaw,
                                                      np.asarray(sizes, float)[None], np.asarray(exps, float)[None])[0]))
        return worst

    def _ends_depth(self, centers, yaw, sizes, exps) -> np.ndarray:
        """Deepest entry [m] (K,) of the hit-ray ends into K shapes (compiled, ``rays_kernel``)."""
        return rays_kernel.points_depth_k(np.ascontiguousarray(centers.reshape(-1, 3)), math.cos(yaw),
                                          math.sin(yaw), np.ascontiguousarray(sizes.reshape(-1, 3)),
                                          np.ascontiguousarray(exps.reshape(-1, 3)), np.ascontiguousarray(self.ends))

    def depth_many(self, centers, yaw, sizes, exps) -> np.ndarray:
        """``depth`` of K candidate shapes (centres, sizes, exponents (K, 3)) -> (K,) [m]."""
        centers, sizes, exps = (np.asarray(v, float) for v in (centers, sizes, exps))
        worst = np.zeros(len(centers))
        if len(self.o):
            worst = np.max(ray_penetration_many(centers, yaw, sizes, exps, self.o, self.d, self.t, samples=6,
                                                refine=4), axis=1)
        if len(self.ends):
            worst = np.maximum(worst, self._ends_depth(centers, yaw, sizes, exps))
        return worst

    def first_ok(self, candidates, yaw) -> int:
        """Index of the first of ``candidates`` (an iterable of (centre, sizes, exponents), built as far as
        needed) no ray enters deeper than the tolerance (-1: none): each rejected at the first ray entering
        too deep (the ray that rejected the last one tried first); the same index as the smallest k with
        ``depth_many(...)[k] <= test_tol``."""
        for k, (c, s, e) in enumerate(candidates):
            if self.admits(c, yaw, s, e):
                return k
        return -1

    def admits(self, center, yaw, sizes, exps, samples: int = 6, refine: int = 4) -> bool:
        """Whether no ray enters the one shape deeper than ``test_tol`` [m]: ``depth`` of the same sampling
        <= test_tol, stopped at the first ray that enters too deep."""
        tol = self.test_tol
        c = np.ascontiguousarray(center, dtype=float)
        s, ex = np.ascontiguousarray(sizes, dtype=float), np.ascontiguousarray(exps, dtype=float)
        if len(self.o):
            j = rays_kernel.first_deeper(c, math.cos(yaw), math.sin(yaw), s, ex, self.o, self.d, self.t, samples,
                                         refine, tol, self.last_bad)
            if j >= 0:
                self.last_bad = j
                return False
        return not len(self.ends) or self._ends_depth(c[None], yaw, s[None], ex[None])[0] <= tol

    def first_ok_ladder(self, centers, yaw, sizes, exps) -> int:
        """``first_ok`` of a ladder of shapes from the largest down, by bisection: the first rung alone,
        then (if free space rejects it and accepts the last) halving the interval (a larger rung of the
        same growth is taken to be entered at least as deep)."""
        def ok(k):
            return self.admits(centers[k], yaw, sizes[k], exps)

        n = len(centers)
        if ok(0):
            return 0
        if n == 1 or not ok(n - 1):
            return -1
        lo, hi = 0, n - 1  # lo rejected, hi accepted
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if ok(mid):
                hi = mid
            else:
                lo = mid
        return hi


def _local(points, center, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    v = np.asarray(points) - np.asarray(center)
    return np.column_stack([v[:, 0] * c + v[:, 1] * s, -v[:, 0] * s + v[:, 1] * c, v[:, 2]])


def _across_first(view, rot) -> list[int]:
    """The local axes ordered from the most across the line of sight to the most along it (``view``: from the
    shape to the sensor, ``rot``: the shape's frame): the order in which the observed axes take their
    margins (step 3) when free space cannot give all of them theirs."""
    cos_view = np.abs((view / (np.linalg.norm(view) + 1e-12)) @ rot)
    return [int(j) for j in np.argsort(cos_view, kind="stable")]


def _thin_along_view(cons, center, rot, yaw, sizes, exps, view, far, min_cos: float, inner):
    """An estimate free space enters, thinned along the line of sight only (step 6): its axis most along
    ``view`` (if within acos(``min_cos``) of it) scaled down to 0.25 x, the face towards the sensor kept
    in place -> (centre, sizes) of the largest rung no ray enters too deep, or None. A rung must hold
    at least 0.9 x the share of ``inner`` (the hits, pushed 3 sigma on along their beams: inside the
    obstacle) the estimate holds: the kept face is the one the rays saw only if the estimate's near face
    lies at the hits (an estimate too large all round would be thinned into the space before them)."""
    d_ax = _across_first(view, rot)[-1]
    if abs(view @ rot[:, d_ax]) < min_cos * np.linalg.norm(view):
        return None
    thin = np.exp(np.linspace(math.log(0.95), math.log(0.25), 15))
    cand_c = [center - rot[:, d_ax] * far[d_ax] * (1.0 - f) * sizes[d_ax] for f in thin]
    cand_s = [np.where(np.arange(3) == d_ax, sizes * f, sizes) for f in thin]
    need = 0.9 * float(np.mean(_shape(center, yaw, sizes, exps).contains(inner)))
    keep = [j for j in range(len(thin)) if np.mean(_shape(cand_c[j], yaw, cand_s[j], exps).contains(inner)) >= need]
    if not keep:
        return None
    k = cons.first_ok(((cand_c[j], cand_s[j], exps) for j in keep), yaw)
    return (cand_c[keep[k]], cand_s[keep[k]]) if k >= 0 else None


_LADDER = [(1.0, False), (1.0, True), (0.75, False), (0.75, True), (0.5, False), (0.5, True), (0.25, False),
           (0.25, True), (0.0, False)]  # (share of the margin, on the far side only) in order of preference


def _margins(cons, center, rot, yaw, sizes, grown, observed, far, exps, safe_exps, order=None):
    """Step 3 with step 6: the observed axes' margins that let no ray in (module docstring).

    All margins add = grown - sizes together first; failing that, the observed axes (two or more) get
    the largest common share of theirs (0.75, 0.5, 0.25) free space lets in, symmetric but for the last
    axis of ``order`` (default 0, 1, 2; ``fit_rays`` passes the axes most across the line of sight
    first, so the last is the depth), on its far side; then each axis in ``order`` takes more if it
    can: its margin whole and symmetric, whole on the far side (the seen face stays, the far one moves
    2 add), then scaled back (``_LADDER``); the exponent margin is dropped if the estimate with it
    already lets a ray in. Returns (centre, sizes, exponents)."""
    add_full = grown - sizes

    def cand(lam, one):
        add = lam * add_full
        return center + rot @ np.where(one, far * add, 0.0), sizes + add

    lam, one = np.ones(3), np.zeros(3, bool)
    c1, s1 = cand(lam, one)
    c0, s0 = cand(np.zeros(3), one)
    first = cons.first_ok([(c1, s1, safe_exps), (c0, s0, safe_exps)], yaw)
    if first == 0:
        return c1, s1, safe_exps
    if first < 0:
        safe_exps = exps.copy()  # the exponent margin itself lets a ray in: the estimate's exponents
    lam[:] = 0.0
    # the share of every observed axis's margin free space gives them all at once (the last axis of the
    # order, the one most along the line of sight, on its far side: the hits bound its seen face): each keeps
    # it at least, then takes what more it can (greedy alone, the first axis could take all the room)
    seq = list(range(3) if order is None else order)
    floor = 0.0
    if np.sum(observed) >= 2:
        common = [sh for sh, fo in _LADDER if not fo and 0.0 < sh < 1.0]
        last = np.arange(3) == seq[-1]
        k = cons.first_ok((cand(np.where(observed, sh, 0.0), last) + (safe_exps,) for sh in common), yaw)
        if k >= 0:
            floor, one = common[k], last
    lam = np.where(observed, floor, 0.0)
    for i in seq:
        if not observed[i]:
            continue
        cands = []
        for share, far_only in _LADDER:
            if share < floor or (share == floor and not far_only):
                break
            lv, ov = lam.copy(), one.copy()
            lv[i], ov[i] = share, far_only
            cands.append((lv, ov))
        if not cands:
            continue
        k = cons.first_ok((cand(lv, ov) + (safe_exps,) for lv, ov in cands), yaw)
        if k >= 0:
            lam, one = cands[k]
    c, s_ = cand(lam, one)
    return c, s_, safe_exps


_SURFACE_DIRS = _fibonacci_sphere(200)
_DENSE = (48, 8)  # samples and refinements per ray of the final check (the search uses 10 + 6 or 6 + 4)


def _entry(cons, shape: Superellipsoid) -> float:
    """Deepest entry [m] of the constraint rays into ``shape``."""
    return cons.depth(np.array(shape.center_m), shape.yaw_rad, shape.sizes_m, shape.exponents)


def _surface(center, sizes, exps, yaw) -> np.ndarray:
    """200 world points on the surface of a shape (Fibonacci normals)."""
    sh = _shape(center, yaw, sizes, exps)
    return sh.to_world(sh.surface_points_local(_SURFACE_DIRS))


def _axis_gaps(sil, center, yaw, sizes) -> np.ndarray:
    """Per local axis, the median silhouette sigma [m] (its gap / sqrt(12)) of the silhouette rays bounding
    that axis (the axis of the largest normalised coordinate of the ray's closest approach):
    each direction's own beam spacing. An axis no silhouette ray bounds takes the median of all."""
    so, sd, ss = sil
    if len(ss) == 0:
        return np.zeros(3)
    o = _local(so, center, yaw)
    c_, s_ = math.cos(yaw), math.sin(yaw)
    d = np.column_stack([sd[:, 0] * c_ + sd[:, 1] * s_, -sd[:, 0] * s_ + sd[:, 1] * c_, sd[:, 2]])
    u0, du = o / sizes, d / sizes
    t = -np.sum(u0 * du, axis=1) / np.sum(du * du, axis=1)
    axis = np.argmax(np.abs(u0 + t[:, None] * du), axis=1)
    out = np.full(3, float(np.median(ss)))
    for j in range(3):
        if np.sum(axis == j) >= 3:
            out[j] = float(np.median(ss[axis == j]))
    return out


def _quarter_turned(yaw_a: float, yaw_b: float) -> bool:
    """Whether yaw_a lies nearer yaw_b + 90 deg than yaw_b (mod 180 deg): each one's x axis is the other's y."""
    return abs((yaw_a - yaw_b + 0.5 * math.pi) % math.pi - 0.5 * math.pi) > 0.25 * math.pi


def _hits_box(cons, points, center, yaw, exps, view, lo_e):
    """The box of the hits as a base no ray enters (the estimate is entered and no shrink clears it):
    in the estimate's yaw, the hits' principal horizontal axis and the line of sight, with the estimate's
    and rounder exponents (p and q swapped in a yaw turned by about 90 deg), shrunk up to 0.6 x; the first no ray enters deeper than the tolerance ->
    (centre, yaw, sizes, exponents) or None."""
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    w, v = np.linalg.eigh(xy.T @ xy)
    yaws = [yaw, math.atan2(v[1, 1], v[0, 1]), math.atan2(view[1], view[0])]
    cands = []
    for vy in yaws:
        loc = _local(points, center, vy)
        lo_, hi_ = loc.min(axis=0), loc.max(axis=0)
        c_, s_ = math.cos(vy), math.sin(vy)
        rot = np.array([[c_, -s_, 0.0], [s_, c_, 0.0], [0.0, 0.0, 1.0]])
        mid = center + rot @ (0.5 * (lo_ + hi_))
        half = np.maximum(0.5 * (hi_ - lo_), 0.05)
        # a yaw turned by about 90 deg from the estimate's puts its x face where the estimate's y face was:
        # p and q (eq. 4.40's x and y exponents) go with their faces
        e0 = np.array([exps[1], exps[0], exps[2]], float) if _quarter_turned(vy, yaw) else np.asarray(exps, float)
        for ve in (e0, 0.5 * (e0 + lo_e)):
            for f in (1.0, 0.9, 0.8, 0.7, 0.6):
                cands.append((mid, vy, half * f, np.array(ve, float)))
    for vy in yaws:
        sel = [c for c in cands if c[1] == vy]
        k = cons.first_ok(((c[0], c[2], c[3]) for c in sel), vy)
        if k >= 0:
            return sel[k]
    return None


def _turned_sizes(surface, center, yaw, sizes, base_sizes, i) -> np.ndarray:
    """Sizes of a shape turned to ``yaw`` about ``center``: each horizontal axis but the hidden one ``i``
    reaches at least the estimate's extent across it (``surface``: its points) plus the margin it had
    (sizes - base_sizes): a face seen a few degrees off shows part of its depth as width."""
    loc = np.abs(_local(surface, center, yaw))
    out = np.array(sizes, float).copy()
    for j in (0, 1):
        if j != i:
            out[j] = max(out[j], float(np.max(loc[:, j])) + max(out[j] - base_sizes[j], 0.0))
    return out


def _grow_hidden(cons, points, center, yaw, sizes, exps, i, cap, steps, front=0.0, box_exp=None, sigma_m=0.0,
                 own_min=0.9, sensor_z=None):
    """Grow axis ``i`` on the side(s) the hits do not reach (the seen face stays, or moves ``front`` [m]
    towards the sensor: its own margin) along a geometric ladder from ``cap`` down to its size; the
    largest rung no ray enters too deep (``cons`` None: the shape at the cap); with ``front`` > 0 and
    the cap not reached, the ladder without it too, the deeper kept. Hits on both ends of the axis, or on
    neither (any axis): grown symmetric, then (the vertical, ``box_exp`` given, the cap not reached) further on
    one side (``_one_side``).
    Where the hits reach one end of the vertical alone, that end counts as seen only from a sensor beyond it
    (``sensor_z``: the lowest and highest origin z [m]); from between the ends the hits near it lie on a
    side face, not on the end, and the vertical grows symmetric.
    Returns (centre, sizes, exponents, reached the cap, yaw, some rung let no ray in)."""
    c_, s_ = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c_, -s_, 0.0], [s_, c_, 0.0], [0.0, 0.0, 1.0]])
    loc = (points - center) @ rot
    half = 0.5 * sizes[i]
    seen = np.array([np.max(loc[:, i]) >= sizes[i] - half, np.min(loc[:, i]) <= -sizes[i] + half])
    if i == 2 and sensor_z is not None and int(np.sum(seen)) == 1:
        seen &= np.array([sensor_z[1] > center[2] + sizes[2], sensor_z[0] < center[2] - sizes[2]])
    # 0: symmetric, both ends seen (hits on both) or neither (a band of hits inside a taller estimate: its
    # centre is as loose as its size, and growing one end alone left the other short)
    side = 0.0 if seen[0] == seen[1] else (1.0 if not seen[0] else -1.0)

    def trial(new, fr):  # size new (+ half the front move, within the cap), the near face moved by fr
        s2 = sizes.copy()
        fr = fr if side != 0.0 else 0.0
        s2[i] = min(new + 0.5 * fr, max(cap, sizes[i]))
        return center + rot[:, i] * side * (s2[i] - sizes[i] - fr), s2

    if cons is None:  # the shape grown to the cap (its seen face moved by front), free space not asked
        c2, s2 = trial(cap, front)
        return c2, s2, exps, True, yaw, True
    ladder = np.exp(np.linspace(math.log(cap), math.log(sizes[i]), steps + 1))
    best = None
    for fr in ((front, 0.0) if front > 0 and side != 0.0 else (0.0,)):
        placed = [trial(v, fr) for v in ladder]
        k = cons.first_ok_ladder([p[0] for p in placed], yaw, [p[1] for p in placed], exps)
        if best is None or (k >= 0 and (best[0] < 0 or k < best[0])):
            best = (k, placed[k if k >= 0 else -1])
        if k == 0:
            break
    k, (c2, s2) = best
    ex = exps
    if side == 0.0 and k != 0 and box_exp is not None and i == 2:
        got = _one_side(cons, points, c2 if k >= 0 else center, rot, yaw, s2 if k >= 0 else sizes, exps, i, cap,
                        steps, box_exp, sigma_m, own_min)
        if got is not None:
            c2, s2, ex, at_cap = got
            return c2, s2, ex, at_cap, yaw, True
    return c2, s2, ex, k == 0, yaw, k >= 0


def _one_side(cons, points, center, rot, yaw, sizes, exps, i, cap, steps, box_exp, sigma_m, own_min):
    """A hidden axis the hits span end to end, grown symmetric as far as free space lets it (``center``,
    ``sizes``), grown further on one side alone, the other end kept (a band of hits at the bottom of a ball:
    the misses below stop both ends, nothing lies above): the larger side's largest rung free space accepts
    that holds the hits as the symmetric shape does (up to ``own_min``, pulled 3 sigma [m] in). Its own
    exponent is boxy (``box_exp``): a round profile tapers at the kept end and lets the band's hits out.
    Returns (centre, sizes, exponents, at the cap) or None."""
    ex = np.array(exps, float)
    j = 2 if i == 2 else 0  # the exponent of axis i (p = q: x and y share one)
    ex[j] = max(ex[j], box_exp)
    ladder = np.exp(np.linspace(math.log(cap), math.log(sizes[i]), steps + 1))[:-1]
    if not len(ladder):
        return None
    need = min(_own_hits_held(_shape(center, yaw, sizes, exps), points, sigma_m), own_min)
    best = None
    for side in (1.0, -1.0):
        placed = []
        for v in ladder:
            s2 = sizes.copy()
            s2[i] = v
            placed.append((center + rot[:, i] * side * (v - sizes[i]), s2))
        k = cons.first_ok_ladder([p[0] for p in placed], yaw, [p[1] for p in placed], ex)
        if k < 0 or (best is not None and k >= best[0]):
            continue
        # from the largest accepted rung down (free space accepts every smaller one), the first holding the hits
        for kk in range(k, len(ladder)):
            if _own_hits_held(_shape(placed[kk][0], yaw, placed[kk][1], ex), points, sigma_m) >= need:
                if best is None or kk < best[0]:
                    best = (kk, placed[kk])
                break
    if best is None:
        return None
    kk, (c2, s2) = best
    return c2, s2, ex, kk == 0


def _pulled(hits, center, sigma_m: float) -> np.ndarray:
    """``hits`` pulled 3 sigma [m] towards ``center`` (inside the obstacle but for the range noise)."""
    c = np.asarray(center, float)
    d = np.asarray(hits) - c
    n = np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    return c + d * np.maximum(1.0 - 3.0 * sigma_m / n, 0.0)


def _own_hits_held(shape: Superellipsoid, hits, sigma_m: float) -> float:
    """Share of ``hits`` inside ``shape`` once pulled 3 sigma [m] towards its centre (step 7)."""
    return float(np.mean(shape.contains(_pulled(hits, shape.center_m, sigma_m))))


def _hold_own_hits(cons, hits, center, yaw, sizes, exps, sigma_m: float, need: float, cap: float):
    """A shape that holds its own hits (step 7): the box holding both the shape and the hits (3 sigma out),
    as a superellipsoid of the shape's exponents, then of boxier ones (at least 8), scaled 1 - 2 x about its
    centre (no axis beyond ``cap`` [m] or its own size); the first holding ``need`` of the hits that no ray
    enters deeper than 0.95 x the tolerance (densely sampled), else of those free space accepts the one
    holding the most, if it holds more than ``shape`` -> (centre, sizes, exponents) or None."""
    c_, s_ = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c_, -s_, 0.0], [s_, c_, 0.0], [0.0, 0.0, 1.0]])
    loc = (np.asarray(hits) - np.asarray(center)) @ rot
    lo = np.minimum(-np.asarray(sizes), loc.min(axis=0) - 3.0 * sigma_m)
    hi = np.maximum(np.asarray(sizes), loc.max(axis=0) + 3.0 * sigma_m)
    mid = np.asarray(center) + rot @ (0.5 * (lo + hi))
    half = 0.5 * (hi - lo)
    top = np.maximum(half, cap)
    best, best_held = None, _own_hits_held(_shape(center, yaw, sizes, exps), hits, sigma_m)
    for ve in (np.asarray(exps, float), np.maximum(np.asarray(exps, float), 8.0)):
        for f in (1.0, 1.1, 1.25, 1.5, 2.0):
            s2 = np.minimum(half * f, top)
            held = _own_hits_held(_shape(mid, yaw, s2, ve), hits, sigma_m)
            if held <= best_held:
                continue
            if cons.depth(mid, yaw, s2, ve, samples=_DENSE[0], refine=_DENSE[1]) <= 0.95 * cons.tol:
                if held >= need:
                    return mid, s2, ve
                best, best_held = (mid, s2, ve), held
    return best


def _silhouette_rows(sil, rho: float, weight: float):
    """The silhouette rays as rows of the estimate: (origins, dirs, sigma) with the residual
    weight x d / sigma = d / (sigma_q sqrt(1 + (n - 1) rho)).

    A silhouette ray's edge lies uniformly in its gap (std sigma_q = gap x range / sqrt(12),
    independent of the range noise). The n rays of one side of a scan (``border_silhouette``'s side:
    one grid direction of the gap) bracket one edge, and an edge straight along the grid rows crosses
    every gap at the same offset: their errors share a correlation rho (1: the edge along the grid,
    one offset for all). n equicorrelated rows carry the information of n / (1 + (n - 1) rho)
    independent ones; scaling each row's sigma by sqrt(1 + (n - 1) rho) gives the side that
    information (generalised least squares with the equicorrelated covariance, to the side's mean).
    ``weight`` (``FitConfig.silhouette_weight``, which the residual multiplies in) is divided out.
    """
    so, sd, _, side, sq = sil
    if len(so) == 0:
        return so, sd, sq
    _, inv, cnt = np.unique(side, return_inverse=True, return_counts=True)
    n = cnt[inv.reshape(-1)].astype(float)
    eff = np.maximum(sq, 1e-6) * np.sqrt(1.0 + (n - 1.0) * rho)
    return so, sd, eff * (weight if weight > 0 else 1.0)


def _seen_from_inside(shape: Superellipsoid, hits: np.ndarray, directions: np.ndarray, sigma_m: float) -> float:
    """Share of hits whose point 3 sigma [m] back along the beam, towards the sensor, lies inside ``shape``.

    A ray reaches its return before it enters the obstacle, so for a shape that fits the hits on its
    seen face that point is outside but for the range noise (0.1 % beyond 3 sigma); a shape that holds the
    hits on its far side has it inside for most of them.
    """
    return float(np.mean(shape.contains(hits - 3.0 * sigma_m * directions)))
