"""Step 8 of the safe fit (``safe_fit.fit_rays``): a band of hits whose height the rays leave hidden.

A scanning lidar's plane cuts an obstacle in a band (one or a few sweeps). Where no ray passed above (or
below) it, the vertical extent is hidden (step 2) and grown on that side (step 4), but the band shows the
horizontal extents at its own heights only: a ball cut near its bottom shows a small circle of it, the misses
beside the band stop any shape wider there, and a shape as narrow as the band above it too (what steps 3-4
build) holds a sliver of the ball (in flight: 2.4 m balls fitted 1.4 x 1.3 x 0.4 m, coverage 0.02).

The plausible round obstacles are the balls through the band: for two balls through one circle, the one
whose centre lies farther from the circle's plane holds the other on that side (at height z above the
plane the section radius^2 is rho^2 + 2 z h - z^2, growing with the centre's height h). So the ball of
radius A fitted to the hits (``_ball_through``: least squares of |p - c| - A, its centre on the side the
vertical grew) is tried for A from the size limit down to the band's radius rho, each with a margin of
z sigma, and the largest free space accepts holds every smaller one above the band. It replaces the shape
if it is larger (volume) and

- the band is one: the hits' height is at most ``BAND_MAX_HEIGHT`` x rho (hits up and down an obstacle
  are not a section of it, and a large ball through them need not hold a small one);
- it keeps the shape's end away from the growth (within ``EXTENT_SLACK`` of the shape's height): the
  obstacle may extend both ways from the band, and a ball on one side would give up the other;
- it holds ``own_min`` of its own hits (pulled 3 sigma in) and no ray enters it deeper than 0.95 x the
  tolerance (densely sampled, every ray near it: the rays kept near the estimate do not reach this far).

A shape that lets its own hits out is replaced by any such ball.
"""

from __future__ import annotations

import math

import numpy as np

from sensors.shapes.reconstruction import fit_circle
from sensors.shapes.safe_steps import _DENSE, _Constraints, _own_hits_held, _shape
from uavsim.world.superellipsoid import superellipsoid_volume

__all__: list[str] = []  # the safe fit's internals (``safe_fit`` imports them by name)

EXTENT_SLACK = 0.1  # a ball keeps the shape's end away from the growth but for this share of its height
BAND_MAX_HEIGHT = 1.5  # a band: its hits' height at most this times the radius of their section
BAND_RADIUS_QUANTILE = 0.95  # the band's section radius: this quantile of the hits' horizontal distances


def _ball_through(points: np.ndarray, c0: np.ndarray, radius_m: float, iters: int = 8) -> np.ndarray | None:
    """Centre [m] of the ball of ``radius_m`` nearest the points (least squares of |p - c| - R, Gauss-Newton
    from ``c0``), or None if it does not converge to a finite centre."""
    c = np.asarray(c0, float).copy()
    for _ in range(iters):
        d = points - c
        n = np.maximum(np.linalg.norm(d, axis=1), 1e-9)
        J = -d / n[:, None]
        try:
            step = np.linalg.solve(J.T @ J + 1e-9 * np.eye(3), -J.T @ (n - radius_m))
        except np.linalg.LinAlgError:
            return None
        c += step
        if float(np.linalg.norm(step)) < 1e-4:
            break
    return c if np.all(np.isfinite(c)) else None


def _band_ball(cons, hits, up: bool, steps: int, cap: float, lo_e: float, margin_m: float):
    """The largest ball through the band that free space accepts (module docstring) -> (centre, sizes,
    exponents) or None (no band, no circle, or every rung entered)."""
    circ = fit_circle(hits[:, :2])
    if circ is None:
        return None
    c_xy = circ[0]
    rho = float(np.quantile(np.linalg.norm(hits[:, :2] - c_xy, axis=1), BAND_RADIUS_QUANTILE))
    z_lo, z_hi = float(np.min(hits[:, 2])), float(np.max(hits[:, 2]))
    if not (0.0 < rho < cap) or z_hi - z_lo > BAND_MAX_HEIGHT * rho:
        return None
    side, z_far = (1.0, z_lo) if up else (-1.0, z_hi)
    cands, sizes = [], []
    for a in np.exp(np.linspace(math.log(cap), math.log(rho), steps + 1)):
        c0 = np.array([c_xy[0], c_xy[1], z_far + side * math.sqrt(max(a * a - rho * rho, 0.0))])
        c = _ball_through(hits, c0, float(a))
        if c is not None:
            cands.append(c)
            sizes.append(np.full(3, min(a + margin_m, cap)))
    lo = np.full(3, lo_e)
    k = cons.first_ok(zip(cands, sizes, [lo] * len(cands)), 0.0)
    return (cands[k], sizes[k], lo) if k >= 0 else None


def widen_band(rays, hits, sigma_m: float, tol_m: float, center, yaw: float, sizes, exps, lo_e: float,
               cap: float, steps: int, own_min: float, z_sigmas: float):
    """Step 8 (module docstring) on the safe shape (``center``, ``yaw``, ``sizes``, ``exps``) whose vertical
    is hidden -> (centre, yaw, sizes, exponents, deepest entry [m], at the size limit) of the ball that
    replaces it, or None."""
    center = np.asarray(center, float)
    cons = _Constraints(rays, sigma_m, tol_m)
    cons.keep_near(center, yaw, np.full(3, 2.0 * max(cap, float(np.max(sizes)))) + 1e-6)
    up = bool(center[2] > 0.5 * (float(np.min(hits[:, 2])) + float(np.max(hits[:, 2]))))  # the side it grew
    got = _band_ball(cons, hits, up, steps, cap, lo_e, z_sigmas * sigma_m)
    if got is None:
        return None
    c, s, e = got
    bottom, top = float(center[2] - sizes[2]), float(center[2] + sizes[2])
    slack = EXTENT_SLACK * (top - bottom)
    if (c[2] - s[2] > bottom + slack) if up else (c[2] + s[2] < top - slack):
        return None  # the end away from the growth is kept
    held = _own_hits_held(_shape(center, yaw, sizes, exps), hits, sigma_m) >= own_min
    if held and superellipsoid_volume(*s, e[0], e[1], e[2]) <= superellipsoid_volume(*sizes, exps[0], exps[1],
                                                                                        exps[2]):
        return None
    if _own_hits_held(_shape(c, yaw, s, e), hits, sigma_m) < own_min:
        return None
    deep = cons.depth(c, yaw, s, e, samples=_DENSE[0], refine=_DENSE[1])
    if deep > 0.95 * cons.tol:
        return None
    return c, yaw, s, e, deep, bool(s[0] >= cap - 1e-9)
