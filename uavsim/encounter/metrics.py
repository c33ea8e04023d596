"""Encounter metrics against the TRUE obstacle shapes (thesis 6.3.1, eq. 8.1).

Everything here is a pure function of arrays: the aircraft's logged
trajectory (times, positions, roll), the true obstacle centres at the same
times and the true shapes of ``uavsim.encounter.scenario.ShapeConfig``.

Separation is the distance from the aircraft reference point to the true
surface (0 inside). Zones are that surface inflated by the margins of
``ZonesConfig`` (for a sphere: R_c = r + collision margin, R_s = r + safety
margin, as the thesis's radii about the centre).

What counts as an instant (eq. 8.1). The thesis increments its fitness
"for each instant" of its fixed-step MATLAB loop, so its value scales with
the time step. Here an instant is a point of a fixed grid t_k = k * instant_s
(default 0.02 s, the 50 Hz scan rate of the thesis's 7.5 LIDAR study),
independent of the physics or logging step; separations at the instants
are interpolated linearly from the log, which must be at least as fine
(dt_log <= instant_s). For each obstacle and each instant, f += 50 if the
separation is inside the collision zone, += 1 if inside the safety zone but
not the collision zone; f is summed over obstacles (the thesis's "a given
obstacle"). Times in zones are integrated exactly on the piecewise-linear
separation, so they converge as the step shrinks rather than counting
samples.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np

from uavsim.encounter import metrics_kernels as _mk

INSTANT_S = 0.02
_trapezoid = getattr(np, "trapezoid", None) or np.trapz
COLLISION_WEIGHT = 50
SAFETY_WEIGHT = 1


# --------------------------------------------------------------------------
# Distance to a true shape (thesis eq. 4.40, p = q = r)
# --------------------------------------------------------------------------


def _local(shape: Any, center: np.ndarray, points: np.ndarray) -> np.ndarray:
    d = np.asarray(points, dtype=float) - np.asarray(center, dtype=float)
    yaw = math.radians(shape.yaw_deg)
    if yaw != 0.0:
        # yaw about +z from +x (counter-clockwise, as uavsim.world.obstacles): local = R(-yaw) d
        c, s = math.cos(yaw), math.sin(yaw)
        x = c * d[..., 0] + s * d[..., 1]
        y = -s * d[..., 0] + c * d[..., 1]
        d = np.stack([x, y, d[..., 2]], axis=-1)
    return np.abs(d)


def _project_distance(q: np.ndarray, axes: np.ndarray, m: float) -> np.ndarray:
    """Distance from first-octant points q (outside) to |x/a|^m+... = 1, m >= 1.

    KKT of min |x - q|^2 s.t. Gamma(x) = 1: x_i + lam * m x_i^(m-1) / a_i^m = q_i.
    For fixed lam each component is a monotone 1-D root on [0, q_i]
    (bisection); Gamma(x(lam)) falls monotonically with lam (outer bisection
    on log lam). Convex shapes only (m >= 1), where the KKT point is the minimum.
    """
    u_q = q / axes  # normalised coordinates
    lo = np.full(q.shape[0], -40.0)
    hi = np.full(q.shape[0], 40.0)
    buf = np.empty_like(u_q)
    if m == 2.0 and 2.0 in _mk.SQUARE_EXPONENTS:   # the loop below, compiled but for numpy's exp
        mid, out = np.zeros(q.shape[0]), np.empty(q.shape[0])   # 0.5 * (-40 + 40)
        for _ in range(56):
            _mk.outer_step(np.exp(mid), q, u_q, axes, lo, hi, mid, buf)
        _mk.final_distance(np.exp(mid), q, u_q, axes, buf, out)
        return out

    def x_of(lam: np.ndarray) -> np.ndarray:
        if m in _mk.SQUARE_EXPONENTS:   # the same halvings, compiled (uavsim.encounter.metrics_kernels)
            _mk.inner_bisection(lam, q, u_q, axes, m, buf)
            return buf
        # solve a u + lam m u^(m-1) / a = q  for u in [0, q/a]
        ulo = np.zeros_like(u_q)
        uhi = u_q.copy()
        k = (lam[:, None] * m) / axes
        for _ in range(48):
            mid = 0.5 * (ulo + uhi)
            g = axes * mid + k * mid ** (m - 1.0) - q
            pos = g > 0
            uhi = np.where(pos, mid, uhi)
            ulo = np.where(pos, ulo, mid)
        return 0.5 * (ulo + uhi)

    for _ in range(56):
        mid = 0.5 * (lo + hi)
        u = x_of(np.exp(mid))
        gamma = np.sum(u ** m, axis=1)
        outside = gamma > 1.0  # lam too small
        lo = np.where(outside, mid, lo)
        hi = np.where(outside, hi, mid)
    u = x_of(np.exp(0.5 * (lo + hi)))
    return np.linalg.norm(u * axes - q, axis=1)


def surface_distance(shape: Any, center: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance [m] from each point (N, 3) to the true surface (0 inside).

    ``center`` is (3,) or (N, 3). Exact for spheres and boxes (closed form),
    cylinders; numerical (to ~1e-9 m) for ellipsoids and convex superellipsoids.
    """
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    q = _local(shape, center, pts)
    q = np.broadcast_to(q, pts.shape).copy() if q.shape != pts.shape else q
    a, b, c = shape.semi_axes_m()
    axes = np.array([a, b, c], dtype=float)
    m = shape.exponent()
    if math.isinf(m):
        return np.linalg.norm(np.maximum(q - axes, 0.0), axis=1)
    if shape.kind == "cylinder":
        radial = np.maximum(np.hypot(q[:, 0], q[:, 1]) - a, 0.0)
        return np.hypot(radial, np.maximum(q[:, 2] - c, 0.0))
    if m == 2.0 and a == b == c:
        return np.maximum(np.linalg.norm(q, axis=1) - a, 0.0)
    out = np.zeros(q.shape[0])
    gamma = np.sum((q / axes) ** m, axis=1)
    outside = gamma > 1.0
    if np.any(outside):
        out[outside] = _project_distance(q[outside], axes, m)
    return out


def _inscribed_radius(shape: Any) -> float:
    return float(min(shape.semi_axes_m()))


def separation(shape: Any, centers: np.ndarray, points: np.ndarray, *, need_below_m: float) -> np.ndarray:
    """Surface distances where they may be <= ``need_below_m``; elsewhere a lower bound.

    Exact values are computed wherever the bounding-sphere lower bound is
    below ``need_below_m`` or below the smallest upper bound (so the minimum is exact).
    """
    pts = np.asarray(points, dtype=float)
    cd = np.linalg.norm(pts - np.asarray(centers, dtype=float), axis=1)
    lb = np.maximum(cd - shape.bounding_radius_m(), 0.0)
    ub = np.maximum(cd - _inscribed_radius(shape), 0.0)
    thresh = max(need_below_m, float(np.min(ub)) if ub.size else 0.0)
    exact = lb <= thresh
    out = lb.copy()
    if np.any(exact):
        cen = np.broadcast_to(np.asarray(centers, dtype=float), pts.shape)
        out[exact] = surface_distance(shape, cen[exact], pts[exact])
    return out


# --------------------------------------------------------------------------
# Time in zone, instants, path geometry
# --------------------------------------------------------------------------


def time_below(t: np.ndarray, d: np.ndarray, r: float) -> float:
    """Time [s] with d(t) <= r, d linear between samples (exact crossings)."""
    t = np.asarray(t, dtype=float)
    d = np.asarray(d, dtype=float)
    if t.size < 2:
        return 0.0
    d0, d1 = d[:-1], d[1:]
    dt = np.diff(t)
    inside0, inside1 = d0 <= r, d1 <= r
    full = inside0 & inside1
    total = float(np.sum(dt[full]))
    part = inside0 ^ inside1
    if np.any(part):
        lo = np.minimum(d0[part], d1[part])
        hi = np.maximum(d0[part], d1[part])
        frac = (r - lo) / np.where(hi > lo, hi - lo, 1.0)
        total += float(np.sum(dt[part] * np.clip(frac, 0.0, 1.0)))
    return total


def instant_grid(t0: float, t1: float, instant_s: float = INSTANT_S) -> np.ndarray:
    """The fitness instants k * instant_s inside [t0, t1] (k integer)."""
    k0 = math.ceil(t0 / instant_s - 1e-9)
    k1 = math.floor(t1 / instant_s + 1e-9)
    return np.arange(k0, k1 + 1) * instant_s


def fitness_eq_8_1(t: np.ndarray, separations: Sequence[np.ndarray], collision_m: float,
                   safety_m: float, instant_s: float = INSTANT_S) -> int:
    """Thesis eq. 8.1 summed over obstacles at the fixed instants (module docstring)."""
    t = np.asarray(t, dtype=float)
    if t.size >= 2 and float(np.max(np.diff(t))) > instant_s * (1 + 1e-9):
        raise ValueError(
            f"fitness_eq_8_1: log step {float(np.max(np.diff(t))):g} s: must be <= instant_s = {instant_s:g} s"
        )
    grid = instant_grid(float(t[0]), float(t[-1]), instant_s)
    f = 0
    for d in separations:
        dg = np.interp(grid, t, d)
        col = dg <= collision_m
        saf = (dg <= safety_m) & ~col
        f += COLLISION_WEIGHT * int(np.sum(col)) + SAFETY_WEIGHT * int(np.sum(saf))
    return f


def path_deviation(points: np.ndarray, waypoints: np.ndarray) -> np.ndarray:
    """3-D distance [m] from each point (N, 3) to the waypoint polyline."""
    p = np.asarray(points, dtype=float)
    w = np.asarray(waypoints, dtype=float)
    best = np.full(p.shape[0], np.inf)
    for a, b in zip(w[:-1], w[1:]):
        ab = b - a
        L2 = float(ab @ ab)
        s = np.zeros(p.shape[0]) if L2 == 0 else np.clip((p - a) @ ab / L2, 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(p - (a + s[:, None] * ab), axis=1))
    return best


def return_to_path(t: np.ndarray, deviation: np.ndarray, tol_m: float) -> tuple[bool, float, float]:
    """(returned, t_leave, time_to_return) for a path tolerance ``tol_m``.

    t_leave: first time the deviation exceeds ``tol_m`` (nan if never).
    Returned when, after leaving, the deviation is back within ``tol_m``
    and stays there to the end of the log; time_to_return is from t_leave
    to the start of that final stretch (0 if it never left, inf if it never
    came back).
    """
    t = np.asarray(t, dtype=float)
    out = np.asarray(deviation) > tol_m
    if not np.any(out):
        return True, math.nan, 0.0
    i_leave = int(np.argmax(out))
    if out[-1]:
        return False, float(t[i_leave]), math.inf
    i_last_out = len(out) - 1 - int(np.argmax(out[::-1]))
    return True, float(t[i_leave]), float(t[i_last_out + 1] - t[i_leave])


# --------------------------------------------------------------------------
# Per-run metrics
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class ObstacleTruth:
    """A true obstacle over the log: its shape and centre at each log time (N, 3)."""

    shape: Any
    centers_m: np.ndarray
    name: str = ""


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one encounter (see module docstring for definitions)."""

    collision: bool
    close_call: bool  # safety zone breached, no collision
    fitness: int  # thesis eq. 8.1, instants of ``instant_s``
    instant_s: float
    min_separation_m: float  # to the nearest true surface
    closest_obstacle: int
    t_min_separation_s: float
    time_in_collision_zone_s: float
    time_in_safety_zone_s: float  # inside R_s, including the collision zone
    time_in_action_zone_s: float
    max_bank_deg: float  # up to the first collision, if any (after it contact dynamics rule)
    max_path_deviation_m: float
    mean_path_deviation_m: float
    returned_to_path: bool
    time_to_return_s: float
    first_detection_range_m: float  # smallest over obstacles detected; nan if none
    first_detection_ranges_m: tuple[float, ...] = field(default=())  # per obstacle, nan if never
    first_detection_times_s: tuple[float, ...] = field(default=())  # per obstacle [s], nan if never
    t_first_collision_s: float = math.nan  # first entry into a collision zone; nan if none
    # False when the run ended before any obstacle's closest approach (every separation still falling
    # at the last sample, none within the safety zone): nothing was avoided yet
    encounter_complete: bool = True

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["first_detection_ranges_m"] = list(self.first_detection_ranges_m)
        d["first_detection_times_s"] = list(self.first_detection_times_s)
        return d

    def verdict(self) -> str:
        if self.collision:
            return "COLLISION"
        if self.close_call:
            return "AVOIDED (close call: safety zone breached)"
        if not self.encounter_complete:
            return "NO ENCOUNTER (the run ended before any obstacle's closest approach)"
        return "AVOIDED"


def compute_metrics(
    t: np.ndarray,
    position_m: np.ndarray,
    roll_rad: np.ndarray,
    obstacles: Sequence[ObstacleTruth],
    zones: Any,
    waypoints: np.ndarray,
    *,
    detection_times_s: Sequence[float] | None = None,
    path_tolerance_m: float = 5.0,
    instant_s: float = INSTANT_S,
) -> RunMetrics:
    """All per-run metrics.

    ``detection_times_s[i]`` is the first time obstacle i was detected (nan
    if never); the first-detection range is its true surface separation then.
    """
    t = np.asarray(t, dtype=float)
    pos = np.asarray(position_m, dtype=float)
    seps = [separation(o.shape, o.centers_m, pos, need_below_m=zones.action_margin_m) for o in obstacles]
    if seps:
        mins = [float(np.min(s)) for s in seps]
        j = int(np.argmin(mins))
        min_sep = mins[j]
        t_min = float(t[int(np.argmin(seps[j]))])
    else:
        j, min_sep, t_min = -1, math.inf, math.nan
    tc = sum(time_below(t, s, zones.collision_margin_m) for s in seps)
    ts = sum(time_below(t, s, zones.safety_margin_m) for s in seps)
    ta = sum(time_below(t, s, zones.action_margin_m) for s in seps)
    collision = bool(seps) and min_sep <= zones.collision_margin_m
    t_hit = math.nan
    if collision:
        t_hit = min(float(t[int(np.argmax(sp <= zones.collision_margin_m))]) for sp in seps
                    if np.any(sp <= zones.collision_margin_m))
    roll = np.abs(np.asarray(roll_rad, dtype=float))
    if collision:  # after contact MuJoCo's collision dynamics, not the autopilot, set the attitude
        roll = roll[t <= t_hit]
    close = (not collision) and bool(seps) and min_sep <= zones.safety_margin_m
    # an obstacle's closest approach is behind the aircraft once its separation stopped falling
    complete = collision or close or any(len(sp) > 1 and int(np.argmin(sp)) < len(sp) - 1 for sp in seps)
    fit = fitness_eq_8_1(t, seps, zones.collision_margin_m, zones.safety_margin_m, instant_s)
    dev = path_deviation(pos, waypoints)
    returned, _, ttr = return_to_path(t, dev, path_tolerance_m)
    ranges: list[float] = []
    if detection_times_s is not None:
        for o, td in zip(obstacles, detection_times_s):
            if td is None or not math.isfinite(td):
                ranges.append(math.nan)
            else:
                # exact separation at the detection time (not the lower bound)
                p = np.array([np.interp(td, t, pos[:, k]) for k in range(3)])
                c = np.array([np.interp(td, t, np.asarray(o.centers_m)[:, k]) for k in range(3)]) \
                    if np.ndim(o.centers_m) == 2 else np.asarray(o.centers_m)
                ranges.append(float(surface_distance(o.shape, c, p[None, :])[0]))
    finite = [r for r in ranges if math.isfinite(r)]
    return RunMetrics(
        collision=collision,
        close_call=close,
        fitness=fit,
        instant_s=instant_s,
        min_separation_m=min_sep,
        closest_obstacle=j,
        t_min_separation_s=t_min,
        time_in_collision_zone_s=tc,
        time_in_safety_zone_s=ts,
        time_in_action_zone_s=ta,
        max_bank_deg=float(np.degrees(np.max(roll))) if len(roll) else 0.0,
        t_first_collision_s=t_hit,
        max_path_deviation_m=float(np.max(dev)),
        mean_path_deviation_m=float(_trapezoid(dev, t) / (t[-1] - t[0])) if t.size > 1 else float(dev[0]),
        returned_to_path=returned,
        time_to_return_s=ttr,
        first_detection_range_m=min(finite) if finite else math.nan,
        first_detection_ranges_m=tuple(ranges),
        first_detection_times_s=tuple(math.nan if td is None or not math.isfinite(td) else float(td)
                                      for td in (detection_times_s or ())),
        encounter_complete=bool(complete),
    )


def aggregate(runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Aggregate per-run metric dicts (``RunMetrics.as_dict``) over a set of runs.

    Rates as in thesis Tables 8.1-8.3: failure rate = fraction with a
    collision, close-call rate = fraction that breached R_s without a
    collision; fitness is the sum over runs (the thesis's f(beta)).
    """
    n = len(runs)
    if n == 0:
        return {"runs": 0}

    def col(k: str) -> np.ndarray:
        return np.array([float(r[k]) for r in runs], dtype=float)

    sep = col("min_separation_m")
    fdr = col("first_detection_range_m")
    ttr = col("time_to_return_s")
    finite_ttr = ttr[np.isfinite(ttr)]
    return {
        "runs": n,
        "collisions": int(sum(bool(r["collision"]) for r in runs)),
        "no_encounter": int(sum(not r.get("encounter_complete", True) for r in runs)),
        "close_calls": int(sum(bool(r["close_call"]) for r in runs)),
        "failure_rate": float(np.mean([bool(r["collision"]) for r in runs])),
        "close_call_rate": float(np.mean([bool(r["close_call"]) for r in runs])),
        "fitness_total": int(sum(int(r["fitness"]) for r in runs)),
        "fitness_mean": float(np.mean(col("fitness"))),
        "min_separation_m_min": float(np.min(sep)),
        "min_separation_m_mean": float(np.mean(sep)),
        "max_bank_deg_max": float(np.max(col("max_bank_deg"))),
        "max_path_deviation_m_mean": float(np.mean(col("max_path_deviation_m"))),
        "returned_to_path_rate": float(np.mean([bool(r["returned_to_path"]) for r in runs])),
        "time_to_return_s_mean": float(np.mean(finite_ttr)) if finite_ttr.size else math.nan,
        "first_detection_range_m_mean": float(np.nanmean(fdr)) if np.any(np.isfinite(fdr)) else math.nan,
        "undetected_runs": int(np.sum(~np.isfinite(fdr))),
    }
