"""Parameterisation-free scores of a fitted shape against the true one (seeded Monte Carlo).

For true solid T and fit F (both convex superellipsoids, volumes known in
closed form):

- coverage = |T n F| / |T|  (fraction of the true volume inside the fit; the
  safety measure: a fit that covers the obstacle cannot be flown into),
- volume ratio = |F| / |T| (exact, closed form),
- IoU = |T n F| / (|T| + |F| - |T n F|).

|T n F| is estimated twice from uniform samples: n points drawn uniformly in
T (rejection from its bounding box, acceptance >= pi/6 for exponents >= 1)
give f_T = P(x in F), and n points in F give f_F = P(x in T); the two
estimates |T| f_T and |F| f_F are independent and unbiased and are combined
with inverse-variance weights. The binomial standard error of each is
|S| sqrt(f (1 - f) / n); the combined standard error of |T n F| and, by the
delta method, of IoU and coverage are returned, so every score carries its
Monte Carlo error (for n = 20000 and IoU ~ 0.95 it is about 0.001).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavsim.world.superellipsoid import Superellipsoid

__all__ = ["ShapeScore", "sample_interior", "score_shapes"]


def sample_interior(shape: Superellipsoid, n: int, rng: np.random.Generator) -> np.ndarray:
    """n world points uniform in the solid (rejection sampling from its local bounding box)."""
    out = np.empty((0, 3))
    box = shape.sizes_m
    while len(out) < n:
        m = int(1.3 * (n - len(out))) * 2 + 16
        loc = rng.uniform(-1.0, 1.0, (m, 3)) * box
        inside = np.sum((np.abs(loc) / box) ** (2.0 * shape.exponents), axis=1) <= 1.0
        out = np.vstack([out, loc[inside]])
    return shape.to_world(out[:n])


@dataclass(frozen=True)
class ShapeScore:
    """Scores of a fit against the truth, each with its Monte Carlo standard error."""

    iou: float
    iou_se: float
    coverage: float
    coverage_se: float
    volume_ratio: float
    intersection_m3: float
    intersection_se_m3: float


def score_shapes(truth: Superellipsoid, fit: Superellipsoid, n: int = 20000,
                 rng: np.random.Generator | int = 0) -> ShapeScore:
    """IoU, coverage and volume ratio of ``fit`` against ``truth`` (see module docstring)."""
    if n < 100:
        raise ValueError(f"score_shapes.n = {n!r}: must be >= 100 samples")
    rng = np.random.default_rng(rng)
    vt, vf = truth.volume_m3, fit.volume_m3
    ft = float(np.mean(fit.contains(sample_interior(truth, n, rng))))
    ff = float(np.mean(truth.contains(sample_interior(fit, n, rng))))
    est = np.array([vt * ft, vf * ff])
    # variances (floored at half a sample so that f = 0 or 1 keeps a finite weight)
    var = np.array([vt**2 * max(ft * (1 - ft), 0.5 / n) / n,
                    vf**2 * max(ff * (1 - ff), 0.5 / n) / n])
    w = 1.0 / var
    inter = float(np.sum(w * est) / np.sum(w))
    inter_se = float(math.sqrt(1.0 / np.sum(w)))
    inter = min(inter, vt, vf)
    union = vt + vf - inter
    iou = inter / union
    # d IoU / d I = (vt + vf) / union^2
    iou_se = inter_se * (vt + vf) / union**2
    return ShapeScore(iou=iou, iou_se=iou_se, coverage=inter / vt, coverage_se=inter_se / vt,
                      volume_ratio=vf / vt, intersection_m3=inter, intersection_se_m3=inter_se)
