"""Step 1b of the safe fit (``sensors.shapes.safe_fit``): the exponent family of one obstacle, p = q or q apart
from p (thesis eq. 4.40's three exponents), chosen by BIC.

With ``SafetyConfig.exponent_family = "select"`` (the default) a cold fit of
the free class is refitted with q apart from p (a block with a round face
and a boxy one), started from the p = q fit, with the same rows and hit
residual, and kept if it lowers the cost by more than the BIC penalty of
its extra parameter, ln(N) / 2 (N the hits fitted, at most
``FitConfig.max_points``; ``FitResult.family_evidence``), and no miss
enters it deeper than the tolerance or the p = q one. A warm refit keeps
the family its ``init`` has (q != p: q apart). Oblique estimate IoU median
at sigma 0.07 m (shape_safety, seed 0): p = q draws 0.956 either way; p,
q, r drawn apart 0.943 (p = q) -> 0.954 (README).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sensors.shapes.fit_config import FitConfig, FitResult
from sensors.shapes.fitting import fit_superellipsoid
from sensors.shapes.safe_steps import _Constraints, _entry

__all__ = ["FAMILY_PENALTY", "select_family"]

FAMILY_PENALTY = 1.0  # BIC weight of q's own parameter: q apart is kept if it lowers the cost by ln(N) / 2 x this


def select_family(fit: FitResult, cons: _Constraints, hits: np.ndarray, hit_origins: np.ndarray, cfg: FitConfig,
                   kw: dict) -> FitResult:
    """Step 1b: the p = q estimate refitted with q apart from p (eq. 4.40's three exponents), started from it
    with the same rows and hit residual; kept if it lowers the cost by more than the BIC penalty of its one
    extra parameter, ln(N) / 2 (N the hits fitted), and no miss enters it deeper than the tolerance or the
    p = q one."""
    e = fit.estimate
    if e.p <= cfg.exponent_bounds[0] + 1e-6 and abs(math.log(e.a_m / e.b_m)) < 0.02:
        # a warm start this round would be refitted as the round class (fit_superellipsoid's test of its init),
        # which cannot lower the cost: q apart is not tried
        return fit
    cfg_q = dataclasses.replace(cfg, independent_q=True,
                                polish_residual=cfg.polish_residual if fit.hit_residual == "beam" else "")
    q = fit_superellipsoid(hits, hit_origins, cfg_q, **{**kw, "init": fit.estimate, "extra_starts": 0},
                           hit_residual=fit.hit_residual)
    evidence = (fit.cost - q.cost) - FAMILY_PENALTY * 0.5 * math.log(max(q.n_points, 1))
    nfev = fit.nfev + q.nfev
    if evidence > 0 and _entry(cons, q.estimate) <= max(cons.test_tol, _entry(cons, fit.estimate)):
        # the depth test and the class choice stay those of the p = q fit (the cold pipeline's own tests)
        return dataclasses.replace(q, nfev=nfev, alternative=fit.alternative, class_evidence=fit.class_evidence,
                                   depth_std_m=fit.depth_std_m, depth_unobserved=fit.depth_unobserved,
                                   family_evidence=evidence)
    return dataclasses.replace(fit, nfev=nfev, family_evidence=evidence)
