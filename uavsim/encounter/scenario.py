"""Closed-loop encounter scenarios: TOML files read into frozen dataclasses.

A scenario holds only values (inert configuration); ``uavsim.encounter.closed_loop``
turns it into a running simulation. Every key is checked once, on load:
an unknown key, a wrong type or a value out of range raises
:class:`ScenarioError` (a ``ValueError``) whose message starts with the
key's full path, e.g.::

    obstacles[2].shape.a_m = 'big': expected a number

Layout of a scenario file (all lengths in metres, world frame x east,
y north, z up; angles in degrees at this boundary, ``_deg`` suffix)::

    name = "head_on"
    seed = 1
    duration_s = 30.0
    waypoints = [[0, 0, 100], [0, 600, 100]]   # the global path

    [aircraft]            # airframe, start state, limits
    [zones]               # R_c / R_s / R_a margins around the true shapes
    [[sensors]]           # preset + mount site + azimuth/elevation
    [tracking]            # tracker and fusion choice
    [shape_fitting]
    [planner]
    [[obstacles]]         # true shape and straight-line motion
    [obstacles.shape]
    [simulation]          # physics step, control and log rates

Zones (thesis 6.3.1, eq. 6.6, eq. 8.1). The thesis models every obstacle
as a sphere whose radius *is* R_c, with R_s and R_a larger radii about the
same centre. Here the true obstacle has a shape (sphere, ellipsoid,
superellipsoid of thesis eq. 4.40, box), so the zones are the shape
inflated by a margin: the aircraft reference point is inside the collision
zone when its distance to the true surface is <= ``zones.collision_margin_m``
(half the wing span is the natural value), inside the safety zone when
<= ``zones.safety_margin_m``, inside the action zone when
<= ``zones.action_margin_m``. For a sphere of radius r this is the thesis's
R_c = r + collision margin, R_s = r + safety margin, R_a = r + action margin.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import re
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


class ScenarioError(ValueError):
    """A scenario value that cannot be used; the message names its key path."""


# --------------------------------------------------------------------------
# Schema helpers
# --------------------------------------------------------------------------


def _meta(*, doc: str = "", choices: tuple[str, ...] | None = None, lo: float | None = None,
          hi: float | None = None, lo_open: bool = False, length: int | None = None,
          min_items: int = 0, max_items: int | None = None) -> dict[str, Any]:
    return {"doc": doc, "choices": choices, "lo": lo, "hi": hi, "lo_open": lo_open,
            "length": length, "min_items": min_items, "max_items": max_items}


def F(default: Any = dataclasses.MISSING, **kw: Any) -> Any:
    """A dataclass field with validation metadata (range, choices, vector length)."""
    if isinstance(default, (list, dict)):
        raise TypeError("use tuples for defaults")
    return field(default=default, metadata=_meta(**kw))


MAX_DURATION_S = 3600.0   # a run's logs are held in memory (50 Hz rows): an hour is ~20 MB
MAX_OBSTACLES = 1000      # per-obstacle work every radar update; the benchmarks go to 200
MAX_SCENARIO_BYTES = 4_000_000   # 1000 obstacles of a few hundred bytes each, with room to spare
MAX_COORDINATE_M = 1e6    # positions within 1000 km of the origin (double precision to well below a mm)
MAX_WIND_FRACTION = 0.9   # |wind| below 0.9 airspeed: the aircraft can make headway against it

SHAPE_KINDS = ("sphere", "ellipsoid", "superellipsoid", "box", "cylinder")
MOTION_KINDS = ("constant_velocity", "waypoints")


@dataclass(frozen=True)
class ShapeConfig:
    """True obstacle shape, thesis eq. 4.40 with p = q = r.

    Gamma = |x/a|^(2p) + |y/b|^(2p) + |z/c|^(2p) = 1 on the surface, in the
    obstacle's own axes, rotated by ``yaw_deg`` about world +z from world +x
    (counter-clockwise seen from above: MuJoCo's and ``uavsim.world.obstacles``'
    convention for a shape's orientation, not an aviation heading), so yaw 0
    puts the ``a`` axis along world x (east). ``sphere`` uses ``radius_m``
    (a = b = c, p = 1); ``ellipsoid`` is p = 1; ``box`` is p -> infinity
    (a, b, c are half extents); ``superellipsoid`` takes ``p`` >= 1 (convex
    shapes only, as ``uavsim.world.obstacles``); ``cylinder`` has its axis along z,
    ``radius_m`` and half-height ``c_m``.
    """

    kind: str = F("sphere", choices=SHAPE_KINDS)
    radius_m: float = F(0.0, lo=0.0, hi=1000.0)
    a_m: float = F(0.0, lo=0.0, hi=1000.0)
    b_m: float = F(0.0, lo=0.0, hi=1000.0)
    c_m: float = F(0.0, lo=0.0, hi=1000.0)
    p: float = F(1.0, lo=1.0, hi=20.0)  # beyond ~20 a superellipsoid is a box to the mm: use kind = "box"
    yaw_deg: float = F(0.0)

    def semi_axes_m(self) -> tuple[float, float, float]:
        if self.kind == "sphere":
            return (self.radius_m, self.radius_m, self.radius_m)
        if self.kind == "cylinder":
            return (self.radius_m, self.radius_m, self.c_m)
        return (self.a_m, self.b_m, self.c_m)

    def exponent(self) -> float:
        """The 2p of eq. 4.40 (inf for a box)."""
        if self.kind == "box":
            return math.inf
        if self.kind in ("sphere", "ellipsoid"):
            return 2.0
        return 2.0 * self.p

    def bounding_radius_m(self) -> float:
        a, b, c = self.semi_axes_m()
        if self.kind == "box" or (self.kind == "superellipsoid" and self.p > 1.0):
            return math.sqrt(a * a + b * b + c * c)
        if self.kind == "cylinder":
            return math.hypot(a, c)
        return max(a, b, c)


@dataclass(frozen=True)
class ObstacleConfig:
    """One obstacle: its true shape and its motion from ``position_m`` at t = 0.

    ``motion = "constant_velocity"``: p(t) = position_m + velocity_mps t
    (static when the velocity is zero). ``motion = "waypoints"``: from
    position_m through ``path_m`` at ``speed_mps`` (uavsim.world.obstacles.Waypoints),
    stopping at the last point or, with ``loop``, starting again.
    """

    position_m: tuple[float, float, float] = F(length=3)
    name: str = F("")
    shape: ShapeConfig = field(default_factory=ShapeConfig)
    velocity_mps: tuple[float, float, float] = F((0.0, 0.0, 0.0), length=3)
    motion: str = F("constant_velocity", choices=MOTION_KINDS)
    path_m: tuple[tuple[float, float, float], ...] = F((), length=3)
    speed_mps: float = F(0.0, lo=0.0, hi=100.0)
    loop: bool = F(False)

    def motion_model(self) -> Any:
        """The ``uavsim.world.obstacles`` motion (Static, Linear or Waypoints) of this obstacle."""
        from uavsim.world.obstacles import Linear, Static, Waypoints

        if self.motion == "waypoints":
            return Waypoints((tuple(self.position_m), *self.path_m), self.speed_mps, 0.0, self.loop)
        if any(self.velocity_mps):
            return Linear(tuple(self.position_m), tuple(self.velocity_mps))
        return Static(tuple(self.position_m))

    def centers_at(self, t_s: np.ndarray) -> np.ndarray:
        """True centre (n, 3) at times t_s [s]."""
        return np.asarray(self.motion_model().position_at(np.asarray(t_s, dtype=float)), dtype=float)


@dataclass(frozen=True)
class AircraftConfig:
    """Airframe and its start state. Course clockwise from north (+y)."""

    airframe: str = F("aerosonde4")
    airspeed_mps: float = F(15.0, lo=0.0, lo_open=True)
    bank_max_deg: float = F(45.0, lo=0.0, hi=79.0, lo_open=True)
    roll_rate_limit_dps: float = F(60.0, lo=0.0, hi=360.0, lo_open=True)
    wind_mps: tuple[float, float, float] = F((0.0, 0.0, 0.0), length=3)
    start_position_m: tuple[float, float, float] = F((0.0, 0.0, 100.0), length=3)
    start_course_deg: float | None = F(None)  # default: towards the first waypoint after the start


@dataclass(frozen=True)
class ZonesConfig:
    """Margins around the TRUE shape (see module docstring) [m]."""

    collision_margin_m: float = F(1.9, lo=0.0)  # aerosonde4 half span 1.88 m
    safety_margin_m: float = F(5.0, lo=0.0)
    action_margin_m: float = F(20.0, lo=0.0)


@dataclass(frozen=True)
class SensorConfig:
    """One sensor: a device preset on a named airframe site, pointed by az/el.

    ``azimuth_deg`` is positive to the left of the nose (about body +z, as
    sensors.detection's SPHERICAL frame), ``elevation_deg`` positive up.
    ``rate_hz`` = 0 keeps the preset's rate; ``max_range_m`` = 0 and
    ``fov_h_deg`` = 0 keep the preset's range and horizontal field of view
    (the range and FOV studies of thesis 7.4-7.5 vary them).
    """

    name: str = F()
    preset: str = F()
    mount: str = F()
    azimuth_deg: float = F(0.0, lo=-180.0, hi=180.0)
    elevation_deg: float = F(0.0, lo=-90.0, hi=90.0)
    rate_hz: float = F(0.0, lo=0.0, hi=20000.0)  # a lidar fires ray by ray: 100 per physics step at most
    noise: bool = F(True)
    max_range_m: float = F(0.0, lo=0.0, hi=10000.0)
    fov_h_deg: float = F(0.0, lo=0.0, hi=360.0)


TRACKERS = ("los_ekf", "decorrelated", "unbiased", "mucm", "standard", "ekf")
FUSIONS = ("central", "weighted", "parzen", "covariance_weighted")


@dataclass(frozen=True)
class TrackingConfig:
    """Tracker and fusion choice (``sensors.tracking.manager.TrackManager``).

    ``tracker`` is the per-track filter for range sensors: ``los_ekf`` (the
    default and the project's recommended radar filter: the line-of-sight
    EKF of sensors.tracking.los_ekf, gated with the decorrelated converted
    measurement), a converted-measurement KF (``decorrelated``, ``unbiased``
    = Mo et al. 1998 / thesis eqs 4.31-4.39, ``mucm``, ``standard`` = thesis
    eqs 4.21-4.30) or the spherical ``ekf``. ``fusion = "central"``: every sensor's detections go
    straight to one track manager (measurement-level fusion). ``weighted``
    (thesis eqs 5.1-5.5), ``parzen`` (eqs 5.6-5.7), ``covariance_weighted``:
    every ``fusion_window_s`` the detections of the window are grouped by
    world point (within ``fusion_radius_m``); in a group seen by two or more
    sensors the sensors' detections are paired newest first (each used once)
    and each set becomes one fused WORLD detection (sensors.fusion); the
    rest pass unchanged.
    """

    tracker: str = F("los_ekf", choices=TRACKERS)
    fusion: str = F("central", choices=FUSIONS)
    rate_hz: float = F(100.0, lo=0.0, hi=1000.0, lo_open=True)
    gate_probability: float = F(0.9999, lo=0.0, hi=1.0, lo_open=True)
    confirm_updates: int = F(3, lo=1)
    max_coast_s: float = F(5.0, lo=0.0, lo_open=True)
    process_noise_psd: float = F(1.0, lo=0.0)
    initial_velocity_sigma_mps: float = F(20.0, lo=0.0, lo_open=True)
    fusion_window_s: float = F(0.02, lo=0.0, lo_open=True)
    fusion_radius_m: float = F(5.0, lo=0.0, lo_open=True)


@dataclass(frozen=True)
class ShapeFittingConfig:
    """Superellipsoid fitting of each track's range returns (sensors.shapes.fitting).

    Until a track has a fit, the planner uses ``prior_radius_m`` as its
    bounding radius, and never less afterwards. ``max_points`` returns are
    kept per track (newest). Fitting is a slow, planning-level estimate, so
    it runs on a budget: a track is (re)fitted at most ``rate_hz`` times a
    second (the fitting tick), only within ``max_range_m`` of the aircraft
    (beyond, the returns are the radar's nearest point, repeated, and the
    planner's action zones, ~35 m at 15 m/s and 45 deg, are far off), only
    once it has ``min_points`` returns, and a refit only when the returns
    new since its last fit number at least ``min_points`` and at least
    ``min_new_fraction`` of the returns that fit used; each refit is warm
    started from the previous fit (carried along by the track velocity).
    """

    enabled: bool = F(True)
    rate_hz: float = F(0.5, lo=0.0, hi=200.0, lo_open=True)
    min_new_fraction: float = F(0.2, lo=0.0)
    min_points: int = F(20, lo=3)  # about twice a superellipsoid's parameter count (centre, axes, exponents, yaw)
    max_points: int = F(300, lo=10)
    max_nfev: int = F(30, lo=1)
    association_radius_m: float = F(10.0, lo=0.0, lo_open=True)
    prior_radius_m: float = F(2.0, lo=0.0)
    max_fit_radius_m: float = F(200.0, lo=0.0, lo_open=True)  # fits with a larger bounding radius are ignored
    max_range_m: float = F(80.0, lo=0.0, lo_open=True)  # tracks farther from the aircraft are not fitted


PLANNER_KINDS = ("potential_field", "none")


@dataclass(frozen=True)
class PlannerConfig:
    """Avoidance parameters (thesis 6.3; eqs 6.3-6.6, pseudo-code 2).

    Maps one to one onto ``planners``: ``kind`` potential_field ->
    PotentialFieldAvoider, none -> StraightToGoalAvoider (no avoidance);
    FieldConfig (alpha_pf, s_max_s_per_m, theta_cut_deg, path_capture_time_s,
    hysteresis_frac), GuidanceConfig (course_gain_per_s, climb limits; the
    bank limit is ``aircraft.bank_max_deg``), ZonePolicy (own_radius_m,
    reaction_time_s, min_margin_m, lead_factor, detection_radius_m; the bank
    and roll-rate limits are the aircraft's) and GlobalPath.acceptance_radius_m.
    """

    kind: str = F("potential_field", choices=PLANNER_KINDS)
    rate_hz: float = F(20.0, lo=0.0, hi=200.0, lo_open=True)
    alpha_pf: float = F(0.7, lo=0.0, hi=1.0)
    s_max_s_per_m: float = F(0.4, lo=0.0, lo_open=True)
    theta_cut_deg: float = F(90.0, lo=0.0, hi=180.0, lo_open=True)
    path_capture_time_s: float = F(10.0, lo=0.0, lo_open=True)
    hysteresis_frac: float = F(0.25, lo=0.0)
    course_gain_per_s: float = F(1.0, lo=0.0, lo_open=True)
    max_climb_rate_mps: float = F(3.0, lo=0.0, lo_open=True)
    max_descent_rate_mps: float = F(4.0, lo=0.0, lo_open=True)
    head_on_half_angle_deg: float = F(15.0, lo=0.0, hi=90.0)
    climb_threshold_mps: float = F(0.5, lo=0.0)
    own_radius_m: float = F(1.9, lo=0.0)
    reaction_time_s: float = F(0.1, lo=0.0)
    min_margin_m: float = F(2.0, lo=0.0)
    lead_factor: float = F(1.0, lo=1.0)
    detection_radius_m: float = F(120.0, lo=0.0, lo_open=True)
    acceptance_radius_m: float = F(10.0, lo=0.0, lo_open=True)


@dataclass(frozen=True)
class SimulationConfig:
    """Steps and rates of the flight core (uavsim.flight.flight_scenario.FlightScenario).

    ``log_rate_hz`` >= 50 Hz so the metrics' fitness instants (20 ms) are
    resolved by the log.
    """

    physics_dt_s: float = F(0.005, lo=0.0001, hi=0.02)
    control_rate_hz: float = F(50.0, lo=0.0, hi=1000.0, lo_open=True)
    log_rate_hz: float = F(50.0, lo=50.0, hi=1000.0)


@dataclass(frozen=True)
class Scenario:
    """A closed-loop encounter, as read from a TOML file."""

    name: str = F()
    seed: int = F(lo=0)
    duration_s: float = F(lo=0.0, hi=MAX_DURATION_S, lo_open=True)
    waypoints: tuple[tuple[float, float, float], ...] = F(length=3, min_items=2, max_items=1000)
    aircraft: AircraftConfig = field(default_factory=AircraftConfig)
    zones: ZonesConfig = field(default_factory=ZonesConfig)
    sensors: tuple[SensorConfig, ...] = F((), max_items=32)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    shape_fitting: ShapeFittingConfig = field(default_factory=ShapeFittingConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    obstacles: tuple[ObstacleConfig, ...] = F((), max_items=MAX_OBSTACLES)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    description: str = F("")


# --------------------------------------------------------------------------
# Building dataclasses from plain data, with key paths in every error
# --------------------------------------------------------------------------


def _describe(v: Any) -> str:
    return repr(v)


def _err(path: str, value: Any, what: str) -> ScenarioError:
    return ScenarioError(f"{path} = {_describe(value)}: {what}")


def _number(path: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _err(path, v, "expected a number")
    x = float(v)
    if not math.isfinite(x):
        raise _err(path, v, "expected a finite number")
    return x


def _check_range(path: str, x: float, meta: dict[str, Any]) -> None:
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and (x < lo or (meta.get("lo_open") and x == lo)):
        rel = ">" if meta.get("lo_open") else ">="
        rng = f"{rel} {lo:g}" + (f" and <= {hi:g}" if hi is not None else "")
        raise _err(path, x, f"must be {rng}")
    if hi is not None and x > hi:
        raise _err(path, x, f"must be <= {hi:g}" + (f" and >= {lo:g}" if lo is not None else ""))


def _vector(path: str, v: Any, n: int) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)):
        raise _err(path, v, f"expected a list of {n} numbers")
    if len(v) != n:
        raise _err(path, v, f"expected a list of {n} numbers, got {len(v)}")
    return tuple(_number(f"{path}[{i}]", x) for i, x in enumerate(v))


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _build(cls: type, data: Any, path: str) -> Any:
    if not isinstance(data, dict):
        raise _err(path or cls.__name__, data, "expected a table")
    hints = _hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = [k for k in data if k not in fields]
    if unknown:
        k = unknown[0]
        where = f"{path}.{k}" if path else k
        raise ScenarioError(
            f"{where}: unknown key (allowed in {path or 'the top level'}: {', '.join(sorted(fields))})"
        )
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        where = f"{path}.{name}" if path else name
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ScenarioError(f"{where}: missing required key")
            continue
        kwargs[name] = _value(hints[name], data[name], where, f.metadata)
    return cls(**kwargs)


def _value(tp: Any, v: Any, path: str, meta: Any) -> Any:
    meta = dict(meta or {})
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is typing.Union or str(origin) == "<class 'types.UnionType'>" or (
        origin is not None and type(None) in args
    ):
        inner = [a for a in args if a is not type(None)]
        if v is None:
            return None
        return _value(inner[0], v, path, meta)
    if dataclasses.is_dataclass(tp):
        return _build(tp, v, path)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            item = args[0]
            if not isinstance(v, (list, tuple)):
                raise _err(path, v, "expected a list")
            if len(v) < meta.get("min_items", 0):
                raise _err(path, v, f"expected at least {meta['min_items']} items")
            if meta.get("max_items") is not None and len(v) > meta["max_items"]:
                raise ScenarioError(f"{path}: {len(v)} items: at most {meta['max_items']} allowed")
            if typing.get_origin(item) is tuple:
                n = meta["length"]
                return tuple(_vector(f"{path}[{i}]", x, n) for i, x in enumerate(v))
            return tuple(_value(item, x, f"{path}[{i}]", {}) for i, x in enumerate(v))
        return _vector(path, v, len(args))
    if tp is bool:
        if not isinstance(v, bool):
            raise _err(path, v, "expected true or false")
        return v
    if tp is int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise _err(path, v, "expected an integer")
        _check_range(path, v, meta)
        return v
    if tp is float:
        x = _number(path, v)
        _check_range(path, x, meta)
        return x
    if tp is str:
        if not isinstance(v, str):
            raise _err(path, v, "expected a string")
        choices = meta.get("choices")
        if choices and v not in choices:
            raise _err(path, v, f"must be one of {', '.join(choices)}")
        return v
    raise TypeError(f"scenario schema: unsupported type {tp!r} at {path}")


# --------------------------------------------------------------------------
# Semantic checks (cross-field)
# --------------------------------------------------------------------------


def _check_coordinates(path: str, p: typing.Sequence[float]) -> None:
    if any(abs(x) > MAX_COORDINATE_M for x in p):
        raise _err(path, list(p), f"each coordinate must be within +-{MAX_COORDINATE_M:g} m of the origin")


def _half_height(sh: Any) -> float:
    return sh.radius_m if sh.kind == "sphere" else sh.c_m


def _semantic_checks(s: Scenario) -> None:
    a = s.aircraft
    _check_coordinates("aircraft.start_position_m", a.start_position_m)
    if a.start_position_m[2] <= 0.0:
        raise _err("aircraft.start_position_m", list(a.start_position_m),
                   "the start must be above the ground (z > 0 m, z up)")
    for k, w in enumerate(s.waypoints):
        _check_coordinates(f"waypoints[{k}]", w)
        if k and tuple(w) == tuple(s.waypoints[k - 1]):
            raise _err(f"waypoints[{k}]", list(w), "repeats the previous waypoint (a zero-length leg)")
    wind = math.sqrt(sum(x * x for x in a.wind_mps))
    if wind > MAX_WIND_FRACTION * a.airspeed_mps:
        raise _err("aircraft.wind_mps", list(a.wind_mps),
                   f"|wind| = {wind:.3g} m/s must be at most {MAX_WIND_FRACTION:g} x aircraft.airspeed_mps "
                   f"= {MAX_WIND_FRACTION * a.airspeed_mps:.3g} m/s (the aircraft must make headway)")
    for i, ob in enumerate(s.obstacles):
        _check_coordinates(f"obstacles[{i}].position_m", ob.position_m)
        for k, q in enumerate(ob.path_m):
            _check_coordinates(f"obstacles[{i}].path_m[{k}]", q)
        v = math.sqrt(sum(x * x for x in ob.velocity_mps))
        if v > 100.0:
            raise _err(f"obstacles[{i}].velocity_mps", list(ob.velocity_mps), "speed must be at most 100 m/s")
        top = ob.position_m[2] + _half_height(ob.shape)
        if top <= 0.0 and ob.motion != "waypoints" and ob.velocity_mps[2] <= 0.0:
            raise _err(f"obstacles[{i}].position_m", list(ob.position_m),
                       f"the obstacle is entirely under the ground (its top at z = {top:.3g} m) and stays there")
    for i, ob in enumerate(s.obstacles):
        sh = ob.shape
        base = f"obstacles[{i}].shape"
        if sh.kind in ("sphere", "cylinder"):
            if sh.radius_m <= 0.0:
                raise _err(f"{base}.radius_m", sh.radius_m, f"a {sh.kind} needs radius_m > 0")
            if sh.kind == "cylinder" and sh.c_m <= 0.0:
                raise _err(f"{base}.c_m", sh.c_m, "a cylinder needs its half-height c_m > 0")
        else:
            for k in ("a_m", "b_m", "c_m"):
                if getattr(sh, k) <= 0.0:
                    raise _err(f"{base}.{k}", getattr(sh, k), f"a {sh.kind} needs {k} > 0")
    for i, ob in enumerate(s.obstacles):
        if ob.motion == "waypoints":
            if not ob.path_m:
                raise _err(f"obstacles[{i}].path_m", [], "waypoint motion needs at least one point after position_m")
            if ob.speed_mps <= 0.0:
                raise _err(f"obstacles[{i}].speed_mps", ob.speed_mps, "waypoint motion needs speed_mps > 0")
            if any(ob.velocity_mps):
                raise _err(f"obstacles[{i}].velocity_mps", list(ob.velocity_mps),
                           "must be zero (or absent) with waypoint motion: the speed is speed_mps")
            pts = [tuple(ob.position_m), *ob.path_m]
            for k in range(1, len(pts)):
                if pts[k] == pts[k - 1]:
                    raise _err(f"obstacles[{i}].path_m[{k - 1}]", list(pts[k]), "repeats the previous point")
        elif ob.path_m or ob.speed_mps or ob.loop:
            raise ScenarioError(f"obstacles[{i}]: path_m, speed_mps and loop need motion = \"waypoints\"")
    z = s.zones
    if not z.collision_margin_m <= z.safety_margin_m <= z.action_margin_m:
        raise ScenarioError(
            f"zones: collision_margin_m = {z.collision_margin_m}, safety_margin_m = "
            f"{z.safety_margin_m}, action_margin_m = {z.action_margin_m}: must satisfy "
            "collision <= safety <= action"
        )
    try:
        from sensors.devices.presets import preset_names
    except ImportError:  # pragma: no cover - sensors package always ships with uavsim
        preset_names = None
    if preset_names is not None:
        known = preset_names()
        for i, sen in enumerate(s.sensors):
            if sen.preset not in known:
                raise _err(f"sensors[{i}].preset", sen.preset, f"must be one of {', '.join(known)}")
    seen_names: set[str] = set()
    for i, o in enumerate(s.obstacles):
        if o.name:
            if o.name in seen_names or "/" in o.name:
                raise _err(f"obstacles[{i}].name", o.name, "must be unique and without '/'")
            seen_names.add(o.name)
    names = [x.name for x in s.sensors]
    for i, n in enumerate(names):
        if names.index(n) != i:
            raise _err(f"sensors[{i}].name", n, "duplicate sensor name")
    # An obstacle that already holds the aircraft at t = 0 is refused.
    from uavsim.encounter.metrics import surface_distance  # local import: metrics imports this module

    p0 = np.asarray(s.aircraft.start_position_m, dtype=float)
    for i, ob in enumerate(s.obstacles):
        d = float(surface_distance(ob.shape, np.asarray(ob.position_m), p0[None, :])[0])
        if d <= z.collision_margin_m:
            raise ScenarioError(
                f"obstacles[{i}].position_m = {list(ob.position_m)}: the aircraft at "
                f"aircraft.start_position_m = {list(s.aircraft.start_position_m)} is inside this "
                f"obstacle's collision zone at t = 0 (distance to its surface {d:.3g} m <= "
                f"zones.collision_margin_m = {z.collision_margin_m:g} m)"
            )


def check_mounts(s: Scenario, site_names: typing.Iterable[str]) -> None:
    """Refuse a sensor whose ``mount`` is not a site of the airframe model."""
    sites = set(site_names)
    for i, sen in enumerate(s.sensors):
        if sen.mount not in sites:
            raise _err(
                f"sensors[{i}].mount", sen.mount,
                f"no such mount site on airframe {s.aircraft.airframe!r} "
                f"(sites: {', '.join(sorted(sites)) or 'none'})",
            )


def airframe_sites(airframe: str) -> list[str]:
    """Site names of ``models/aircraft/<airframe>/<airframe>.xml`` (via MuJoCo)."""
    import mujoco

    from uavsim.flight.airframe import airframe_xml_path

    try:
        path = airframe_xml_path(airframe)
    except (FileNotFoundError, ValueError) as exc:
        raise ScenarioError(f"aircraft.airframe = {airframe!r}: no such airframe model ({exc})") from exc
    model = mujoco.MjModel.from_xml_path(str(path))
    return [model.site(i).name for i in range(model.nsite)]


# --------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------


def scenario_from_dict(data: dict[str, Any], *, check_airframe: bool = True) -> Scenario:
    """Build and validate a Scenario from plain data (a parsed TOML document).

    ``check_airframe`` also loads the airframe model and refuses sensors on
    missing mounts.
    """
    s = _build(Scenario, data, "")
    _semantic_checks(s)
    if check_airframe and s.sensors:
        check_mounts(s, airframe_sites(s.aircraft.airframe))
    return s


def load_scenario(path: str | Path, *, check_airframe: bool = True) -> Scenario:
    """Read a scenario TOML file; errors name the file and the key path."""
    p = Path(path)
    if p.is_dir():
        raise ScenarioError(f"scenario {p}: is a folder; give a scenario TOML file")
    if not p.is_file():
        raise ScenarioError(f"scenario {p}: no such file")
    size = p.stat().st_size
    if size > MAX_SCENARIO_BYTES:
        raise ScenarioError(f"scenario {p}: {size / 1e6:.1f} MB: at most {MAX_SCENARIO_BYTES / 1e6:g} MB "
                            f"(a scenario holds at most {MAX_OBSTACLES} obstacles)")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"scenario {p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: not valid TOML ({exc})") from exc
    except RecursionError:
        raise ScenarioError(f"scenario {p}: nested too deeply to be a scenario") from None
    try:
        return scenario_from_dict(data, check_airframe=check_airframe)
    except ScenarioError as exc:
        raise ScenarioError(f"{p}: {exc}") from None


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """Plain-data form (lists, no None) that ``scenario_from_dict`` reads back."""

    def conv(x: Any) -> Any:
        if dataclasses.is_dataclass(x):
            return {f.name: conv(getattr(x, f.name)) for f in dataclasses.fields(x)
                    if getattr(x, f.name) is not None}
        if isinstance(x, tuple):
            return [conv(v) for v in x]
        return x

    return conv(s)


_PATH_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def _parse_path(path: str) -> list[str | int]:
    parts: list[str | int] = []
    for chunk in path.split("."):
        pos = 0
        for m in _PATH_TOKEN.finditer(chunk):
            if m.start() != pos:
                raise ScenarioError(f"{path}: not a scenario field path (e.g. obstacles[0].shape.a_m)")
            parts.append(m.group(1) if m.group(1) else int(m.group(2)))
            pos = m.end()
        if pos != len(chunk) or not chunk:
            raise ScenarioError(f"{path}: not a scenario field path (e.g. obstacles[0].shape.a_m)")
    return parts


def set_path(data: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """Return a deep copy of plain scenario data with the dotted ``path`` set.

    ``path`` looks like ``aircraft.airspeed_mps`` or ``sensors[1].azimuth_deg``.
    The result is plain data: pass it to ``scenario_from_dict`` to validate.
    """
    out = copy.deepcopy(data)
    parts = _parse_path(path)
    node: Any = out
    for i, key in enumerate(parts[:-1]):
        nxt = parts[i + 1]
        if isinstance(key, int):
            if not isinstance(node, list) or key >= len(node):
                raise ScenarioError(f"{path}: index [{key}] out of range")
            node = node[key]
        else:
            if not isinstance(node, dict):
                raise ScenarioError(f"{path}: {key} is not inside a table")
            node = node.setdefault(key, [] if isinstance(nxt, int) else {})
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise ScenarioError(f"{path}: index [{last}] out of range")
        node[last] = value
    else:
        if not isinstance(node, dict):
            raise ScenarioError(f"{path}: {last} is not inside a table")
        node[last] = value
    return out


def with_value(s: Scenario, path: str, value: Any, *, check_airframe: bool = False) -> Scenario:
    """A copy of ``s`` with one dotted field path changed and re-validated."""
    return scenario_from_dict(set_path(scenario_to_dict(s), path, value), check_airframe=check_airframe)


def canonical_json(data: Any) -> str:
    """Stable JSON text of plain data (sorted keys, repr floats)."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def config_hash(data: dict[str, Any]) -> str:
    """SHA-256 (hex, 16 chars) of the canonical JSON of a resolved scenario."""
    return hashlib.sha256(canonical_json(data).encode()).hexdigest()[:16]


def seed_sequence_for(data: dict[str, Any]) -> np.random.SeedSequence:
    """SeedSequence of one run: entropy = its ``seed``, spawn key = two 32-bit words of its config hash.

    Depends on nothing but the run's full config (seed included), so a run
    draws the same numbers alone, in a sweep, serially or on any worker.
    """
    digest = config_hash(data)
    words = tuple(int(digest[i:i + 8], 16) for i in range(0, 16, 8))
    return np.random.SeedSequence(entropy=int(data.get("seed", 0)), spawn_key=words)


def seed_sequence(s: Scenario) -> np.random.SeedSequence:
    """The scenario's SeedSequence (``seed_sequence_for`` of its resolved data); spawn it per component."""
    return seed_sequence_for(scenario_to_dict(s))


def initial_course_rad(s: Scenario) -> float:
    """Start course: ``aircraft.start_course_deg`` or towards waypoint 1 (clockwise from north)."""
    if s.aircraft.start_course_deg is not None:
        return math.radians(s.aircraft.start_course_deg)
    p0 = np.asarray(s.aircraft.start_position_m)
    for w in s.waypoints:
        d = np.asarray(w) - p0
        if math.hypot(d[0], d[1]) > 1e-6:
            return math.atan2(d[0], d[1])
    return 0.0


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ScenarioError(f"dump_toml: {v!r} cannot be written")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ScenarioError(f"dump_toml: value {v!r} of type {type(v).__name__} cannot be written")


def dump_toml(data: dict[str, Any]) -> str:
    """TOML text of plain scenario data (tables and arrays of tables; tomllib reads it back)."""
    lines: list[str] = []

    def is_table_array(v: Any) -> bool:
        return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, dict) for x in v)

    def emit(table: dict[str, Any], prefix: str) -> None:
        scalars = [(k, v) for k, v in table.items() if not isinstance(v, dict) and not is_table_array(v)]
        for k, v in scalars:
            lines.append(f"{k} = {_toml_value(v)}")
        for k, v in table.items():
            name = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                lines.append("")
                lines.append(f"[{name}]")
                emit(v, name)
            elif is_table_array(v):
                for item in v:
                    lines.append("")
                    lines.append(f"[[{name}]]")
                    emit(item, name)

    emit(data, "")
    return "\n".join(lines).strip() + "\n"
