"""The safe fit's settings (``SafetyConfig``; see ``sensors.shapes.safe_fit`` for each step)."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["SafetyConfig"]


@dataclass(frozen=True)
class SafetyConfig:
    """How the safe shape is built from the estimate (each step: ``sensors.shapes.safe_fit``'s docstring)."""

    coverage_sigmas: float = 2.0
    observed_rel_std: float = 0.1
    max_semi_axis_m: float | None = None  # prior size limit of the obstacle class (None: no prior)
    miss_tolerance_sigmas: float = 3.0
    ambiguous_evidence: float = 10.0
    growth_iterations: int = 16  # steps of the size ladder of an unobserved axis
    gap_fraction: float = 0.5  # margin floor: this fraction of the median silhouette gap [m]
    view_align_max_deg: float = 20.0  # a hidden horizontal axis is also tried along the view within this
    min_sin_gap: float = 0.2  # a gap's projection on an axis along the rays: gap / max(sin angle, this)
    extra_cold_starts: int = 3  # more free-class starts of a cold estimate (fit_superellipsoid extra_starts)
    silhouette_correlation: float | None = 1.0  # rho of one side's silhouette rays (step 1; None: floored, independent)
    exponent_family: str = "select"  # cold fits: "select" p = q or q apart by BIC (step 1b), or always "p=q"
    cold_hit_residual: str | None = "beam"  # hit residual of a cold estimate (None: FitConfig.hit_residual)

    def __post_init__(self) -> None:
        def bad(name, value, what):
            raise ValueError(f"SafetyConfig.{name} = {value!r}: must be {what}")

        for name in ("coverage_sigmas", "miss_tolerance_sigmas", "ambiguous_evidence", "gap_fraction",
                     "view_align_max_deg"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                bad(name, v, "a finite number >= 0")
        if not (math.isfinite(self.min_sin_gap) and 0 < self.min_sin_gap <= 1):
            bad("min_sin_gap", self.min_sin_gap, "a number in (0, 1]")
        if not (math.isfinite(self.observed_rel_std) and self.observed_rel_std > 0):
            bad("observed_rel_std", self.observed_rel_std, "a finite number > 0 (std of a log size)")
        m = self.max_semi_axis_m
        if m is not None and not (math.isfinite(m) and m > 0):
            bad("max_semi_axis_m", m, "None or a finite size > 0 (m)")
        if self.cold_hit_residual not in (None, "normal", "beam"):
            bad("cold_hit_residual", self.cold_hit_residual, "None, 'normal' or 'beam'")
        rho = self.silhouette_correlation
        if rho is not None and not (math.isfinite(rho) and 0 <= rho <= 1):
            bad("silhouette_correlation", rho, "None or a correlation in [0, 1]")
        if not (isinstance(self.extra_cold_starts, int) and 0 <= self.extra_cold_starts <= 3):
            bad("extra_cold_starts", self.extra_cold_starts, "an integer in 0..3")
        if self.exponent_family not in ("select", "p=q"):
            bad("exponent_family", self.exponent_family, "'select' or 'p=q'")
        if not (isinstance(self.growth_iterations, int) and self.growth_iterations >= 1):
            bad("growth_iterations", self.growth_iterations, "an integer >= 1")
