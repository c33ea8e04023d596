"""Free-space-aware superellipsoid fit (thesis eq. 4.40) to accumulated partial range returns.

Input: hit points (N, 3) [m, world] and the sensor position of each return
(N, 3) (each ray runs from its origin to its hit). Unknowns (9): centre (3),
log semi-axes (3), yaw, horizontal exponent p = q and vertical exponent r
(horizontally symmetric shapes: boxes, vertical cylinders; p = q keeps the
90-degree yaw ambiguity harmless). The thesis fits nothing; eq. 4.40 is only
its obstacle model.

Residuals, solved by ``scipy.optimize.least_squares`` (trf, bounds). The
residual vector and its exact Jacobian are compiled (``fit_kernel``, numba;
``_Problem.residuals_batch`` is the vectorised numpy reference they are tested
against):

- **hits**: signed distance of each hit to the surface / sigma, with the
  supporting-plane distance n . (x - x/s) of
  ``Superellipsoid.surface_distance_lower_bound`` (x/s the radial projection,
  here with a closed-form first-order s, see ``signed_distance_local``):
  exact on flat faces, first-order exact near the surface, negative inside.
  This normal distance drives the class selection, the depth-observability
  test and the safe refit.
- **along-beam polish** (``polish_residual = "beam"``): a fit whose depth is
  observed is then refined with the range error along each beam
  (``beam_distance_local``: two Newton steps along the beam to the surface
  crossing), the residual the noise model actually has. The normal distance
  of a return with range error eta is eta cos(i) + eta^2 sin^2(i) kappa / 2
  (i the incidence, kappa the curvature): its std is sigma cos(i), not sigma,
  and at grazing incidence on a curved face its mean is positive, which a
  short arc's nearly degenerate radius / centre-depth pair turns into a
  small radius. Measured: 2-D arc (R 2.5 m at 60 m, sigma 0.2 m, 2000
  seeds) radius bias -0.030 m with the normal distance, +0.006 m along the
  beam; frontal cylinders (30 seeds, ``tests/test_fitting.py``, median
  log radius error) -1.25 % -> +0.15 % at sigma 0.2 m, -0.36 % -> -0.05 %
  at 0.07 m (noise-free: -0.03 %). Warm refits after a
  polished fit use it directly. It is *not* used for the whole fit: its
  floored first step at the rounded edges of a flat face lets exponents run
  to their bound and made one-face boxes unsafe (box frontal sigma 0.2 safe
  fraction 0.93 -> 0.60 when used everywhere).
- **free space**: the point on each ray ``free_space_margin_sigmas`` sigma
  before its hit (so range noise does not push the surface back) must be
  outside: hinge min(0, d) / sigma.
- **silhouette**: the beam next to the outermost returns of a scan missed,
  so the silhouette ends between the last hit and the next beam. The beam
  spacing is estimated from the returns (median nearest-neighbour angle in a
  gnomonic chart per scan); the convex hull of the returns' directions is
  offset outward by ``silhouette_offset_spacings`` (half) a spacing and the
  surface is asked to be tangent to those virtual rays: residual =
  weight x (min over the ray of d) / sigma_sil, sigma_sil = spacing x range /
  sqrt(12) (the uniform position of an edge between two beams). Without it
  the fit sits on the last hits, biased small by half a spacing per edge
  (measured: volume ratio 0.89 at sigma 0.2 m). It assumes the neighbouring
  beam was not blocked by something nearer.
- **depth prior**: a weak residual (log ratio / 0.5) pulls the extent along
  the mean horizontal view direction towards ``depth_to_width`` (1) x the
  width across it.
- **shape class** (model selection): a cold fit is run with a free section
  and with a circular one (p = q = 1, a = b tied); the circular one is kept
  unless the free one lowers the cost by more than the BIC penalty ln(N)
  for its two extra parameters.
- **safe depth**: depth is not observable from one flat face. After the fit,
  the data-only Gauss-Newton standard deviation of the depth (exponents
  held, ``_Problem.depth_std``) is compared with ``depth_observed_rel_std``
  x width; above it the fit is redone with the depth pulled hard to
  ``safe_depth_to_width`` (4/3) x width and the silhouettes at their bound
  (one spacing out), exponents frozen: the shape a planner can trust when
  the hidden depth/width is at most 4/3. ``FitResult.estimate`` keeps the
  unsafe best estimate, which warm starts use.
- **coverage margin**: from the Gauss-Newton covariance of the final fit,
  the standard deviation sigma_V of log volume; the sizes are grown by the
  smallest log-volume margin M = max(0, z sigma_V + ln(coverage_target))
  (z = ``coverage_confidence_sigmas`` = 1.65, target 0.95), shared among
  the axes in proportion to their variances: the output then holds 95 % of
  the true volume with ~95 % confidence *if* the covariance were the whole
  error (it is not: silhouette sampling and small biases are not in it, so
  the measured rate is lower). Precise fits are not grown at all; the
  margin is capped at ``coverage_margin_max_rel`` (ln 2: an estimate so
  uncertain that doubling its volume does not cover it cannot meet "<= 2x"
  either, and an uncapped margin turned sparse fits into kilometre-sized
  shapes), and every output size stays within ``size_bounds_m``.
- **size prior**: a weak log-normal prior on each semi-axis
  ((log a - log ``size_prior_m``) / ``size_prior_log_sigma``, 5 m and 1.5 by
  default): negligible against 200 returns, it keeps the extents that sparse
  returns leave unobserved (a rangefinder's few hits on one face: the height
  and the width along the hits are free) at obstacle size instead of letting
  them drift to the bound (measured before it existed, in the closed loop:
  fits 1000 m tall, c at the 500 m bound).
- size and exponent bounds (``size_bounds_m``, ``exponent_bounds``).

Warm start: ``init`` (the previous estimate) replaces the cold
initialisation (the baseline's box, symmetric completion, with its depth set
to its width) and keeps its shape class.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np

from sensors.shapes.fit_config import FitConfig, FitResult  # noqa: E402,F401
from sensors.shapes.fit_problem import (  # noqa: E402,F401
    _SPHERE,
    _SPHERE_SIGN,
    _check_inputs,
    _cold_starts,
    _fibonacci_sphere,
    _plane_distance,
    _Problem,
    _silhouette_rays,
    _Solution,
    _solve,
    _sum3,
    _theta_of,
    beam_distance_local,
    signed_distance_local,
)
from uavsim import fastpath
from uavsim.world.superellipsoid import Superellipsoid, superellipsoid_volume

__all__ = ["FitConfig", "FitResult", "fit_superellipsoid", "OnlineShapeFitter", "signed_distance_local",
           "beam_distance_local", "warm_up"]


def fit_superellipsoid(points, origins, config: FitConfig | None = None,
                       init: Superellipsoid | None = None, seed: int = 0, scan_ids=None,
                       hit_residual: str | None = None, misses=None, silhouette=None,
                       estimate_only: bool = False, extra_starts: int = 0) -> FitResult:
    """Fit a superellipsoid to returns ``points`` (N, 3) cast from ``origins`` (N, 3) or (3,).

    ``init``: warm start (e.g. the previous fit of the same obstacle; its
    velocity is kept). ``scan_ids`` (N,): which scan (beam pattern) each return
    belongs to, for the silhouette term; default: one scan per distinct
    origin. The silhouettes use all returns; the hit and free-space terms use
    at most ``config.max_points`` of them (seeded subsample). ``time_s`` is
    the CPU time of the fit (``time.process_time``: one thread, not counting
    time the OS gave to other processes). ``hit_residual``: the residual of
    the main solve ("normal" or "beam"; default ``config.hit_residual``);
    ``OnlineShapeFitter`` passes "beam" after a depth-observed fit, which
    makes the warm refit a single along-beam solve (a caller with a bare
    ``init`` gets the normal solve plus the polish: about twice the time).
    Raises ValueError on an empty or malformed cloud (fewer than 5 returns
    included).

    Rays as cast (``sensors.shapes.safe_fit.fit_rays`` passes them):
    ``misses`` = (origins (M, 3), unit directions (M, 3), lengths (M,) [m])
    are rays that recorded no return: free-space hinge rows over their whole
    length (not ``free_space_margin_sigmas`` short of a hit). ``silhouette``
    = (origins (K, 3), unit directions (K, 3), sigma (K,) [m]) replaces the
    silhouette rays inferred from one beam spacing per scan. With
    ``estimate_only`` the safe-depth refit and the coverage margin are
    skipped: ``shape`` is the best estimate. ``extra_starts`` (cold fits): up to 3 more starts of the
    free class (the start box turned 45 deg, rounder and boxier exponents); the lowest cost of the free
    starts is the free class's fit (default 0: the single start of the point-cloud path).
    """
    if _FAST.state is None:
        _FAST.is_on()   # the compiled kernels' self-check, once per process (uavsim.fastpath)
    cfg = config or FitConfig()
    t0 = time.process_time()
    pts, org = _check_inputs(points, origins)
    if scan_ids is None:
        _, inv = np.unique(np.round(org, 3), axis=0, return_inverse=True)
    else:
        inv = np.asarray(scan_ids).reshape(-1)
        if inv.shape != (len(pts),):
            raise ValueError(f"fit_superellipsoid.scan_ids has shape {inv.shape}: must be ({len(pts)},)")
    # solve in a frame centred on the cloud (xtol is relative to |theta|)
    shift = np.round(pts.mean(axis=0), 0)
    pts, org = pts - shift, org - shift
    if silhouette is not None:
        so, sd, ss = (np.asarray(v, float) for v in silhouette)
        sil = safe_sil = (so.reshape(-1, 3) - shift, sd.reshape(-1, 3), ss.reshape(-1))
    elif cfg.silhouette_offset_spacings > 0 and cfg.silhouette_weight > 0:
        sil = _silhouette_rays(pts, org, inv.ravel(), cfg)
        safe_sil = (pts, org, inv.ravel())  # computed when the safe mode needs it
    else:
        sil = safe_sil = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    if len(pts) > cfg.max_points:
        keep = np.sort(np.random.default_rng(seed).choice(len(pts), cfg.max_points, replace=False))
        pts, org = pts[keep], org[keep]
    if misses is not None:
        mo, md, mt = (np.asarray(v, float) for v in misses)
        misses = (mo.reshape(-1, 3) - shift, md.reshape(-1, 3), mt.reshape(-1))
    prob = _Problem(pts, org, cfg, sil, safe_sil, misses=misses)
    main_mode = hit_residual or cfg.hit_residual
    if main_mode not in ("normal", "beam"):
        raise ValueError(f"fit_superellipsoid.hit_residual = {hit_residual!r}: must be 'normal' or 'beam'")
    prob.hit_mode = main_mode
    lo_s, hi_s = math.log(cfg.size_bounds_m[0]), math.log(cfg.size_bounds_m[1])
    lo_e, hi_e = cfg.exponent_bounds

    def bounds(round_section: bool):  # round section: p = q = exponent_bounds[0] (and a = b)
        hi_p = lo_e + 1e-9 if round_section else hi_e
        q = ([lo_e], [hi_p]) if cfg.independent_q else ([], [])  # q (the 10th parameter) as p
        return (np.array([-np.inf] * 3 + [lo_s] * 3 + [-np.inf, lo_e, lo_e] + q[0]),
                np.array([np.inf] * 3 + [hi_s] * 3 + [np.inf, hi_p, hi_e] + q[1]))

    if init is not None:
        th_init = _theta_of(init, cfg)
        th_init[:3] -= shift
        circular = bool(init.p <= lo_e + 1e-6 and abs(math.log(init.a_m / init.b_m)) < 0.02
                        and (not cfg.independent_q or init.q <= lo_e + 1e-6))
        starts = [(th_init, circular)]
    else:
        starts = list(zip(_cold_starts(prob, pts, org, cfg), (False, True)))
        starts += [(th, False) for th in _extra_starts(starts[0][0], cfg)[:max(0, int(extra_starts))]]
    sols = []
    nfev = 0
    for th0, round_section in starts:
        prob.tie_weight = 200.0 if round_section else 0.0
        lb, ub = bounds(round_section)
        th0 = np.clip(th0, lb, ub)
        sol = _solve(prob, th0, lb, ub)
        nfev += sol.nfev
        sols.append((sol, round_section))
    if len(sols) > 2:  # several free starts: the free class's fit is the lowest cost of them
        sols = [min((s_ for s_ in sols if not s_[1]), key=lambda s_: s_[0].cost), sols[1]]
    # model selection (BIC): the circular section (p = q = 1, a = b) has two parameters less
    penalty = math.log(prob.n_hit)
    best, round_section = min(sols, key=lambda sr: sr[0].cost - (penalty if sr[1] else 0.0))
    lb, ub = bounds(round_section)
    prob.tie_weight = 200.0 if round_section else 0.0
    # depth observability: if the data leave it loose, refit with the safe depth prior
    # (a cold fit asks it with the normal-distance residual: the along-beam one's floored first
    # step at the rounded edges of a flat face makes the depth look observed when it is not;
    # measured with the along-beam residual everywhere: box frontal safe fraction 0.93 -> 0.63 at
    # sigma 0.2. A warm along-beam fit follows a depth-observed one and uses its own Jacobian.)
    if main_mode != "normal" and init is None:
        prob.hit_mode = "normal"
        depth_std = prob.depth_std(best.x, prob.jacobian(best.x), circular=round_section)
        prob.hit_mode = main_mode
    else:
        depth_std = prob.depth_std(best.x, best.jac, circular=round_section)
    safe_used = depth_std > cfg.depth_observed_rel_std * prob.width
    # the rejected class, its evidence and the data-only covariance of the selected one (free class)
    other = [s_ for s_, r_ in sols if r_ != round_section]
    evidence = (sols[1][0].cost - sols[0][0].cost) - penalty if len(sols) == 2 else float("nan")
    if cfg.polish_residual and not safe_used and main_mode != cfg.polish_residual:
        # depth observed: polish the selected fit with the along-beam residual (same class and bounds)
        prob.hit_mode = cfg.polish_residual
        pol = _solve(prob, best.x, lb, ub)
        nfev += pol.nfev
        best = pol
    th_est = best.x.copy()
    th_est[:3] += shift
    estimate = prob.shape_of(th_est)
    cov_data = None
    if estimate_only:  # (the rays-as-cast path, safe_fit: an extra Jacobian the point-cloud path skips)
        tie = prob.tie_weight
        prob.tie_weight = 0.0
        # without the tie the solve's own Jacobian at best.x is the one asked (the same kernel, arguments, point)
        cov_data = _data_covariance(best.jac if tie == 0.0 else prob.jacobian(best.x), prob.n_res - prob.n_prior)
        prob.tie_weight = tie
    alternative = None
    if other:
        th_alt = other[0].x.copy()
        th_alt[:3] += shift
        alternative = prob.shape_of(th_alt)
    depth_loose = bool(safe_used)
    if estimate_only:
        safe_used = False
    if safe_used:
        prob.hit_mode = cfg.hit_residual
        prob.use_safe_mode()
        # the safe refit moves the extents only: the exponents stay those the faces showed
        lb, ub = lb.copy(), ub.copy()
        lb[7:] = np.maximum(lb[7:], best.x[7:] - 1e-9)
        ub[7:] = np.minimum(ub[7:], best.x[7:] + 1e-9)
        safe = _solve(prob, np.clip(best.x, lb, ub), lb, ub)
        nfev += safe.nfev
        best = safe
    th = best.x.copy()
    th[:3] += shift
    # size uncertainty (Gauss-Newton, all residuals and priors) and the safety margin
    size_std, vol_std = _size_std(best.jac, th, circular=round_section)
    margin = 0.0
    if cfg.coverage_confidence_sigmas > 0 and not estimate_only:
        # smallest growth making P(volume >= target x true) >= the confidence, shared out by variance
        margin = max(0.0, cfg.coverage_confidence_sigmas * vol_std + math.log(cfg.coverage_target))
        margin = min(margin, cfg.coverage_margin_max_rel)
        if margin > 0:
            th[3:6] += margin * size_std**2 / np.sum(size_std**2)
    if cfg.safety_sigmas > 0 and not estimate_only:
        th[3:6] += cfg.safety_sigmas * size_std
    th[3:6] = np.clip(th[3:6], lo_s, hi_s)  # the output stays within the size bounds too
    shape = prob.shape_of(th)
    if init is not None:
        shape = dataclasses.replace(shape, velocity_mps=init.velocity_mps)
        estimate = dataclasses.replace(estimate, velocity_mps=init.velocity_mps)
    return FitResult(shape=shape, cost=float(best.cost), nfev=nfev,
                     time_s=time.process_time() - t0, n_points=len(pts),
                     depth_std_m=depth_std, safe_depth_used=bool(safe_used), estimate=estimate,
                     size_std_rel=tuple(float(v) for v in size_std), volume_std_rel=float(vol_std),
                     coverage_margin_rel=float(margin), hit_residual=prob.hit_mode,
                     round_section=bool(round_section), class_evidence=float(evidence),
                     alternative=alternative, covariance_data=cov_data,
                     depth_unobserved=depth_loose)


def _extra_starts(th0: np.ndarray, cfg: FitConfig) -> list[np.ndarray]:
    """More free-class starts about the first one: the box turned 45 deg (its two horizontal extents
    averaged), rounder (p = q = r = 2) and boxier (8) exponents."""
    lo, hi = cfg.exponent_bounds
    turned = th0.copy()
    turned[6] += math.pi / 4
    turned[3:5] = np.mean(th0[3:5])
    rounder, boxier = th0.copy(), th0.copy()
    rounder[7:] = np.clip(2.0, lo, hi)
    boxier[7:] = np.clip(8.0, lo, hi)
    return [turned, rounder, boxier]


def warm_up() -> None:
    """Load (or, on a fresh machine, compile: ~20 s once, then cached) the compiled fit kernels.

    Their first call in a process costs ~0.05-0.3 s of loading; a caller that times its fits (the
    closed loop) can call this once at set-up so the first fit is not charged for it.
    """
    pts = np.array([[10.0, 0.1 * i, 0.05 * (i % 3)] for i in range(8)])
    fit_superellipsoid(pts, np.zeros(3), FitConfig())


def _data_covariance(jac: np.ndarray, n_data: int) -> np.ndarray:
    """Gauss-Newton covariance (P, P) of theta from the data rows only (hits, free space, silhouettes).

    The priors and the circular tie are left out (the tie row is zeroed by the caller), so a size the
    data leave free has a large variance rather than the prior's. Regularised by 1e-9 x the mean
    diagonal (a column the data do not touch, e.g. the yaw of a round section, stays finite).
    """
    j = jac[:n_data]
    info = j.T @ j
    n = info.shape[0]
    info += 1e-9 * (np.trace(info) / n + 1e-12) * np.eye(n)
    return np.linalg.inv(info)


def _size_std(jac: np.ndarray, th: np.ndarray, circular: bool) -> tuple[np.ndarray, float]:
    """Std of log a, log b, log c and of log volume (relative errors) from the final Jacobian.

    Gauss-Newton covariance (J^T J)^-1 of all residuals (data and priors);
    the log-volume gradient is 1 for each log size plus d log V / d exponent
    from ``superellipsoid_volume``. In the circular class the yaw is left out.
    """
    P = jac.shape[1]
    cols = [k for k in range(P) if k != 6] if circular else list(range(P))
    j = jac[:, cols]
    info = j.T @ j
    info += 1e-9 * (np.trace(info) / len(cols) + 1e-12) * np.eye(len(cols))
    cov = np.linalg.inv(info)
    a, b, c = np.exp(th[3:6])
    h = 1e-6
    g_full = np.zeros(P)
    g_full[3:6] = 1.0
    if P == 9:
        lv = lambda p, r: math.log(superellipsoid_volume(a, b, c, p, p, r))  # noqa: E731
        g_full[7] = (lv(th[7] + h, th[8]) - lv(th[7], th[8])) / h
        g_full[8] = (lv(th[7], th[8] + h) - lv(th[7], th[8])) / h
    else:   # p, r, q apart
        lv3 = lambda e: math.log(superellipsoid_volume(a, b, c, e[0], e[2], e[1]))  # noqa: E731
        e0 = np.array(th[7:10], float)
        for k in range(3):
            g_full[7 + k] = (lv3(e0 + h * (np.arange(3) == k)) - lv3(e0)) / h
    g = g_full[cols]
    vol_std = float(math.sqrt(max(g @ cov @ g, 0.0)))
    return np.sqrt(np.maximum(np.diag(cov)[3:6], 0.0)), vol_std


class OnlineShapeFitter:
    """Accumulates one obstacle's returns over scans and refits, warm-started from the last fit."""

    def __init__(self, config: FitConfig | None = None, seed: int = 0) -> None:
        self.config = config or FitConfig()
        self.seed = int(seed)
        self._pts: list[np.ndarray] = []
        self._org: list[np.ndarray] = []
        self.last: FitResult | None = None

    @property
    def n_points(self) -> int:
        return int(sum(len(p) for p in self._pts))

    def add_scan(self, points, origins) -> FitResult:
        """Add one scan's returns of this obstacle and refit (warm if a previous fit exists)."""
        pts, org = _check_inputs(points, origins)
        self._pts.append(pts)
        self._org.append(org)
        init = self.last.estimate if self.last is not None else None
        # a depth-observed previous fit was polished: refit directly with the polish residual
        mode = None
        if self.last is not None and not self.last.safe_depth_used and self.config.polish_residual:
            mode = self.config.polish_residual
        ids = np.concatenate([np.full(len(p), i) for i, p in enumerate(self._pts)])
        self.last = fit_superellipsoid(np.vstack(self._pts), np.vstack(self._org), self.config,
                                       init=init, seed=self.seed + len(self._pts), scan_ids=ids,
                                       hit_residual=mode)
        return self.last


def _probe():
    """Cold fits of a box face seen from 12 m, p = q and q apart (the self-check runs them compiled and as
    Python: a numba cache holding another version of a called kernel shows here)."""
    g = np.linspace(-1.0, 1.0, 5)
    pts = np.array([[12.0 - 0.02 * y * y, y, 50.0 + z] for y in g for z in g])
    out = []
    for cfg in (FitConfig(), FitConfig(independent_q=True)):   # p = q (9 parameters) and q apart (10)
        sh = sys.modules[__name__].fit_superellipsoid(pts, np.array([0.0, 0.0, 50.0]), cfg).shape
        out += [sh.a_m, sh.b_m, sh.c_m, sh.p, sh.q, sh.r, *sh.center_m, sh.yaw_rad]
    return np.array(out)


_FAST = fastpath.kernel_family("fitting", "the shape fitter's residuals, exact Jacobian and trf solver",
                               ["sensors.shapes.fit_kernel", "sensors.shapes.fit_solver"], _probe,
                               users=[__name__, "sensors.shapes.fit_problem"], rtol=1e-9, atol=1e-9, lazy=True)
