"""Synthetic range returns of a superellipsoid (a lidar grid, regular in the gnomonic chart about the
direction to the centre, with range noise along each beam) and random obstacles of the shape-fitting
study, for tests and studies."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull

from sensors.shapes.fit_problem import _fibonacci_sphere
from uavsim.world.superellipsoid import Superellipsoid

RANGE_M = 60.0


def scan_superellipsoid(truth: Superellipsoid, origin_m: np.ndarray, n_returns: int, sigma_m: float,
                        rng: np.random.Generator) -> np.ndarray:
    """Returns (about ``n_returns``, 3) of a grid lidar aimed at ``truth`` from ``origin_m``.

    The grid is regular in the gnomonic chart about the direction to the
    centre (axes: horizontal left, up), with a random phase; its spacing is
    scaled (up to 4 times) until the hit count is within 3 % of n_returns.
    Range noise N(0, sigma^2) is added along each beam.
    """
    origin = np.asarray(origin_m, float)
    m = np.asarray(truth.center_m) - origin
    m /= np.linalg.norm(m)
    e1 = np.cross([0.0, 0.0, 1.0], m)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(m, e1)
    surf = truth.to_world(truth.surface_points_local(_fibonacci_sphere(3000))) - origin
    q = np.column_stack([surf @ e1, surf @ e2]) / (surf @ m)[:, None]
    lo, hi = q.min(axis=0), q.max(axis=0)
    delta = math.sqrt(ConvexHull(q).volume / n_returns)
    phase = rng.uniform(0.0, 1.0, 2)
    for _ in range(5):
        g1 = np.arange(lo[0] - delta * phase[0], hi[0] + delta, delta)
        g2 = np.arange(lo[1] - delta * phase[1], hi[1] + delta, delta)
        G1, G2 = np.meshgrid(g1, g2)
        d = m + G1.reshape(-1, 1) * e1 + G2.reshape(-1, 1) * e2
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        r = truth.intersect_rays(origin, d)
        hit = np.isfinite(r)
        if abs(int(hit.sum()) - n_returns) <= 0.03 * n_returns:
            break
        delta *= math.sqrt(max(int(hit.sum()), 1) / n_returns)
    d, r = d[hit], r[hit] + rng.normal(0.0, sigma_m, int(hit.sum()))
    return origin + d * r[:, None]


def random_truth(kind: str, rng: np.random.Generator) -> Superellipsoid:
    yaw = float(rng.uniform(-math.pi, math.pi))
    center = (float(rng.uniform(-500, 500)), float(rng.uniform(-500, 500)), float(rng.uniform(50, 150)))
    if kind == "box":
        b = rng.uniform(2.0, 4.0)
        a = b * math.exp(rng.uniform(math.log(0.75), math.log(4.0 / 3.0)))
        return Superellipsoid(a, b, rng.uniform(2.0, 5.0), 4.0, 4.0, 4.0, center_m=center, yaw_rad=yaw)
    radius = rng.uniform(1.5, 3.5)
    return Superellipsoid(radius, radius, rng.uniform(2.0, 5.0), 1.0, 1.0, 10.0, center_m=center, yaw_rad=yaw)


def sensor_position(truth: Superellipsoid, azimuth_rad: float, rng: np.random.Generator) -> np.ndarray:
    c = np.asarray(truth.center_m)
    return c + np.array([RANGE_M * math.cos(azimuth_rad), RANGE_M * math.sin(azimuth_rad),
                         rng.uniform(-3.0, 3.0)])
