"""A superellipsoid an avoider can trust: the fit of the rays as cast (hits and misses), grown per axis to
hold the obstacle, with each axis stated observed / bounded / unbounded (thesis eq. 4.40 model).

``fit_rays(origins, directions, ranges, max_range_m, ...)``:

1. **Estimate**: ``fit_superellipsoid`` of the hits, with every miss near the
   obstacle as a free-space row over its whole length, and the silhouette
   taken between each miss and its nearest hit (``rays.border_silhouette``:
   each gap its own width, no single inferred spacing). A silhouette row is
   the signed distance d of the gap's bisector ray over
   sigma_q sqrt(1 + (n - 1) rho) (``_silhouette_rows``): the edge lies
   uniformly in the gap, sigma_q = gap x range / sqrt(12), whatever the
   range noise; the n rays of one side of a scan (one grid direction of the
   gap) share the edge's offset in the grid, correlation rho
   (``silhouette_correlation``, 1: an edge along the grid rows, as the
   vertical edges of this family are in an az/el grid), so together they
   carry n / (1 + (n - 1) rho) gaps' information, not n. (Before: sigma
   floored at the range sigma and every ray independent - too weak at
   0.2 m, too strong at 0.07 m.) A cold fit is solved with the along-beam
   hit residual (``cold_hit_residual``: the range noise's own likelihood,
   std sigma at any incidence) unless the fitter's own pipeline
   (``FitConfig.hit_residual``, along-beam polish only for an observed
   depth) finds the depth loose: that fit is then kept (the along-beam
   solve alone can make a loose depth look observed). The free class is
   started four times (``extra_cold_starts`` = 3: the start box, turned
   45 deg, rounder and boxier exponents), the lowest cost kept: one start
   settled in a worse minimum often enough to cost the sigma-0.2 median IoU.
1b. **Exponent family**: p = q, or q apart from p where the BIC says the data pay for it
   (``sensors.shapes.safe_family``, ``SafetyConfig.exponent_family``).
2. **Observability** per semi-axis (a, b, c of the fit's frame): the
   data-only Gauss-Newton standard deviation of its log (priors and the
   circular tie removed, exponents free, ``FitResult.covariance_data``).
   Below ``observed_rel_std`` the axis is *observed*; a frontal flat face
   leaves the depth free (large std), whatever class the model choice took.
   With one horizontal extent hidden, the growth of step 4 is also tried
   with that axis along the line of sight (within ``view_align_max_deg`` of
   the fitted yaw: a face's yaw is loose, and what the rays cannot see lies
   straight behind it). An axis across the line of sight (more than 45 deg
   off it) is observed only if free space closes it: misses on both sides
   (``_closed_sides``: a miss beside a face closes its width, not its height),
   or a miss on one side and the hits' curvature along it (``_curved_along``);
   otherwise it is hidden and grown as in step 4 (a flat face cut by a
   pitching scan plane, a band of +-1.3 m of hits, fitted 0.8-1.1 m "observed").
3. **Observed axes** get a coverage margin from that covariance: the
   semi-axis grows by max(a (exp(z sigma_log a) - 1) + z sigma_c, f gap)
   (sigma_c: the centre's std along the axis, z = ``coverage_sigmas``; gap:
   the median hit-to-miss gap [m] of the silhouette rays bounding that axis,
   f = ``gap_fraction``: the Gauss-Newton covariance does not hold where in
   its gap an edge lies), the gap divided by max(sin angle(view, axis),
   ``min_sin_gap``): along an axis the rays run nearly along, a gap across
   them is that much longer (the back edge of a top face seen from theta
   above lies anywhere in gap / sin theta: "observed" depths seen over a
   grazing top or bottom face were 10-30 % short without it); the exponents
   become p + z sigma_p, r + z sigma_r (a
   superellipsoid with larger exponents and the same axes contains the
   smaller-exponent one). Where free space cannot give every axis its
   whole margin, all observed axes first take the largest common share of
   theirs (0.75, 0.5, 0.25) it lets in (the axis most along the line of
   sight on its far side: the hits hold its seen face), so that no axis
   takes all the room; then each axis, the most across the line of sight
   first (``_across_first``: the seen face's width and height, which the
   silhouette measures), takes what more it can. (In index order a depth
   margin on the far side, taken first and whole, ran into the misses past
   the back edge exactly where a margin of the face's height would, and
   left the face short: plates seen face-on from 15-18 deg covered
   0.83-0.93; the face's axes taken whole first left a deep block's short
   depth without its margin.)
4. **Unobserved axes** are grown on the sides the hits do not reach (the far
   side of a hidden depth), keeping the seen face in place, up to the prior
   size limit ``max_semi_axis_m`` (or ``size_bounds_m[1]`` without one) or
   until a ray would enter the shape deeper than the tolerance (the size
   ladder searched by bisection). Variants (the margins with the safe, the
   estimate's and rounder exponents, rounder in r or in p = q only, the bare
   estimate; each in the fitted and the line-of-sight yaw, a turned one also
   with its seen extents widened to the estimate's extent across its axes)
   are ranked: one some rung of which free space accepts first, then the
   share they hold of the estimate and of the estimate grown to the size
   limit, then volume. Status: *bounded* (by "free space" or the "prior")
   or *unbounded* (no limit but the size bound). The observed axes' margins
   a kept variant lacks are then tried again on it (as in step 3). A hidden
   vertical the hits span end to end (a band), stopped by misses on one side,
   grows on the other alone, boxy along it (``safe_steps._one_side``). Hits
   reaching one end of a vertical alone show that end (kept in place) only
   to a sensor beyond it: from between the ends they lie on a side face and
   nothing says where the obstacle ends, so it grows both ways (one way
   left a plate cut by a pitching scan 0.74 covered).
8. **A band** (``safe_band``): with the vertical hidden, the largest ball
   through the hits that free space accepts (it holds every smaller ball
   through the band on its side) replaces a smaller shape.
5. **Model choice**: a class whose estimate a miss enters deeper than the
   tolerance gives way to the other class's fit if that one is entered
   less; when the round / boxy evidence is within
   ``ambiguous_evidence`` of the BIC threshold (``FitResult.class_evidence``),
   the safe shape takes the larger of the two classes' exponents (the boxier,
   containing shape) and, for a round pick, its depth is judged like any
   other (step 2: the circular tie does not make a hidden depth observed).
6. **Misses are constraints**: no ray may enter the safe shape deeper than
   ``miss_tolerance_sigmas`` x sigma (a miss over its whole length, a hit ray
   up to 3 sigma before its return; ``ray_penetration_m``, an upper bound of
   the depth, tested at 0.85 of the tolerance for its sampling). An estimate
   entered deeper (its free-space rows are soft) is first thinned along the
   line of sight (its axis within 45 deg of the view, down to 0.25 x, the
   seen face kept: the extent the rays measure least, and the one the misses
   past a grazing face's back edge cut), then shrunk about its centre (down
   to 0.6 x) until none is (shrinking about the centre alone also cut the
   face's width and height: a 9.6 m wide slab 1.5 m deep seen from 14 deg
   above fitted 9.0 m wide, coverage 0.6-0.8); failing that the base is the box of the hits (in
   the estimate's yaw, the hits' principal axis or the line of sight; the
   estimate's or rounder exponents; up to 0.6 x), e.g. a bar seen from above
   fitted as a disc. Each observed axis's margin is tried whole and
   symmetric, whole on its far side, then scaled back. The final shape is
   checked with 48 + 8 samples per ray and shrunk about its centre (down to
   0.5 x) if still entered deeper than 0.95 x the tolerance. ``max_penetration_m`` reports the deepest entry left.
7. **Own hits**: a safe shape holding less than ``OWN_HITS_MIN`` of its own
   hits (pulled 3 sigma towards its centre) is replaced by the box of it and
   of them (``_hold_own_hits``, as far as free space lets it): in flight 6 of
   62 lidar shapes let their returns out, 2 all of them. Step 8 follows it.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from sensors.shapes.fit_config import FitConfig, FitResult
from sensors.shapes.fitting import fit_superellipsoid
from sensors.shapes.rays import RaySet, border_silhouette
from sensors.shapes.safe_band import widen_band
from sensors.shapes.safe_config import SafetyConfig
from sensors.shapes.safe_family import select_family
from sensors.shapes.safe_observe import _across, _closed_sides, _curved_along
from sensors.shapes.safe_steps import (
    _DENSE,
    _across_first,
    _axis_gaps,
    _Constraints,
    _entry,
    _grow_hidden,
    _hits_box,
    _hold_own_hits,
    _margins,
    _own_hits_held,
    _quarter_turned,
    _seen_from_inside,
    _shape,
    _silhouette_rows,
    _surface,
    _thin_along_view,
    _turned_sizes,
)
from uavsim.world.superellipsoid import Superellipsoid, superellipsoid_volume

__all__ = ["SafetyConfig", "AxisBound", "SafeFit", "fit_rays", "OnlineRayFitter"]

AXIS_STATUS = ("observed", "bounded", "unbounded")


@dataclass(frozen=True)
class AxisBound:
    """One semi-axis of the safe shape: status, its size [m], the estimate's data-only std of log size."""

    status: str  # "observed" | "bounded" | "unbounded"
    size_m: float
    std_rel: float
    source: str  # "data", "free space", "prior" or "size bound"


@dataclass(frozen=True)
class SafeFit:
    """A safe fit: ``shape`` (holds the obstacle), ``estimate`` (best fit), per-axis bounds, diagnostics."""

    shape: Superellipsoid
    estimate: Superellipsoid
    axes: tuple[AxisBound, AxisBound, AxisBound]
    fit: FitResult
    max_penetration_m: float  # deepest entry of any ray into ``shape`` (upper bound) [m]
    time_s: float
    n_hits: int
    n_misses: int


DEPTH_AXIS_COS = math.cos(math.radians(45.0))  # an axis within 45 deg of the line of sight is its depth
SEEN_FROM_INSIDE_MAX = 0.1  # share of hits an along-beam estimate may see from inside (noise: ~0.1 %)
OWN_HITS_MIN = 0.9  # a safe shape must hold this share of its own hits within 3 sigma (step 7)


def fit_rays(origins, directions, ranges, max_range_m: float, config: FitConfig | None = None,
             safety: SafetyConfig | None = None, init: Superellipsoid | None = None, seed: int = 0,
             scan_ids=None, hit_residual: str | None = None, silhouette_cache: dict | None = None) -> SafeFit:
    """Safe superellipsoid of one obstacle from rays as cast: ``ranges`` (N,) nan/inf for a miss.

    ``origins`` (3,) or (N, 3) [m], ``directions`` (N, 3), ``max_range_m`` the
    sensor's reach (a miss is free space up to it), ``scan_ids`` which scan
    each ray belongs to (default: one per origin). ``init`` warm-starts the
    estimate (``SafeFit.estimate`` of the previous fit). ``silhouette_cache``:
    per-scan border results to reuse and fill (``rays.border_silhouette``;
    valid while a scan id keeps its rays and the range sigma). Raises ValueError on malformed rays or fewer
    than 5 hits.
    """
    t0 = time.process_time()
    cfg = config or FitConfig()
    saf = safety or SafetyConfig()
    if init is not None and init.q != init.p and not cfg.independent_q and saf.exponent_family == "select":
        cfg = dataclasses.replace(cfg, independent_q=True)   # a warm refit keeps its family (step 1b)
    rays = RaySet.build(origins, directions, ranges, max_range_m, scan_ids)
    h = rays.hit
    if int(np.sum(h)) < 5:
        raise ValueError(f"fit_rays.ranges has {int(np.sum(h))} returns: need at least 5")
    sigma = cfg.range_sigma_m
    sil5, near = border_silhouette(rays, sigma, cache=silhouette_cache, with_sides=True)
    sil = sil5[:3]
    sil_fit = sil if saf.silhouette_correlation is None else _silhouette_rows(sil5, saf.silhouette_correlation,
                                                                              cfg.silhouette_weight)
    hits = rays.points
    kw = dict(init=init, seed=seed, scan_ids=rays.scan_ids[h], misses=near if len(near[0]) else None,
              silhouette=sil_fit, estimate_only=True, extra_starts=saf.extra_cold_starts)
    beam = saf.cold_hit_residual
    cold = init is None and hit_residual is None and beam not in (None, cfg.hit_residual)
    fit = fit_superellipsoid(hits, rays.origins[h], cfg, hit_residual=beam if cold else hit_residual, **kw)
    if cold:
        # the fitter's own pipeline (FitConfig.hit_residual, the along-beam polish only for an observed
        # depth) is asked too: a depth it finds loose is fitted by it (the along-beam residual's floored step at
        # the rounded edges of a flat face can make a loose depth look observed: a narrow face end-on at
        # sigma 0.2 m fitted 0.33 m deep); where the two depth tests agree the along-beam fit is kept. And an
        # along-beam fit must see its hits from outside: from a cold start it can settle with the hits on its
        # far side (a 2 m ball fitted 4 m in front of its own returns), which _seen_from_inside tells.
        own = fit_superellipsoid(hits, rays.origins[h], cfg, **kw)
        if (own.depth_unobserved and not fit.depth_unobserved) or (
                _seen_from_inside(fit.estimate, hits, rays.directions[h], sigma)
                > max(SEEN_FROM_INSIDE_MAX, _seen_from_inside(own.estimate, hits, rays.directions[h], sigma))):
            fit = dataclasses.replace(own, nfev=fit.nfev + own.nfev)
    est = fit.estimate
    cons = _Constraints(rays, sigma, saf.miss_tolerance_sigmas * sigma)
    alt = fit.alternative
    if alt is not None and _entry(cons, est) > cons.test_tol and _entry(cons, alt) < _entry(cons, est):
        # the selected class's estimate lets a miss in (a model choice may not make a fit unsafe): the
        # other class's, refitted from itself (its own covariance), if the free space says it is better
        refit = fit_superellipsoid(hits, rays.origins[h], cfg, init=alt, seed=seed,
                                   scan_ids=rays.scan_ids[h], misses=near if len(near[0]) else None,
                                   silhouette=sil_fit, estimate_only=True)
        if _entry(cons, refit.estimate) < _entry(cons, est):
            fit = dataclasses.replace(refit, alternative=est, class_evidence=-fit.class_evidence,
                                      nfev=fit.nfev + refit.nfev)
            est = fit.estimate
    if init is None and saf.exponent_family == "select" and not cfg.independent_q and not fit.round_section:
        fit = select_family(fit, cons, hits, rays.origins[h], cfg, kw)
        est = fit.estimate
    center = np.array(est.center_m)
    yaw = est.yaw_rad
    sizes = est.sizes_m.copy()
    exps = est.exponents.copy()
    cov = np.asarray(fit.covariance_data)
    std_log = np.sqrt(np.maximum(np.diag(cov)[3:6], 0.0))
    std_exp = np.sqrt(np.maximum(np.diag(cov)[[7, 9 if len(cov) > 9 else 7, 8]], 0.0))  # p, q, r
    view = np.mean(rays.origins[h], axis=0) - center
    if fit.round_section:
        # a round section has no yaw of its own: put its x axis along the view, and a = b share one std
        yaw = math.atan2(view[1], view[0])
        std_log[:2] = np.max(std_log[:2])
    # an estimate at its lower size bound is not observed: the bound stopped it (no covariance at an active bound)
    observed = (std_log < saf.observed_rel_std) & (sizes > cfg.size_bounds_m[0] * (1.0 + 1e-6))
    # an axis across the view is observed only where free space closes it (module docstring, step 2)
    closed = _closed_sides(sil5, rays, center, yaw)
    for j in range(3):
        if observed[j] and _across(view, yaw, j) and not np.all(closed[j]):
            observed[j] = bool(np.any(closed[j])) and _curved_along(hits, center, yaw, view, j, sigma)
    view_yaw = None
    if observed[0] != observed[1]:
        # one horizontal extent hidden: the yaw a face shows is loose too (and biased when the exponents
        # are), and a depth grown a few degrees off the line of sight runs into the rays beside the face;
        # the rays hide what lies straight behind it: the hidden axis along the view is tried as well
        j = 0 if not observed[0] else 1
        target = math.atan2(view[1], view[0]) - j * math.pi / 2
        target += math.pi * round((yaw - target) / math.pi)
        if abs(target - yaw) <= math.radians(saf.view_align_max_deg):
            view_yaw = target
    c_, s_ = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c_, -s_, 0.0], [s_, c_, 0.0], [0.0, 0.0, 1.0]])
    cen_std = np.sqrt(np.maximum(np.diag(rot.T @ cov[:3, :3] @ rot), 0.0))
    z = saf.coverage_sigmas
    lo_e, hi_e = cfg.exponent_bounds
    safe_exps = np.minimum(exps + z * std_exp, hi_e)
    alt = fit.alternative
    if alt is not None and abs(fit.class_evidence) < saf.ambiguous_evidence:
        safe_exps = np.maximum(safe_exps, np.minimum(alt.exponents, hi_e))
    # the silhouette's own floor: an edge lies anywhere in the gap between its last hit and first miss
    floor = saf.gap_fraction * math.sqrt(12.0) * _axis_gaps(sil, center, yaw, sizes)
    # a gap across the line of sight is longer along an axis the rays run nearly along (the back edge of
    # a top face seen from a few degrees above: gap / sin(elevation)), up to 1 / min_sin_gap times
    sin_view = np.sqrt(np.maximum(1.0 - ((view / (np.linalg.norm(view) + 1e-12)) @ rot) ** 2, 0.0))
    floor = floor / np.maximum(sin_view, saf.min_sin_gap)
    with np.errstate(over="ignore"):   # an unobservable axis's std_log is huge: inf, and unused (not observed)
        add = np.maximum(sizes * np.expm1(z * std_log) + z * cen_std, floor)
    grown = sizes + np.where(observed, add, 0.0)
    far = -np.sign(view @ rot)  # per local axis, the side away from the sensor
    far[far == 0] = 1.0
    # only rays that can reach any candidate shape (a sphere round the estimate holding all of them)
    cap = saf.max_semi_axis_m if saf.max_semi_axis_m is not None else cfg.size_bounds_m[1]
    reach = np.where(observed, 2.0 * grown - sizes, 2.0 * max(cap, float(np.max(grown))))
    cons.keep_near(center, yaw, reach + 1e-6)
    # misses are constraints on the estimate too: one entered deeper than the tolerance (its free-space
    # rows are soft) is shrunk until none is; failing that, the margins may at least not make it worse
    depth_k = -1
    if not cons.admits(center, yaw, sizes, exps, samples=10, refine=6):
        # first the extent along the line of sight alone, its seen face kept (module docstring, step 6)
        thinned = _thin_along_view(cons, center, rot, yaw, sizes, exps, view, far, DEPTH_AXIS_COS,
                                   hits + 3.0 * sigma * rays.directions[h])
        if thinned is not None:
            depth_k, (center, sizes) = 0, thinned
    if depth_k < 0 and not cons.admits(center, yaw, sizes, exps, samples=10, refine=6):
        shrink = np.linspace(0.98, 0.6, 20)
        k = cons.first_ok(((center, sizes * f, exps) for f in shrink), yaw)
        if k >= 0:
            sizes = sizes * shrink[k]
        else:
            # the estimate itself is wrong where free space says so (e.g. a bar seen from above fitted as a
            # disc): the safe shape is built on the box of the hits instead (module docstring, step 6)
            fb = _hits_box(cons, hits, center, yaw, exps, view, lo_e)
            if fb is not None:
                if _quarter_turned(fb[1], yaw):
                    safe_exps = safe_exps[[1, 0, 2]]   # p and q go with their faces (q apart; p = q: the same)
                center, yaw, sizes, exps = fb
                safe_exps = np.maximum(safe_exps, exps) if np.all(safe_exps >= exps) else exps.copy()
                c_, s_ = math.cos(yaw), math.sin(yaw)
                rot = np.array([[c_, -s_, 0.0], [s_, c_, 0.0], [0.0, 0.0, 1.0]])
                far = -np.sign(view @ rot)
                far[far == 0] = 1.0
            else:
                cons.test_tol = cons.depth(center, yaw, sizes, exps) + 1e-9
    grown = sizes + np.where(observed, add, 0.0)
    est_center, base_yaw = center.copy(), yaw  # the base the margins grow (the estimate, or the hits' box)
    center, out, safe_exps = _margins(cons, center, rot, yaw, sizes, grown, observed, far, exps, safe_exps,
                                      order=_across_first(view, rot))
    # unobserved axes: grow the sides the hits do not reach, up to free space or the size limit
    axes = []
    base_surface = _surface(est_center, sizes, exps, base_yaw)
    # the seen face of a hidden depth moves this much towards the sensor (its range noise and, across the
    # face, its yaw's uncertainty), where free space lets it
    yaw_std = math.sqrt(max(float(cov[6, 6]), 0.0)) if not fit.round_section else 0.0
    front = z * sigma + math.tan(min(z * yaw_std, 0.2)) * float(np.max(sizes[:2]))
    sensor_z = (float(np.min(rays.origins[h, 2])), float(np.max(rays.origins[h, 2])))
    n_grown = 0  # hidden axes grown so far (the bare-estimate variant is tried for the first one only:
    # for a later one it would drop the earlier one's growth)
    for i in range(3):
        if observed[i]:
            axes.append(AxisBound("observed", float(out[i]), float(std_log[i]), "data"))
            continue
        if out[i] >= cap:
            axes.append(AxisBound("bounded" if saf.max_semi_axis_m is not None else "unbounded", float(out[i]),
                                  float(std_log[i]), "prior" if saf.max_semi_axis_m is not None else "size bound"))
            continue
        # with the margins and the safe exponents, then (if free space stops it) with the estimate's
        # exponents, rounder ones (half-way to the lower bound: a boxy corner may be what the rays beside
        # it cut) and with the estimate itself: the variant reaching the largest volume is kept
        rounder = 0.5 * (exps + lo_e)
        variants = [(center, out, safe_exps), (center, out, exps), (center, out, rounder),
                    (center, out, np.array([safe_exps[0], safe_exps[1], rounder[2]])),
                    (center, out, np.array([rounder[0], rounder[1], safe_exps[2]]))]
        if n_grown == 0:
            variants.append((est_center, sizes, exps))
        n_grown += 1
        yaws = [yaw] if view_yaw is None else [yaw, view_yaw]
        # what a variant should hold: the estimate, and the estimate grown to the size limit behind its
        # seen face (in each yaw tried): the share of those surface points held ranks the variants,
        # then the volume
        wanted = [base_surface] + [_surface(*_grow_hidden(None, hits, est_center, vy, sizes, exps, i, cap, 0,
                                                          front=front, sensor_z=sensor_z)[:3], vy) for vy in yaws]
        wanted = np.vstack(wanted)
        best = None
        tried = []
        for (vc, vs, ve), vy in ((v, y) for v in variants for y in yaws):
            if vy != yaw:  # turned: the seen extents also as the estimate's extents across the new axes
                wide = _turned_sizes(base_surface, vc, vy, vs, sizes, i)
                if np.any(wide > vs):
                    tried.append((vc, wide, ve, vy))
            tried.append((vc, vs, ve, vy))
        for vc, vs, ve, vy in tried:
            got = _grow_hidden(cons, hits, vc, vy, vs, ve, i, cap, saf.growth_iterations, front=front,
                               box_exp=hi_e, sigma_m=sigma, own_min=OWN_HITS_MIN, sensor_z=sensor_z)
            held = float(np.mean(_shape(got[0], got[4], got[1], got[2]).gamma(wanted) <= 1.0 + 1e-6))
            # a variant free space rejects even at its smallest rung ranks last
            rank = (got[5], round(held, 2), superellipsoid_volume(*got[1], got[2][0], got[2][1], got[2][2]))
            if best is None or rank > best[0]:
                best = (rank, *got)
            if got[3] and held >= 0.995:
                break  # at the size limit holding all that is wanted: the first such variant is kept
        _, center, out, safe_exps, at_cap, yaw, _ok = best
        if at_cap:
            status = ("bounded", "prior") if saf.max_semi_axis_m is not None else ("unbounded", "size bound")
        else:
            status = ("bounded", "free space")
        axes.append(AxisBound(status[0], float(out[i]), float(std_log[i]), status[1]))
    if n_grown and np.any(observed):
        # the variant kept may lack the observed axes' margins (free space stopped the grown ones): they
        # are tried again on it, as far as free space lets them (step 3 on the grown shape)
        c_, s_ = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c_, -s_, 0.0], [s_, c_, 0.0], [0.0, 0.0, 1.0]])
        far = -np.sign(view @ rot)
        far[far == 0] = 1.0
        target = np.where(observed, np.maximum(out, grown), out)
        if np.any(target > out):
            center, out, safe_exps = _margins(cons, center, rot, yaw, out, target, observed, far, safe_exps,
                                              safe_exps, order=_across_first(view, rot))
    # the final check, sampled densely (a long grazing chord can slip between the search's samples): a
    # shape still entered deeper than the tolerance is shrunk about its centre until none is
    entered = cons.depth(center, yaw, out, safe_exps, samples=_DENSE[0], refine=_DENSE[1])
    if entered > 0.95 * cons.tol:
        for f in np.linspace(0.98, 0.5, 25):
            entered = cons.depth(center, yaw, out * f, safe_exps, samples=_DENSE[0], refine=_DENSE[1])
            if entered <= 0.95 * cons.tol:
                out = out * f
                break
        else:
            entered = cons.depth(center, yaw, out, safe_exps, samples=_DENSE[0], refine=_DENSE[1])
    if _own_hits_held(_shape(center, yaw, out, safe_exps), hits, sigma) < OWN_HITS_MIN:
        # the shape lets its own returns out (module docstring, step 7): the box of it and of them instead
        got = _hold_own_hits(_Constraints(rays, sigma, cons.tol), hits, center, yaw, out, safe_exps, sigma,
                             OWN_HITS_MIN, cap)
        if got is not None:
            center, out, safe_exps = got
            entered = _Constraints(rays, sigma, cons.tol).depth(center, yaw, out, safe_exps, samples=_DENSE[0],
                                                                 refine=_DENSE[1])
    if not observed[2]:
        # a band of hits shows the horizontal extents at its own heights only (module docstring, step 8)
        got = widen_band(rays, hits, sigma, cons.tol, center, yaw, out, safe_exps, lo_e, cap, saf.growth_iterations,
                         OWN_HITS_MIN, z)
        if got is not None:
            center, yaw, out, safe_exps, entered, at_cap = got
            st = (("bounded", "prior") if saf.max_semi_axis_m is not None else ("unbounded", "size bound")) \
                if at_cap else ("bounded", "free space")
            axes = [AxisBound(st[0], float(out[j]), float(std_log[j]), st[1]) for j in range(3)]
    axes = [dataclasses.replace(ax, size_m=float(out[j])) for j, ax in enumerate(axes)]
    shape = _shape(center, yaw, out, safe_exps)
    estimate = est
    if init is not None:
        shape = dataclasses.replace(shape, velocity_mps=init.velocity_mps)
    return SafeFit(shape=shape, estimate=estimate, axes=tuple(axes), fit=fit,
                   max_penetration_m=entered, time_s=time.process_time() - t0,
                   n_hits=int(np.sum(h)), n_misses=int(np.sum(~h)))


class OnlineRayFitter:
    """Accumulates one obstacle's rays (hits and misses) over scans and refits, warm-started from the last
    estimate: every later view's free space bounds what the earlier ones left hidden."""

    def __init__(self, max_range_m: float, config: FitConfig | None = None, safety: SafetyConfig | None = None,
                 seed: int = 0) -> None:
        self.max_range_m = float(max_range_m)
        self.config = config or FitConfig()
        self.safety = safety or SafetyConfig()
        self.seed = int(seed)
        self._o: list[np.ndarray] = []
        self._d: list[np.ndarray] = []
        self._r: list[np.ndarray] = []
        self.last: SafeFit | None = None
        self._borders: dict = {}  # each scan's silhouette, computed once

    def add_scan(self, origins, directions, ranges) -> SafeFit:
        """Add one scan's rays of this obstacle and refit."""
        one = RaySet.build(origins, directions, ranges, self.max_range_m)
        self._o.append(one.origins)
        self._d.append(one.directions)
        self._r.append(one.ranges)
        init = self.last.estimate if self.last is not None else None
        mode = None
        if self.last is not None and not self.last.fit.safe_depth_used and self.config.polish_residual:
            mode = self.config.polish_residual
        ids = np.concatenate([np.full(len(r), i) for i, r in enumerate(self._r)])
        self.last = fit_rays(np.vstack(self._o), np.vstack(self._d), np.concatenate(self._r), self.max_range_m,
                             self.config, self.safety, init=init, seed=self.seed + len(self._r), scan_ids=ids,
                             hit_residual=mode, silhouette_cache=self._borders)
        return self.last
