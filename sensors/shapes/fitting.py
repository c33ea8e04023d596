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
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial import ConvexHull, QhullError, cKDTree

from sensors.shapes.fit_kernel import jacobian_exact, residuals_one
from sensors.shapes.fit_solver import solve_trf
from sensors.shapes.reconstruction import reconstruct_box
from uavsim import fastpath
from uavsim.world.superellipsoid import Superellipsoid, superellipsoid_volume

__all__ = ["FitConfig", "FitResult", "fit_superellipsoid", "OnlineShapeFitter", "signed_distance_local",
           "beam_distance_local", "warm_up"]


@dataclass(frozen=True)
class FitConfig:
    """Fitter settings (units in the names; see the module docstring for each term)."""

    range_sigma_m: float = 0.1
    free_space_margin_sigmas: float = 3.0
    free_space_offsets_m: tuple[float, ...] = (0.0,)
    free_space_weight: float = 1.0
    free_space_closest_approach: bool = True  # test the deepest point of each free segment (False: its end)
    silhouette_offset_spacings: float = 0.5  # 0 disables the silhouette term
    silhouette_weight: float = 0.5
    silhouette_hinge: bool = False  # True: only penalise virtual rays that enter the shape
    safe_silhouette_offset_spacings: float = 1.0  # silhouette of the safe (depth-unobserved) refit
    depth_to_width: float = 1.0  # weak prior of the estimate (square / round footprint)
    depth_prior_weight: float = 1.0
    safe_depth_to_width: float = 4.0 / 3.0  # used when the data leave the depth unobserved
    safe_depth_weight: float = 20.0
    depth_observed_rel_std: float = 0.1  # depth is "observed" if its data-only std < this x width
    size_bounds_m: tuple[float, float] = (0.05, 500.0)
    size_prior_m: float = 5.0  # weak log-normal prior on each semi-axis: median ...
    size_prior_log_sigma: float = 1.5  # ... and std of its log (0 disables); bounds sizes the data leave free
    exponent_bounds: tuple[float, float] = (1.0, 10.0)
    max_points: int = 300  # hits used in the residuals (subsampled, seeded)
    silhouette_max_rays: int = 40  # virtual rays per scan
    max_nfev: int = 60
    tolerance: float = 1e-3  # least_squares ftol and xtol (relative)
    distance_refinements: int = 0  # foot-point refinements of the hit distances
    polish_residual: str = "beam"  # "" or "beam": refit a depth-observed fit along the beams
    hit_residual: str = "normal"  # residual of the main solve: "normal" distance or "beam" (see the docstring)
    beam_min_cos: float = 0.2  # floor of |beam . normal| in the along-beam residual (1: normal distance)
    beam_steps: int = 2  # Newton steps along the beam to the surface crossing (1: first order)
    beam_reach_sigmas: float = 3.0  # the later steps may go this many sigma beyond the first one
    safety_sigmas: float = 0.0  # output sizes inflated by this many standard deviations
    coverage_target: float = 0.95  # the output should hold this fraction of the true volume ...
    coverage_confidence_sigmas: float = 1.65  # ... with this one-sided confidence (0 disables)
    coverage_margin_max_rel: float = math.log(2.0)  # the margin never grows the volume more than 2x

    def __post_init__(self) -> None:
        def bad(name, value, what):
            raise ValueError(f"FitConfig.{name} = {value!r}: must be {what}")

        if not (self.range_sigma_m > 0 and math.isfinite(self.range_sigma_m)):
            bad("range_sigma_m", self.range_sigma_m, "a finite number > 0 (m)")
        for name in ("free_space_margin_sigmas", "free_space_weight", "silhouette_offset_spacings",
                     "silhouette_weight", "safe_silhouette_offset_spacings", "safety_sigmas",
                     "coverage_confidence_sigmas", "coverage_margin_max_rel"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                bad(name, v, "a finite number >= 0")
        if not (math.isfinite(self.size_prior_log_sigma) and self.size_prior_log_sigma >= 0):
            bad("size_prior_log_sigma", self.size_prior_log_sigma, "a finite number >= 0 (0 disables the prior)")
        for name in ("size_prior_m", "depth_to_width", "depth_prior_weight", "safe_depth_to_width", "safe_depth_weight", "depth_observed_rel_std"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                bad(name, v, "a finite number > 0")
        lo, hi = self.size_bounds_m
        if not (0 < lo < hi):
            bad("size_bounds_m", self.size_bounds_m, "(lo, hi) with 0 < lo < hi (m)")
        lo, hi = self.exponent_bounds
        if not (1.0 <= lo < hi):
            bad("exponent_bounds", self.exponent_bounds, "(lo, hi) with 1 <= lo < hi")
        if not (0.0 < self.coverage_target <= 1.0):
            bad("coverage_target", self.coverage_target, "a fraction in (0, 1]")
        if self.polish_residual not in ("", "beam"):
            bad("polish_residual", self.polish_residual, "'' or 'beam'")
        if self.hit_residual not in ("normal", "beam"):
            bad("hit_residual", self.hit_residual, "'normal' or 'beam'")
        if self.beam_steps < 1:
            bad("beam_steps", self.beam_steps, "an integer >= 1")
        if not (0.0 < self.beam_min_cos <= 1.0):
            bad("beam_min_cos", self.beam_min_cos, "a number in (0, 1]")
        if self.max_points < 10:
            bad("max_points", self.max_points, "an integer >= 10")


@dataclass(frozen=True)
class FitResult:
    """A fit: the shape, the final cost (sum of squared residuals / 2), evaluations, time [s]."""

    shape: Superellipsoid
    cost: float
    nfev: int
    time_s: float
    n_points: int
    depth_std_m: float = float("nan")  # data-only std of the depth along the view (before the safe prior)
    safe_depth_used: bool = False
    estimate: Superellipsoid | None = None  # the fit before the safe depth prior (what warm starts use)
    size_std_rel: tuple[float, float, float] = (float("nan"),) * 3  # std of log a, log b, log c
    volume_std_rel: float = float("nan")  # std of log volume
    coverage_margin_rel: float = 0.0  # log-volume growth applied for the coverage target
    hit_residual: str = "normal"  # the hit residual of the final solve


def signed_distance_local(x: np.ndarray, sizes: np.ndarray, exps: np.ndarray, refine: int = 0) -> np.ndarray:
    """Approximate signed distance [m] of obstacle-frame points (..., 3) to the surface (fast).

    d = n . (x - x/s) = (1 - 1/s) (g . x) / |g|, with g the gradient of Gamma
    at x/s and g . x = s sum_i 2 e_i |v_i|^(2 e_i), v = x / (s a). The radial
    scale s is not solved exactly (``radial_scale_local`` does that) but
    taken as s = Gamma^(1 / (2 e_w)) with the Gamma-weighted exponent
    e_w = sum_i e_i |u_i|^(2 e_i) / Gamma: exact when the exponents are equal
    or one term dominates, and first-order exact at the surface
    (log s = (Gamma - 1) / (2 sum_i e_i |u_i|^(2 e_i)) + O((Gamma - 1)^2)), which
    is where hits lie. Negative inside.
    """
    d, n = _plane_distance(x, sizes, exps)
    for _ in range(refine):
        # foot point on the tangent plane, projected radially again: a closer surface point
        foot = x - d[..., None] * n
        d2, n2 = _plane_distance(foot, sizes, exps)
        # x - surface point = (x - foot) + (foot - its projection); distance along the new normal
        d = np.sum((x - foot) * n2, axis=-1) + d2
    return d


def beam_distance_local(x: np.ndarray, beams: np.ndarray, sizes: np.ndarray, exps: np.ndarray,
                        min_cos: float = 0.2, refine: int = 0, steps: int = 1, reach_m: float = 0.0,
                        later_min_cos: float = 0.05) -> np.ndarray:
    """First-order distance [m] from obstacle-frame points x (..., 3) to the surface *along* their beams.

    With d the signed distance (``signed_distance_local``) and n the unit
    normal at the radial projection, a step tau along the unit beam b crosses
    the surface where d + tau (b . n) = 0, so the range error of a return is,
    to first order, d / |b . n| (positive: the return lies outside the
    surface, the predicted range is longer). |b . n| is floored at
    ``min_cos`` (grazing beams: the first-order step is not trusted beyond
    1 / min_cos times the normal distance).

    Why along the beam: the range noise is along the beam, so this residual
    is the measured minus the predicted range to first order (its std is
    sigma whatever the incidence) and its mean at the true shape is zero to
    first order. The plain normal distance of a return is
    eta (b . n) + eta^2 (1 - (b . n)^2) kappa / 2 + ... (eta the range error,
    kappa the curvature): at grazing incidence the second-order term is
    always positive, and a least-squares fit trades it against the poorly
    observed radius / centre-depth pair of a short arc. Measured on a 2-D
    arc (R = 2.5 m, 60 m, 2000 seeds, sigma 0.2 m along the beam): radius
    bias -0.030 m with the normal distance, +0.006 m with this residual,
    -0.008 m with the exact ray-intersection residual
    (tests/test_fitting.py measures the 3-D fitter).
    """
    d, n = _plane_distance(x, sizes, exps)
    if refine:
        d = signed_distance_local(x, sizes, exps, refine)
    tau = d / np.maximum(np.abs(_sum3(beams * n)), min_cos)
    if steps > 1:
        lim = np.abs(tau) + reach_m
        for _ in range(steps - 1):
            d1, n1 = _plane_distance(x + tau[..., None] * beams, sizes, exps)
            tau = np.clip(tau + d1 / np.maximum(np.abs(_sum3(beams * n1)), later_min_cos), -lim, lim)
    return tau


def _plane_distance(x, sizes, exps):
    """(n . (x - x/s), n) with n the unit normal at the radial projection x/s (signs restored)."""
    au = np.abs(x / sizes)
    e2 = 2.0 * exps
    lu = np.log(np.maximum(au, 1e-300))
    pw = np.exp(e2 * lu)  # |u_i|^(2 e_i)
    gam = _sum3(pw)[..., None]
    ew2 = _sum3(e2 * pw)[..., None] / gam  # 2 e_w
    ls = np.log(gam) / ew2  # log s
    # |v_i|^(2 e_i - 1) with v = u / s, so |g_i| = (2 e_i / a_i) |v_i|^(2 e_i - 1) and
    # g . x = s sum_i 2 e_i |v_i|^(2 e_i) = sum_i 2 e_i |v_i|^(2 e_i - 1) |u_i|
    q = np.exp((e2 - 1.0) * (lu - ls))
    grad = (e2 / sizes) * q
    gn = np.sqrt(_sum3(grad * grad))
    gx = _sum3(e2 * q * au)
    n = np.sign(x) * grad / gn[..., None]
    return (1.0 - np.exp(-ls[..., 0])) * gx / gn, n


def _sum3(v: np.ndarray) -> np.ndarray:
    """Sum over a last axis of length 3 (faster than np.sum for small axes)."""
    return v[..., 0] + v[..., 1] + v[..., 2]


# fixed unit directions for the support function (Fibonacci sphere)
def _fibonacci_sphere(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    rr = np.sqrt(1.0 - z * z)
    return np.column_stack([rr * np.cos(phi), rr * np.sin(phi), z])


_SPHERE = _fibonacci_sphere(400)
with np.errstate(divide="ignore"):
    _SPHERE_LOG = np.log(np.abs(_SPHERE))  # for the compiled support function: |n|^(1/e) = exp(log|n| / e)
_SPHERE_SIGN = np.sign(_SPHERE)


def _check_inputs(points, origins) -> tuple[np.ndarray, np.ndarray]:
    pts = np.asarray(points, float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise ValueError(f"fit_superellipsoid.points has shape {pts.shape}: must be a non-empty (N, 3) cloud (m)")
    org = np.asarray(origins, float)
    if org.shape == (3,):
        org = np.broadcast_to(org, pts.shape).copy()
    if org.shape != pts.shape:
        raise ValueError(f"fit_superellipsoid.origins has shape {org.shape}: must be (3,) or match points {pts.shape}")
    if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(org))):
        raise ValueError("fit_superellipsoid.points/origins: must be finite (m)")
    if len(pts) < 5:
        raise ValueError(f"fit_superellipsoid.points has {len(pts)} returns: need at least 5 to fit 9 parameters with priors")
    rng_ = np.linalg.norm(pts - org, axis=1)
    if np.any(rng_ <= 0):
        raise ValueError("fit_superellipsoid.points: a return coincides with its origin (zero range)")
    return pts, org


def _silhouette_rays(pts, org, inv, cfg: FitConfig, offset_spacings: float | None = None):
    """Virtual miss rays just outside each scan's silhouette -> (origins (K,3), dirs (K,3), sigma (K,)).

    ``inv`` (N,) labels the scan of each return (its beam pattern).
    """
    out_o, out_d, out_s = [], [], []
    groups, counts = np.unique(inv, return_counts=True)
    for g in groups[counts >= 6]:  # (a closed-loop cloud has one origin per return: no scan qualifies)
        idx = np.flatnonzero(inv == g)
        o = org[idx[0]]
        d = pts[idx] - o
        rng_ = np.linalg.norm(d, axis=1)
        d /= rng_[:, None]
        m = d.mean(axis=0)
        m /= np.linalg.norm(m)
        e1 = np.cross([0.0, 0.0, 1.0], m)
        if np.linalg.norm(e1) < 1e-6:
            e1 = np.cross([1.0, 0.0, 0.0], m)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(m, e1)
        dm = d @ m
        q = np.column_stack([d @ e1, d @ e2]) / dm[:, None]
        dist, _ = cKDTree(q).query(q, k=2)
        spacing = float(np.median(dist[:, 1]))
        if spacing <= 0:
            continue
        try:
            hull = ConvexHull(q)
        except (QhullError, ValueError):
            continue
        poly = q[hull.vertices]  # counter-clockwise
        off = (cfg.silhouette_offset_spacings if offset_spacings is None else offset_spacings) * spacing
        samples = []
        for i in range(len(poly)):
            p0, p1 = poly[i], poly[(i + 1) % len(poly)]
            edge = p1 - p0
            length = np.linalg.norm(edge)
            if length <= 0:
                continue
            normal = np.array([edge[1], -edge[0]]) / length  # outward for a CCW polygon
            k = max(1, int(round(length / spacing)))
            f = (np.arange(k) + 0.5) / k
            samples.append(p0 + f[:, None] * edge + off * normal)
        qv = np.vstack(samples)
        if len(qv) > cfg.silhouette_max_rays:
            qv = qv[np.linspace(0, len(qv) - 1, cfg.silhouette_max_rays).round().astype(int)]
        dv = m + qv[:, :1] * e1 + qv[:, 1:] * e2
        dv /= np.linalg.norm(dv, axis=1, keepdims=True)
        r_med = float(np.median(rng_))
        sig = max(cfg.range_sigma_m, spacing * r_med / math.sqrt(12.0))
        out_o.append(np.broadcast_to(o, dv.shape))
        out_d.append(dv)
        out_s.append(np.full(len(dv), sig))
    if not out_o:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    return np.vstack(out_o), np.vstack(out_d), np.concatenate(out_s)


class _Problem:
    """Precomputed data and the vectorised residual vector of one fit."""

    def __init__(self, pts: np.ndarray, org: np.ndarray, cfg: FitConfig, sil_rays, safe_sil_rays=None) -> None:
        self.cfg = cfg
        self.pts = pts
        sig = cfg.range_sigma_m
        self.sig = sig
        ray = pts - org
        rng_ = np.linalg.norm(ray, axis=1)
        dirs = ray / rng_[:, None]
        fo, fd, ft = [], [], []
        for off in cfg.free_space_offsets_m:
            back = cfg.free_space_margin_sigmas * sig + off
            keep = rng_ > back
            fo.append(org[keep])
            fd.append(dirs[keep])
            ft.append(rng_[keep] - back)
        self.fs_org, self.fs_dir, self.fs_tmax = np.vstack(fo), np.vstack(fd), np.concatenate(ft)
        self.dirs = dirs
        # silhouette virtual rays (sampled per evaluation around their closest approach)
        so, sd, ss = sil_rays
        self.sil_o, self.sil_d, self.sil_sigma = so, sd, ss
        self.n_sil = len(so)
        self._safe_sil = safe_sil_rays
        # depth prior: horizontal mean view direction and the cloud's width across it
        vh = np.array([dirs[:, 0].mean(), dirs[:, 1].mean(), 0.0])
        nv = np.linalg.norm(vh)
        self.view = vh / nv if nv > 1e-6 else np.array([1.0, 0.0, 0.0])
        across = np.array([-self.view[1], self.view[0], 0.0])
        width = float(np.ptp(pts @ across))
        sil_pad = 2.0 * float(np.median(ss)) * math.sqrt(12.0) * cfg.silhouette_offset_spacings if len(ss) else 0.0
        self.width = max(width + sil_pad, 2.0 * cfg.size_bounds_m[0])
        self.depth_ratio, self.depth_weight = cfg.depth_to_width, cfg.depth_prior_weight
        self.tie_weight = 0.0
        self.hit_mode = cfg.hit_residual  # "normal" or "beam" (see FitConfig.hit_residual)
        self.n_hit, self.n_fs = len(pts), len(self.fs_tmax)
        self.n_res = self.n_hit + self.n_fs + self.n_sil + 2 + (3 if cfg.size_prior_log_sigma > 0 else 0)

    def use_safe_mode(self) -> None:
        """Switch to the safe shape: depth prior at ``safe_depth_to_width``, silhouette at its bound."""
        cfg = self.cfg
        self.depth_ratio, self.depth_weight = cfg.safe_depth_to_width, cfg.safe_depth_weight
        if self._safe_sil is not None and len(self._safe_sil) == 3 and self.n_sil:
            pts, org, inv = self._safe_sil
            self._safe_sil = _silhouette_rays(pts, org, inv, cfg, cfg.safe_silhouette_offset_spacings)
        if self._safe_sil is not None and len(self._safe_sil[0]) == self.n_sil:
            self.sil_o, self.sil_d, self.sil_sigma = self._safe_sil

    def shape_of(self, th: np.ndarray) -> Superellipsoid:
        a, b, c = np.exp(th[3:6])
        return Superellipsoid(a, b, c, th[7], th[7], th[8], center_m=tuple(th[:3]), yaw_rad=float(th[6]))

    def residuals_batch(self, ths: np.ndarray) -> np.ndarray:
        """Residual vectors for K parameter vectors at once: (K, 9) -> (K, n_residuals)."""
        cfg = self.cfg
        K = len(ths)
        sizes = np.exp(ths[:, 3:6])[:, None, :]
        exps = np.stack([ths[:, 7], ths[:, 7], ths[:, 8]], axis=1)[:, None, :]
        cy, sy = np.cos(ths[:, 6]), np.sin(ths[:, 6])
        def rot(v):
            out = np.empty(np.broadcast_shapes(v.shape, (K, 1, 3)))
            out[..., 0] = v[..., 0] * cy[:, None] + v[..., 1] * sy[:, None]
            out[..., 1] = -v[..., 0] * sy[:, None] + v[..., 1] * cy[:, None]
            out[..., 2] = v[..., 2]
            return out

        loc = rot(self.pts[None] - ths[:, None, :3])
        if self.hit_mode == "normal":
            d = signed_distance_local(loc, sizes, exps, cfg.distance_refinements)
        else:
            d = beam_distance_local(loc, rot(self.dirs[None]), sizes, exps, cfg.beam_min_cos,
                                    cfg.distance_refinements, cfg.beam_steps, cfg.beam_reach_sigmas * self.sig)
        # free space: the deepest point of each ray's free part [0, t_max] (closest approach in the
        # size-normalised frame, clipped), or the fixed point t_max itself
        fo = rot(self.fs_org[None] - ths[:, None, :3])
        fd = rot(self.fs_dir[None])
        if cfg.free_space_closest_approach:
            u0, du = fo / sizes, fd / sizes
            t = np.clip(-_sum3(u0 * du) / _sum3(du * du), 0.0, self.fs_tmax[None])
        else:
            t = np.broadcast_to(self.fs_tmax[None], fo.shape[:2])
        dfs = signed_distance_local(fo + t[..., None] * fd, sizes, exps)
        parts = [d / self.sig, cfg.free_space_weight * np.minimum(dfs, 0.0) / self.sig]
        if self.n_sil:
            parts.append(cfg.silhouette_weight * self._silhouette(ths, sizes, exps, cy, sy) / self.sil_sigma)
        # circular-section class: a = b (a stiff tie; weight 0 in the free class)
        parts.append((self.tie_weight * (ths[:, 3] - ths[:, 4]))[:, None])
        depth = self.depth_batch(ths)
        parts.append((self.depth_weight / 0.5 * np.log(depth / (self.depth_ratio * self.width)))[:, None])
        if cfg.size_prior_log_sigma > 0:
            parts.append((ths[:, 3:6] - math.log(cfg.size_prior_m)) / cfg.size_prior_log_sigma)
        return np.concatenate(parts, axis=1)

    def _silhouette(self, ths, sizes, exps, cy, sy) -> np.ndarray:
        """Min over each virtual ray of the signed distance (K, n_sil), hinged at 0 if configured.

        Three samples per ray around t*, the closest approach to the centre in
        the size-normalised frame (the exact minimiser of Gamma along a line
        for an ellipsoid), 0.35 normalised units apart, refined by a parabola.
        """
        def rot(v):
            out = np.empty(v.shape)
            out[..., 0] = v[..., 0] * cy[:, None] + v[..., 1] * sy[:, None]
            out[..., 1] = -v[..., 0] * sy[:, None] + v[..., 1] * cy[:, None]
            out[..., 2] = v[..., 2]
            return out

        ol = rot(self.sil_o[None] - ths[:, None, :3])  # (K, n, 3)
        dl = rot(np.broadcast_to(self.sil_d[None], ol.shape))
        u0, du = ol / sizes, dl / sizes
        dd = _sum3(du * du)
        tstar = -_sum3(u0 * du) / dd
        h = 0.35 / np.sqrt(dd)
        offs = np.array([-1.0, 0.0, 1.0])
        t = tstar[..., None] + h[..., None] * offs  # (K, n, 3)
        pts = ol[:, :, None, :] + t[..., None] * dl[:, :, None, :]  # (K, n, 3, 3)
        K, n = ol.shape[:2]
        dist = signed_distance_local(pts.reshape(K, 3 * n, 3), sizes, exps).reshape(K, n, 3)
        y0, y1, y2 = dist[..., 0], dist[..., 1], dist[..., 2]
        curv = y0 - 2 * y1 + y2
        with np.errstate(divide="ignore", invalid="ignore"):
            ref = np.where(curv > 1e-12, y1 - (y2 - y0) ** 2 / (8 * curv), y1)
        ref = np.clip(ref, np.minimum(np.minimum(y0, y1), y2) - 0.5 * np.abs(y2 - y0),
                      np.minimum(np.minimum(y0, y1), y2))
        return np.minimum(ref, 0.0) if self.cfg.silhouette_hinge else ref

    def depth_batch(self, ths: np.ndarray) -> np.ndarray:
        """Extent [m] of each shape along the mean horizontal view direction (support function x 2)."""
        sizes = np.exp(ths[:, 3:6])[:, None, :]
        exps = np.stack([ths[:, 7], ths[:, 7], ths[:, 8]], axis=1)[:, None, :]
        cy, sy = np.cos(ths[:, 6]), np.sin(ths[:, 6])
        surf = np.sign(_SPHERE) * np.abs(_SPHERE)[None] ** (1.0 / exps) * sizes  # (K, S, 3)
        w = np.stack([self.view[0] * cy + self.view[1] * sy,
                      -self.view[0] * sy + self.view[1] * cy,
                      np.full(len(ths), self.view[2])], axis=1)
        return 2.0 * np.max(np.einsum("ksd,kd->ks", surf, w), axis=1)

    def depth_std(self, th: np.ndarray, jac: np.ndarray, circular: bool = False) -> float:
        """Data-only Gauss-Newton standard deviation [m] of the depth at ``th``, exponents held fixed.

        The prior rows (depth, size) are removed; holding p, q, r asks "given the shape class
        the data show (flat or round faces), is the depth determined?": a
        flat face leaves it free, a round one fixes it through its curvature.
        For a circular section the yaw is meaningless and is left out too.
        """
        cols = [0, 1, 2, 3, 4, 5] if circular else [0, 1, 2, 3, 4, 5, 6]
        n_prior = 1 + (3 if self.cfg.size_prior_log_sigma > 0 else 0)  # depth prior, size prior rows
        jd = jac[:-n_prior][:, cols]
        info = jd.T @ jd
        info += 1e-9 * (np.trace(info) / len(cols) + 1e-12) * np.eye(len(cols))
        h = 1e-6 * np.maximum(1.0, np.abs(th))
        dd = self.depth_batch(np.vstack([th, th + np.diag(h)]))
        g = ((dd[1:] - dd[0]) / h)[cols]
        return float(math.sqrt(max(g @ np.linalg.solve(info, g), 0.0)))

    def _kernel_args(self) -> tuple:
        """The current settings as the arguments of the compiled residual (``fit_kernel``)."""
        cfg = self.cfg
        c = np.ascontiguousarray
        return (self.pts, self.dirs, self.hit_mode == "beam", float(cfg.beam_min_cos), int(cfg.beam_steps),
                float(cfg.beam_reach_sigmas * self.sig), self.fs_org, self.fs_dir, self.fs_tmax,
                bool(cfg.free_space_closest_approach), float(cfg.free_space_weight), c(self.sil_o, dtype=float),
                c(self.sil_d, dtype=float), c(self.sil_sigma, dtype=float), float(cfg.silhouette_weight),
                bool(cfg.silhouette_hinge), float(self.tie_weight), self.view, _SPHERE_LOG, _SPHERE_SIGN,
                float(self.depth_weight), float(self.depth_ratio * self.width), math.log(cfg.size_prior_m),
                float(cfg.size_prior_log_sigma), float(self.sig))

    def residuals(self, th: np.ndarray) -> np.ndarray:
        if self.cfg.distance_refinements:  # the foot-point refinement exists in the numpy reference only
            r = self.residuals_batch(th[None, :])[0]
        else:
            args = self._kernel_args()
            r = np.empty(self.n_res)
            residuals_one(np.asarray(th, dtype=float), *args, r)
        self._last = (th.copy(), self.hit_mode, self.depth_ratio, self.tie_weight, self.sil_o, r)
        return r

    def jacobian(self, th: np.ndarray) -> np.ndarray:
        """Exact Jacobian (``fit_kernel.jacobian_exact``, forward-mode derivatives of the compiled residuals).

        The residual at ``th`` itself is reused when ``residuals`` was just
        called there with the same settings (least_squares always does). With
        ``distance_refinements`` (numpy reference only): forward differences,
        all 9 perturbations in one vectorised evaluation.
        """
        last = getattr(self, "_last", None)
        if not self.cfg.distance_refinements:
            fresh = not (last is not None and np.array_equal(last[0], th) and last[1] == self.hit_mode
                         and last[2] == self.depth_ratio and last[3] == self.tie_weight and last[4] is self.sil_o)
            r0 = self.residuals(th) if fresh else last[5]
            jac = np.empty((len(r0), 9))
            jacobian_exact(np.asarray(th, dtype=float), *self._kernel_args(), r0, jac)
            return jac
        h = 1e-6 * np.maximum(1.0, np.abs(th))
        if (last is not None and np.array_equal(last[0], th) and last[1] == self.hit_mode
                and last[2] == self.depth_ratio and last[3] == self.tie_weight and last[4] is self.sil_o):
            r0 = last[5]
            r = self.residuals_batch(th + np.diag(h))
        else:
            rr = self.residuals_batch(np.vstack([th, th + np.diag(h)]))
            r0, r = rr[0], rr[1:]
        return ((r - r0) / h[:, None]).T


@dataclass(frozen=True)
class _Solution:
    """What the fitter uses of a least-squares solution (as ``scipy.optimize.OptimizeResult``)."""

    x: np.ndarray
    cost: float
    jac: np.ndarray
    nfev: int


def _solve(prob: _Problem, th0: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> _Solution:
    """Bounded least squares of ``prob``'s residuals from ``th0``: trf, x_scale "jac", ftol = xtol = tolerance.

    Compiled (``fit_solver.solve_trf``, a port of SciPy's trf); with ``distance_refinements`` (numpy
    reference residuals only) ``scipy.optimize.least_squares`` itself.
    """
    cfg = prob.cfg
    if cfg.distance_refinements:
        sol = least_squares(prob.residuals, th0, jac=prob.jacobian, bounds=(lb, ub), method="trf", x_scale="jac",
                            max_nfev=cfg.max_nfev, xtol=cfg.tolerance, ftol=cfg.tolerance)
        return _Solution(sol.x, float(sol.cost), sol.jac, int(sol.nfev))
    x0 = np.asarray(th0, dtype=float)
    if not np.all((x0 >= lb) & (x0 <= ub)):
        raise ValueError("fit_superellipsoid: the start lies outside the parameter bounds")
    x, cost, _, jac, nfev, status = solve_trf(x0, np.asarray(lb, float), np.asarray(ub, float), float(cfg.tolerance),
                                              float(cfg.tolerance), 1e-8, int(cfg.max_nfev), prob._kernel_args())
    if status == -3:
        raise ValueError("fit_superellipsoid: the residuals are not finite at the start")
    return _Solution(x, float(cost), jac, int(nfev))


def _cold_starts(prob: _Problem, pts: np.ndarray, org: np.ndarray, cfg: FitConfig) -> list[np.ndarray]:
    box = reconstruct_box(pts, org.mean(axis=0))
    half = np.maximum(box.half_sizes_m, 2 * cfg.size_bounds_m[0])
    yaw = box.yaw_rad
    axis_l = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    depth_axis = 0 if abs(axis_l @ prob.view) >= math.sqrt(0.5) else 1
    other = 1 - depth_axis
    center = box.center_m.copy()
    if half[depth_axis] < half[other]:
        grow = half[other] - half[depth_axis]
        half[depth_axis] = half[other]
        center = center + prob.view * grow
    lo, hi = cfg.exponent_bounds
    starts = []
    for eh, ev in ((4.0, 4.0), (1.0, 6.0)):  # free section, then the round one (p = q = 1)
        th = np.concatenate([center, np.log(half), [yaw], [np.clip(eh, lo, hi), np.clip(ev, lo, hi)]])
        starts.append(th)
    return starts


def _theta_of(shape: Superellipsoid, cfg: FitConfig) -> np.ndarray:
    lo, hi = cfg.exponent_bounds
    eh = float(np.clip(0.5 * (shape.p + shape.q), lo, hi))
    ev = float(np.clip(shape.r, lo, hi))
    return np.concatenate([shape.center_m, np.log(shape.sizes_m), [shape.yaw_rad], [eh, ev]])


def fit_superellipsoid(points, origins, config: FitConfig | None = None,
                       init: Superellipsoid | None = None, seed: int = 0, scan_ids=None,
                       hit_residual: str | None = None) -> FitResult:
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
    if cfg.silhouette_offset_spacings > 0 and cfg.silhouette_weight > 0:
        sil = _silhouette_rays(pts, org, inv.ravel(), cfg)
        safe_sil = (pts, org, inv.ravel())  # computed when the safe mode needs it
    else:
        sil = safe_sil = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    if len(pts) > cfg.max_points:
        keep = np.sort(np.random.default_rng(seed).choice(len(pts), cfg.max_points, replace=False))
        pts, org = pts[keep], org[keep]
    prob = _Problem(pts, org, cfg, sil, safe_sil)
    main_mode = hit_residual or cfg.hit_residual
    if main_mode not in ("normal", "beam"):
        raise ValueError(f"fit_superellipsoid.hit_residual = {hit_residual!r}: must be 'normal' or 'beam'")
    prob.hit_mode = main_mode
    lo_s, hi_s = math.log(cfg.size_bounds_m[0]), math.log(cfg.size_bounds_m[1])
    lo_e, hi_e = cfg.exponent_bounds

    def bounds(round_section: bool):  # round section: p = q = exponent_bounds[0] (and a = b)
        hi_p = lo_e + 1e-9 if round_section else hi_e
        return (np.array([-np.inf] * 3 + [lo_s] * 3 + [-np.inf, lo_e, lo_e]),
                np.array([np.inf] * 3 + [hi_s] * 3 + [np.inf, hi_p, hi_e]))

    if init is not None:
        th_init = _theta_of(init, cfg)
        th_init[:3] -= shift
        circular = bool(init.p <= lo_e + 1e-6 and abs(math.log(init.a_m / init.b_m)) < 0.02)
        starts = [(th_init, circular)]
    else:
        starts = list(zip(_cold_starts(prob, pts, org, cfg), (False, True)))
    sols = []
    nfev = 0
    for th0, round_section in starts:
        prob.tie_weight = 200.0 if round_section else 0.0
        lb, ub = bounds(round_section)
        th0 = np.clip(th0, lb, ub)
        sol = _solve(prob, th0, lb, ub)
        nfev += sol.nfev
        sols.append((sol, round_section))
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
    if cfg.polish_residual and not safe_used and main_mode != cfg.polish_residual:
        # depth observed: polish the selected fit with the along-beam residual (same class and bounds)
        prob.hit_mode = cfg.polish_residual
        pol = _solve(prob, best.x, lb, ub)
        nfev += pol.nfev
        best = pol
    th_est = best.x.copy()
    th_est[:3] += shift
    estimate = prob.shape_of(th_est)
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
    if cfg.coverage_confidence_sigmas > 0:
        # smallest growth making P(volume >= target x true) >= the confidence, shared out by variance
        margin = max(0.0, cfg.coverage_confidence_sigmas * vol_std + math.log(cfg.coverage_target))
        margin = min(margin, cfg.coverage_margin_max_rel)
        if margin > 0:
            th[3:6] += margin * size_std**2 / np.sum(size_std**2)
    if cfg.safety_sigmas > 0:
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
                     coverage_margin_rel=float(margin), hit_residual=prob.hit_mode)


def warm_up() -> None:
    """Load (or, on a fresh machine, compile: ~20 s once, then cached) the compiled fit kernels.

    Their first call in a process costs ~0.05-0.3 s of loading; a caller that times its fits (the
    closed loop) can call this once at set-up so the first fit is not charged for it.
    """
    pts = np.array([[10.0, 0.1 * i, 0.05 * (i % 3)] for i in range(8)])
    fit_superellipsoid(pts, np.zeros(3), FitConfig())


def _size_std(jac: np.ndarray, th: np.ndarray, circular: bool) -> tuple[np.ndarray, float]:
    """Std of log a, log b, log c and of log volume (relative errors) from the final Jacobian.

    Gauss-Newton covariance (J^T J)^-1 of all residuals (data and priors);
    the log-volume gradient is 1 for each log size plus d log V / d exponent
    from ``superellipsoid_volume``. In the circular class the yaw is left out.
    """
    cols = [0, 1, 2, 3, 4, 5, 7, 8] if circular else list(range(9))
    j = jac[:, cols]
    info = j.T @ j
    info += 1e-9 * (np.trace(info) / len(cols) + 1e-12) * np.eye(len(cols))
    cov = np.linalg.inv(info)
    a, b, c = np.exp(th[3:6])
    h = 1e-6
    lv = lambda p, r: math.log(superellipsoid_volume(a, b, c, p, p, r))  # noqa: E731
    g_full = np.zeros(9)
    g_full[3:6] = 1.0
    g_full[7] = (lv(th[7] + h, th[8]) - lv(th[7], th[8])) / h
    g_full[8] = (lv(th[7], th[8] + h) - lv(th[7], th[8])) / h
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
    """One cold fit of a box face seen from 12 m (the self-check runs it compiled and as Python)."""
    g = np.linspace(-1.0, 1.0, 5)
    pts = np.array([[12.0 - 0.02 * y * y, y, 50.0 + z] for y in g for z in g])
    sh = sys.modules[__name__].fit_superellipsoid(pts, np.array([0.0, 0.0, 50.0]), FitConfig()).shape
    return np.array([sh.a_m, sh.b_m, sh.c_m, sh.p, sh.q, sh.r, *sh.center_m, sh.yaw_rad])


_FAST = fastpath.kernel_family("fitting", "the shape fitter's residuals, exact Jacobian and trf solver",
                               ["sensors.shapes.fit_kernel", "sensors.shapes.fit_solver"], _probe,
                               users=[__name__], rtol=1e-9, atol=1e-9, lazy=True)
