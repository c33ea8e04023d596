"""The scenario schema (pydantic v2): every key of a scenario file, its type, unit (in its name), default
and allowed range, declared once; validated whenever a config is built (from TOML, from a dict, or
directly in Python), with errors that name the key's full path::

    obstacles[2].shape.a_m = 'big': expected a number

``scenario_json_schema()`` is the JSON Schema of the format (``uavsim schema``), for editors that
complete and check TOML files. Reading, writing and editing scenario data is ``uavsim.encounter.scenario``.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from pydantic import Field, create_model, field_validator, model_validator

from planners.avoider import AvoiderConfig
from planners.guidance import GuidanceConfig
from planners.potential_field import FieldConfig
from planners.predictive import PredictiveConfig
from planners.velocity_obstacle import VelocityObstacleConfig
from planners.waypoints import GlobalPath
from planners.zones import ZonePolicy
from uavsim.checks import field_bound
from uavsim.encounter.schema_checks import semantic_checks
from uavsim.encounter.schema_fields import (  # noqa: F401 (part of this module's API)
    MAX_COORDINATE_M,
    MAX_DURATION_S,
    MAX_OBSTACLES,
    MAX_SCENARIO_BYTES,
    MAX_WIND_FRACTION,
    Bool,
    F,
    Int,
    Num,
    ScenarioError,
    Str,
    Table,
    Vec3,
    _err,
    _Model,
)
from uavsim.encounter.wind_schema import WindConfig
from uavsim.flight.command import BANK_MAX_DEG_BOUND
from uavsim.world.obstacles import Linear, Static, Waypoints

SHAPE_KINDS = ("sphere", "ellipsoid", "superellipsoid", "box", "cylinder")
MOTION_KINDS = ("constant_velocity", "waypoints")


class ShapeConfig(_Model):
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

    kind: Literal[SHAPE_KINDS] = F("sphere")
    radius_m: Num = F(0.0, lo=0.0, hi=1000.0)
    a_m: Num = F(0.0, lo=0.0, hi=1000.0)
    b_m: Num = F(0.0, lo=0.0, hi=1000.0)
    c_m: Num = F(0.0, lo=0.0, hi=1000.0)
    p: Num = F(1.0, lo=1.0, hi=20.0)  # beyond ~20 a superellipsoid is a box to the mm: use kind = "box"
    yaw_deg: Num = F(0.0)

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


class ObstacleConfig(_Model):
    """One obstacle: its true shape and its motion from ``position_m`` at t = 0.

    ``motion = "constant_velocity"``: p(t) = position_m + velocity_mps t
    (static when the velocity is zero). ``motion = "waypoints"``: from
    position_m through ``path_m`` at ``speed_mps`` (uavsim.world.obstacles.Waypoints),
    stopping at the last point or, with ``loop``, starting again.
    """

    position_m: Vec3 = F()
    name: Str = F("")
    shape: ShapeConfig = Field(default_factory=ShapeConfig)
    velocity_mps: Vec3 = F((0.0, 0.0, 0.0))
    motion: Literal[MOTION_KINDS] = F("constant_velocity")
    path_m: tuple[Vec3, ...] = F(())
    speed_mps: Num = F(0.0, lo=0.0, hi=100.0)
    loop: Bool = F(False)
    rcs_m2: Num | None = F(None, lo=0.0, hi=1e6, lo_open=True)  # radar cross-section; None: projected area
    reflectivity: Num | None = F(None, lo=0.0, hi=1.0, lo_open=True)  # laser; None: the sensor model's

    def motion_model(self) -> Any:
        """The ``uavsim.world.obstacles`` motion (Static, Linear or Waypoints) of this obstacle."""

        if self.motion == "waypoints":
            return Waypoints((tuple(self.position_m), *self.path_m), self.speed_mps, 0.0, self.loop)
        if any(self.velocity_mps):
            return Linear(tuple(self.position_m), tuple(self.velocity_mps))
        return Static(tuple(self.position_m))

    def centers_at(self, t_s: np.ndarray) -> np.ndarray:
        """True centre (n, 3) at times t_s [s]."""
        return np.asarray(self.motion_model().position_at(np.asarray(t_s, dtype=float)), dtype=float)


class AircraftConfig(_Model):
    """Airframe and its start state. Course clockwise from north (+y)."""

    airframe: Str = F("aerosonde4")
    airspeed_mps: Num = F(15.0, lo=0.0, lo_open=True)
    bank_max_deg: Num = F(45.0, lo=0.0, hi=BANK_MAX_DEG_BOUND, lo_open=True, hi_open=True)
    roll_rate_limit_dps: Num = F(60.0, lo=0.0, hi=360.0, lo_open=True)
    wind_mps: Vec3 = F((0.0, 0.0, 0.0))
    start_position_m: Vec3 = F((0.0, 0.0, 100.0))
    start_course_deg: Num | None = F(None)  # default: towards the first waypoint after the start


class ZonesConfig(_Model):
    """Margins around the TRUE shape (see module docstring) [m]."""

    collision_margin_m: Num = F(1.9, lo=0.0)  # aerosonde4 half span 1.88 m
    safety_margin_m: Num = F(5.0, lo=0.0)
    action_margin_m: Num = F(20.0, lo=0.0)


PD_MODELS = ("swerling1", "steady", "constant", "perfect")


class ImperfectConfig(_Model):
    """A sensor's detection model (``sensors.devices.detection_model``): probability of detection,
    false alarms, latency, dropouts. Every key left out takes the preset's documented default
    (``sensors.devices.presets.imperfect_defaults``); ``enabled = false`` is the off switch (the
    thesis's perfect sensor, bit for bit, whatever else the table says).
    """

    enabled: Bool = F(True)
    pd_model: Literal[PD_MODELS] | None = F(None)
    probability_of_false_alarm: Num | None = F(None, lo=0.0, hi=1.0, lo_open=True, hi_open=True)
    reference_range_m: Num | None = F(None, lo=0.0, hi=1e5, lo_open=True)
    reference_snr_db: Num | None = F(None, lo=-50.0, hi=100.0)
    reference_rcs_m2: Num | None = F(None, lo=0.0, hi=1e6, lo_open=True)
    reference_reflectivity: Num | None = F(None, lo=0.0, hi=1.0, lo_open=True)
    target_reflectivity: Num | None = F(None, lo=0.0, hi=1.0, lo_open=True)
    probability_of_detection: Num | None = F(None, lo=0.0, hi=1.0, lo_open=True)
    false_alarms_per_scan: Num | None = F(None, lo=0.0, hi=1000.0)
    clutter_range_rate_max_mps: Num | None = F(None, lo=0.0, hi=1000.0)
    latency_s: Num | None = F(None, lo=0.0, hi=10.0)
    dropout_rate_per_s: Num | None = F(None, lo=0.0, hi=1000.0)
    dropout_mean_duration_s: Num | None = F(None, lo=0.0, hi=3600.0, lo_open=True)

    def overrides(self) -> dict[str, Any]:
        """The keys given (not None), as ``imperfect_defaults`` overrides (pd_model as its name)."""
        return {k: v for k, v in self.model_dump().items() if v is not None and k != "enabled"}


class SensorConfig(_Model):
    """One sensor: a device preset on a named airframe site, pointed by az/el.

    ``azimuth_deg`` is positive to the left of the nose (about body +z, as
    sensors.detection's SPHERICAL frame), ``elevation_deg`` positive up.
    ``rate_hz`` = 0 keeps the preset's rate; ``max_range_m`` = 0 and
    ``fov_h_deg`` = 0 keep the preset's range and horizontal field of view
    (the range and FOV studies of thesis 7.4-7.5 vary them). ``imperfect`` (a
    ``[sensors.imperfect]`` table; absent: the perfect sensor) turns on its detection model.
    """

    name: Str = F()
    preset: Str = F()
    mount: Str = F()
    azimuth_deg: Num = F(0.0, lo=-180.0, hi=180.0)
    elevation_deg: Num = F(0.0, lo=-90.0, hi=90.0)
    rate_hz: Num = F(0.0, lo=0.0, hi=20000.0)  # a lidar fires ray by ray: 100 per physics step at most
    noise: Bool = F(True)
    max_range_m: Num = F(0.0, lo=0.0, hi=10000.0)
    fov_h_deg: Num = F(0.0, lo=0.0, hi=360.0)
    imperfect: ImperfectConfig | None = F(None)


TRACKERS = ("los_ekf", "decorrelated", "unbiased", "mo1998", "duan2004", "standard", "ekf", "mucm")  # mucm: deprecated
FUSIONS = ("central", "weighted", "parzen", "covariance_weighted")
CONFIRMATIONS = ("updates", "score")


class TrackingConfig(_Model):
    """Tracker and fusion choice (``sensors.tracking.manager.TrackManager``).

    ``tracker`` is the per-track filter for range sensors: ``los_ekf`` (the
    default and the project's recommended radar filter: the line-of-sight
    EKF of sensors.tracking.los_ekf, gated with the decorrelated converted
    measurement), a converted-measurement KF (``decorrelated``, ``unbiased``
    = thesis eqs 4.31-4.39, ``mo1998`` = Mo et al. 1998's covariance,
    ``duan2004`` = Duan, Han & Li 2004's conditional mean and covariance,
    ``standard`` = thesis eqs 4.21-4.30; ``mucm`` is a deprecated alias of
    ``mo1998``, its old, misattributed name) or the spherical ``ekf``. ``fusion = "central"``: every sensor's detections go
    straight to one track manager (measurement-level fusion). ``weighted``
    (thesis eqs 5.1-5.5), ``parzen`` (eqs 5.6-5.7), ``covariance_weighted``:
    every ``fusion_window_s`` the detections of the window are grouped by
    world point (within ``fusion_radius_m``); in a group seen by two or more
    sensors the sensors' detections are paired newest first (each used once)
    and each set becomes one fused WORLD detection (sensors.fusion); the
    rest pass unchanged.

    ``confirmation = "updates"`` (the default): a track is reported after ``confirm_updates``
    updates (and a tentative one is dropped 0.5 s after its last). ``"score"``: the
    sequential probability ratio test of sensors.tracking.score on each track's
    log-likelihood ratio, with the radar's probability of detection
    ``score_p_detection``, ``score_false_alarms_per_scan`` false alarms per scan
    spread over the first radar's field of view, and the test's error
    probabilities ``score_p_false_track`` (a false track confirmed) and
    ``score_p_track_loss`` (a true tentative track deleted); defaults 0.9, 1.0, 1e-6
    and 0.01 (sensors.tracking.score.TrackScore's); ``confirm_updates`` is then unused.
    """

    tracker: Literal[TRACKERS] = F("los_ekf")
    fusion: Literal[FUSIONS] = F("central")
    gate_probability: Num = F(0.9999, lo=0.0, hi=1.0, lo_open=True)
    confirm_updates: Int = F(3, lo=1)
    max_coast_s: Num = F(5.0, lo=0.0, lo_open=True)
    process_noise_psd: Num = F(1.0, lo=0.0)
    initial_velocity_sigma_mps: Num = F(20.0, lo=0.0, lo_open=True)
    fusion_window_s: Num = F(0.02, lo=0.0, lo_open=True)
    fusion_radius_m: Num = F(5.0, lo=0.0, lo_open=True)
    # Unset (None) = the default named in the docstring; None keeps these out of the scenario's
    # data, so its config hash and seeds (and every shipped result) are those from before they existed.
    confirmation: Literal[CONFIRMATIONS] | None = F(None)
    score_p_detection: Num | None = F(None, lo=0.0, hi=1.0, lo_open=True, hi_open=True)
    score_false_alarms_per_scan: Num | None = F(None, lo=0.0, hi=1e4, lo_open=True)
    score_p_false_track: Num | None = F(None, lo=0.0, hi=1.0, lo_open=True, hi_open=True)
    score_p_track_loss: Num | None = F(None, lo=0.0, hi=1.0, lo_open=True, hi_open=True)


FITTERS = ("points", "rays")
EXPONENT_FAMILIES = ("select", "p=q")


class ShapeFittingConfig(_Model):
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

    ``fitter``: what is fitted. ``"points"`` (the thesis's, and the default
    until 0.4): the range returns of every range sensor as points
    (``sensors.shapes.fitting.fit_superellipsoid``). ``"rays"`` (the default):
    the rays of the beam sensors (lasers, lidars) as cast, hits
    and misses, with the safe fitter (``sensors.shapes.safe_fit.fit_rays``:
    a shape that holds the obstacle, each hidden semi-axis grown up to the
    free space the rays crossed or ``max_semi_axis_m``, the prior size limit
    of the obstacle class; ``uavsim.encounter.ray_fitting``); a track the
    rays give no fit (e.g. one only a radar sees: its returns are not rays
    with a known beam) keeps the point fit of its returns.

    Size prior per obstacle class (``"rays"`` only): a track whose speed is
    at most ``stationary_speed_mps`` is a structure (building, tower, mast:
    ``max_semi_axis_stationary_m``, default 60 m, half the 120 m height
    ceiling of small-UAS operations, so a structure reaching through the
    whole flight band is held), a faster one an aircraft
    (``max_semi_axis_m``, default 5 m: a 10 m span).

    ``exponent_family`` (``"rays"`` only): ``"select"`` (the default) lets
    each cold fit take eq. 4.40's q apart from p where the BIC says the data
    pay for it, ``"p=q"`` keeps the horizontally symmetric family
    (``sensors.shapes.safe_fit``, step 1b).
    """

    enabled: Bool = F(True)
    rate_hz: Num = F(0.5, lo=0.0, hi=200.0, lo_open=True)
    min_new_fraction: Num = F(0.2, lo=0.0)
    min_points: Int = F(20, lo=3)  # about twice a superellipsoid's parameter count (centre, axes, exponents, yaw)
    max_points: Int = F(300, lo=10)
    max_nfev: Int = F(30, lo=1)
    association_radius_m: Num = F(10.0, lo=0.0, lo_open=True)
    prior_radius_m: Num = F(2.0, lo=0.0)
    max_fit_radius_m: Num = F(200.0, lo=0.0, lo_open=True)  # fits with a larger bounding radius are ignored
    max_range_m: Num = F(80.0, lo=0.0, lo_open=True)  # tracks farther from the aircraft are not fitted
    fitter: Literal[FITTERS] = F("rays", added="0.3", was="points")   # the default was "points" until issue 19
    max_semi_axis_m: Num = F(5.0, lo=0.0, hi=500.0, lo_open=True, added="0.3")  # "rays" only: size prior
    max_semi_axis_stationary_m: Num = F(60.0, lo=0.0, hi=500.0, lo_open=True, added="0.3")  # of a stationary track
    stationary_speed_mps: Num = F(2.0, lo=0.0, hi=100.0, added="0.3")  # a track this slow is a structure
    # "rays" only: a cold fit's exponent family, p = q or q apart chosen by BIC (SafetyConfig.exponent_family)
    exponent_family: Literal[EXPONENT_FAMILIES] = F("select", added="0.3")


PLANNER_KINDS = ("potential_field", "predictive", "velocity_obstacle", "none")

# The [planner] table's keys (flat, as the shipped files have them), each a field of one of the
# planners' configs: its default and its bound are that config's own (``uavsim.checks.bounded``),
# declared once there. ``components`` builds the configs from the same table.
PLANNER_TABLE: dict[type, tuple[str, ...]] = {
    FieldConfig: ("alpha_pf", "s_max_s_per_m", "theta_cut_deg", "path_capture_time_s", "hysteresis_frac"),
    GuidanceConfig: ("course_gain_per_s", "max_climb_rate_mps", "max_descent_rate_mps"),
    AvoiderConfig: ("head_on_half_angle_deg", "climb_threshold_mps"),
    ZonePolicy: ("own_radius_m", "reaction_time_s", "min_margin_m", "lead_factor", "detection_radius_m"),
    GlobalPath: ("acceptance_radius_m",),
    PredictiveConfig: ("horizon_s", "sigma_k", "engage_margin_s", "clearance_target_m"),
    VelocityObstacleConfig: ("window_s", "time_horizon_s", "sigma_k"),
}


_ADDED_IN = {PredictiveConfig: "0.2", VelocityObstacleConfig: "0.2"}   # keys new to the format (schema_added)


def _planner_field(cls: type, name: str) -> tuple[Any, Any]:
    default, b = field_bound(cls, name)
    return Num, F(default, lo=b.lo, hi=b.hi, lo_open=b.lo_open, hi_open=b.hi_open,
                  doc=f"planners {cls.__name__}.{name}", added=_ADDED_IN.get(cls))


class _PlannerBase(_Model):
    kind: Literal[PLANNER_KINDS] = F("potential_field")
    rate_hz: Num = F(20.0, lo=0.0, hi=200.0, lo_open=True)


PlannerConfig = create_model(
    "PlannerConfig", __base__=_PlannerBase, __module__=__name__,
    __doc__="""Avoidance parameters (thesis 6.3; eqs 6.3-6.6, pseudo-code 2).

    ``kind`` potential_field -> PotentialFieldAvoider (the thesis's), predictive -> PredictiveAvoider,
    velocity_obstacle -> VelocityObstacleAvoider, none -> StraightToGoalAvoider (no avoidance),
    planned at ``rate_hz``; every other key is a field of one of the planners' configs
    (``PLANNER_TABLE``), with that config's default and bound. The bank and roll-rate limits are
    the aircraft's (``aircraft.bank_max_deg``, ``aircraft.roll_rate_limit_dps``).
    """,
    **{name: _planner_field(cls, name) for cls, names in PLANNER_TABLE.items() for name in names},
)


PERCEPTION_MODES = ("sensors", "oracle", "oracle_detected")


class PerceptionConfig(_Model):
    """What the planner knows of the obstacles (``uavsim.encounter.perception``).

    ``sensors``: the confirmed tracks and their shape fits (the default); ``oracle``: every true
    obstacle (position, velocity, bounding radius of its true shape) within ``range_m`` of the
    aircraft; ``oracle_detected``: the same truth, for each obstacle from the time a sensor first
    detected it (and within ``range_m``). The sensors and the tracker run in every mode; only what
    the planner is given changes.
    """

    mode: Literal[PERCEPTION_MODES] = F("sensors")
    range_m: Num = F(120.0, lo=0.0, lo_open=True)


class SimulationConfig(_Model):
    """Steps and rates of the flight core (uavsim.flight.flight_scenario.FlightScenario).

    ``log_rate_hz`` >= 50 Hz so the metrics' fitness instants (20 ms) are
    resolved by the log.
    """

    physics_dt_s: Num = F(0.005, lo=0.0001, hi=0.02)
    control_rate_hz: Num = F(50.0, lo=0.0, hi=1000.0, lo_open=True)
    log_rate_hz: Num = F(50.0, lo=50.0, hi=1000.0)


class Scenario(_Model):
    """A closed-loop encounter, as read from a TOML file."""

    name: Str = F()
    seed: Int = F(lo=0)
    duration_s: Num = F(lo=0.0, hi=MAX_DURATION_S, lo_open=True)
    waypoints: tuple[Vec3, ...] = F(min_items=2, max_items=1000)
    aircraft: AircraftConfig = Field(default_factory=AircraftConfig)
    zones: ZonesConfig = Field(default_factory=ZonesConfig)
    sensors: tuple[SensorConfig, ...] = F((), max_items=32)
    tracking: TrackingConfig = Field(default_factory=TrackingConfig)
    shape_fitting: ShapeFittingConfig = Field(default_factory=ShapeFittingConfig)
    planner: PlannerConfig = Field(default_factory=PlannerConfig)
    perception: PerceptionConfig = Table(PerceptionConfig, added="0.2")
    obstacles: tuple[ObstacleConfig, ...] = F((), max_items=MAX_OBSTACLES)
    simulation: SimulationConfig = Field(default_factory=SimulationConfig)
    wind: WindConfig | None = F(None, doc="moving air: Dryden turbulence, 1-cosine gusts, wind shear "
                                          "(uavsim.encounter.wind_schema); all off = no table")
    description: Str = F("")
    seed_stream: Str = F("", added="0.3",
                         doc="common random numbers: runs with the same seed and the same non-empty seed_stream "
                             "draw the same numbers in each component, whatever else differs (the sensor "
                             "designs of one encounter); empty: the stream is the run's full config")

    @field_validator("wind")
    @classmethod
    def _wind_off_is_none(cls, w: WindConfig | None) -> WindConfig | None:
        return None if w is not None and w == WindConfig() else w


    @model_validator(mode="after")
    def _cross_checks(self) -> "Scenario":
        semantic_checks(self)
        return self


def scenario_json_schema() -> dict[str, Any]:
    """The JSON Schema of a scenario file (draft 2020-12)."""
    doc = Scenario.model_json_schema()
    doc["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    doc["title"] = "uavsim scenario"
    return doc
