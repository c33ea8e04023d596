"""The shape fitter's settings (FitConfig) and a fit's result (FitResult)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from uavsim.world.superellipsoid import Superellipsoid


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
    independent_q: bool = False  # fit q apart from p (eq. 4.40's three exponents: 10 parameters; False: p = q)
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
    round_section: bool = False  # the circular class (p = q = 1, a = b) was selected
    class_evidence: float = float("nan")  # cost(round) - cost(free) - ln N: > 0 favours the free class
    alternative: Superellipsoid | None = None  # the best fit of the class not selected (cold fits)
    covariance_data: object = None  # (9, 9) data-only Gauss-Newton covariance of theta (estimate_only fits)
    depth_unobserved: bool = False  # the depth test (depth_std_m) found the depth loose (set on every path)
    family_evidence: float = float("nan")  # cost(p = q) - cost(q apart) - ln(N) / 2: > 0 favours q apart (fit_rays)
