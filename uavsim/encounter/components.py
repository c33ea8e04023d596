"""The pieces a scenario is built from: obstacle truths, sensor models, tracker filters, the avoider, the
zone policy, the flight core's scenario, and the stage timer that profiles them."""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable

import numpy as np

from planners.avoider import AvoiderConfig, PotentialFieldAvoider, StraightToGoalAvoider
from planners.coverage import Coverage, Sector
from planners.guidance import GuidanceConfig
from planners.limits import ManoeuvreLimits
from planners.potential_field import FieldConfig
from planners.predictive import PredictiveAvoider, PredictiveConfig
from planners.velocity_obstacle import VelocityObstacleAvoider, VelocityObstacleConfig
from planners.waypoints import GlobalPath
from planners.zones import ZonePolicy
from sensors.detection import Detection, Frame
from sensors.devices.imperfect import TargetProperties, make_imperfect
from sensors.devices.mount import Mount
from sensors.devices.presets import imperfect_model, make_sensor, preset
from sensors.devices.radar import RadarConfig
from sensors.shapes.fitting import warm_up as warm_fitting
from sensors.tracking.converted import Conversion, ConvertedMeasurementFilter
from sensors.tracking.ekf import SphericalEKF
from sensors.tracking.kalman import CVKalmanFilter
from sensors.tracking.kernels import warm_up as warm_tracking
from sensors.tracking.manager import TrackManager
from sensors.tracking.score import TrackScore
from uavsim.encounter.scenario import (
    Scenario,
    ScenarioError,
    initial_course_rad,
)
from uavsim.encounter.schema import PLANNER_TABLE
from uavsim.encounter.wind_schema import moving_air
from uavsim.flight.autopilot import AutopilotConfig
from uavsim.flight.flight_scenario import FlightScenario
from uavsim.flight.runner import Runner
from uavsim.world.assembly import World
from uavsim.world.obstacles import Obstacle, Shape


class StageTimer:
    """perf_counter accumulators per stage name: seconds and calls."""

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = enabled
        self.seconds: dict[str, float] = {}
        self.calls: dict[str, int] = {}

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        """``fn`` timed under ``name``; ``fn`` itself when the timer is disabled."""
        if not self.enabled:
            return fn
        self.seconds.setdefault(name, 0.0)
        self.calls.setdefault(name, 0)
        pc = time.perf_counter
        secs, calls = self.seconds, self.calls

        def timed(*a: Any, **k: Any) -> Any:
            t0 = pc()
            try:
                return fn(*a, **k)
            finally:
                secs[name] += pc() - t0
                calls[name] += 1

        return timed

    def add(self, name: str, seconds: float, calls: int = 1) -> None:
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds
        self.calls[name] = self.calls.get(name, 0) + calls


_SHAPES = {"sphere": Shape.SPHERE, "ellipsoid": Shape.ELLIPSOID, "superellipsoid": Shape.SUPERELLIPSOID,
           "box": Shape.BOX, "cylinder": Shape.CYLINDER}


def obstacle_truths(s: Scenario) -> tuple[Obstacle, ...]:
    """The scenario's obstacles as ``uavsim.world.obstacles.Obstacle`` truths."""
    out = []
    for i, o in enumerate(s.obstacles):
        sh = o.shape
        kind = _SHAPES[sh.kind]
        if sh.kind == "sphere":
            size: tuple[float, ...] = (sh.radius_m,)
        elif sh.kind == "cylinder":
            size = (sh.radius_m, sh.c_m)
        else:
            size = (sh.a_m, sh.b_m, sh.c_m)
        out.append(Obstacle(name=o.name or f"obstacle_{i}", shape=kind, size_m=size, motion=o.motion_model(),
                            exponents=(sh.p, sh.p, sh.p) if sh.kind == "superellipsoid" else (1.0, 1.0, 1.0),
                            yaw_rad=math.radians(sh.yaw_deg)))
    return tuple(out)


def sensor_models(s: Scenario, rngs: list[np.random.Generator]) -> list[Any]:
    """One sensors.devices model per scenario sensor (preset + mount + overrides); a sensor with an
    enabled ``imperfect`` table is wrapped in its detection model (``sensors.devices.imperfect``,
    seeded from its own Generator's SeedSequence: ``detection_seed``); without one, or with
    ``enabled = false``, it is the bare device, as before the model existed."""
    models = []
    targets = None
    for cfg, rng in zip(s.sensors, rngs):
        over: dict[str, Any] = {"noise": cfg.noise, "mount": Mount(cfg.mount, cfg.azimuth_deg, cfg.elevation_deg)}
        if cfg.rate_hz > 0:
            over["rate_hz"] = cfg.rate_hz
        if cfg.max_range_m > 0:
            over["max_range_m"] = cfg.max_range_m
        if cfg.fov_h_deg > 0:
            over["fov_h_deg"] = cfg.fov_h_deg
        # preset(name, **overrides) cannot take the override ``name`` (its own
        # first parameter), so the sensor id is set with dataclasses.replace.
        dev = dataclasses.replace(preset(cfg.preset, **over), name=cfg.name)
        imp = cfg.imperfect
        if imp is None or not imp.enabled:
            models.append(make_sensor(dev, rng))
            continue
        if targets is None:
            targets = TargetProperties(tuple(o.rcs_m2 for o in s.obstacles),
                                       tuple(o.reflectivity for o in s.obstacles))
        models.append(make_imperfect(dev, imperfect_model(cfg.preset, imp.overrides()), rng, targets=targets))
    return models


MIN_SCORE_CLUTTER_PER_SCAN = 0.01
MAX_SCORE_P_DETECTION = 0.999  # TrackScore needs P_D < 1


def tracker_for(s: Scenario, sensors: list[Any] = ()) -> TrackManager:
    """The scenario's track manager (``[tracking]``), as the closed loop builds it.

    With ``confirmation = "score"`` each radar among ``sensors`` (the sensor models, each with a
    ``config``) gets a sequential probability ratio test with the clutter spread over its own field of
    view; the score keys left unset come from its detection model when it has one
    (``[sensors.imperfect]``): P_D of its reference target at its reference range (0.9 for the
    presets) and its false alarms per scan, floored at ``MIN_SCORE_CLUTTER_PER_SCAN`` (the test needs a
    clutter density; the floor only makes confirmation more cautious); else TrackScore's defaults. The
    other sensors' detections (lasers, lidars, ultrasonic, camera, ADS-B) confirm by update count
    (``confirm_updates``): the score is a point-target likelihood, and a scanning beam's returns walk
    over an extended obstacle from one sweep to the next (metres apart against a centimetre-level
    range noise), which drove a lidar's scores down and left its tracks unconfirmed until late.
    """
    tc = s.tracking
    score, per_sensor = None, {}
    if tc.confirmation == "score":
        given = {k: getattr(tc, f"score_{k}") for k in ("p_detection", "false_alarms_per_scan", "p_false_track",
                                                          "p_track_loss")}
        given = {k: float(v) for k, v in given.items() if v is not None}
        radars = [m for m in sensors if isinstance(m.config, RadarConfig)]
        scores = [TrackScore(**{**_model_score_keys(m), **given}, max_range_m=float(m.config.max_range_m),
                             fov_h_deg=float(m.config.fov_h_deg), fov_v_deg=float(m.config.fov_v_deg))
                  for m in radars]
        score = scores[0] if scores else TrackScore(**given)
        per_sensor = {m.config.name: sc for m, sc in zip(radars[1:], scores[1:])}
        per_sensor.update({m.config.name: None for m in sensors if not isinstance(m.config, RadarConfig)})
    return TrackManager(filter_factory(s), gate_probability=tc.gate_probability,
                        confirm_updates=tc.confirm_updates, max_coast_s=tc.max_coast_s, score=score,
                        sensor_scores=per_sensor or None)


def _model_score_keys(sensor: Any) -> dict[str, float]:
    """P_D (of the model's reference target at its reference range) and clutter per scan of a radar's
    detection model, for TrackScore; {} without an enabled model."""
    model = getattr(sensor, "model", None)
    if model is None or not model.enabled:
        return {}
    return {"p_detection": min(float(model.pd(model.reference_range_m, model.reference_rcs_m2)),
                               MAX_SCORE_P_DETECTION),
            "false_alarms_per_scan": max(float(model.false_alarms_per_scan), MIN_SCORE_CLUTTER_PER_SCAN)}


def filter_factory(s: Scenario) -> Callable[[Detection], Any]:
    """Per-track filter for each detection frame, from ``tracking.tracker``."""
    tc = s.tracking
    q, v0 = tc.process_noise_psd, tc.initial_velocity_sigma_mps

    def make(det: Detection) -> Any:
        if det.frame is Frame.SPHERICAL:
            if tc.tracker == "ekf":
                return SphericalEKF(q, v0)
            return ConvertedMeasurementFilter(Conversion(tc.tracker), q, v0)  # los_ekf: Conversion.LOS_EKF
        if det.frame in (Frame.WORLD, Frame.WORLD_STATE):
            return CVKalmanFilter(q, v0)
        return None

    if tc.tracker != "ekf" and Conversion(tc.tracker) is Conversion.LOS_EKF:
        make.spherical_los = (float(q), float(v0))   # what it builds for a SPHERICAL detection (TrackManager's arrays)
    return make


def planner_values(s: Scenario, cls: type) -> dict[str, Any]:
    """The [planner] table's values of the fields of planners config ``cls`` (schema.PLANNER_TABLE)."""
    return {name: getattr(s.planner, name) for name in PLANNER_TABLE[cls]}


def manoeuvre_limits(s: Scenario) -> ManoeuvreLimits:
    """The limits the autopilot flies (bank, roll rate, climb rate), as the Runner builds its autopilot."""
    return ManoeuvreLimits.from_autopilot(AutopilotConfig.from_degrees(s.aircraft.bank_max_deg,
                                                                       s.aircraft.roll_rate_limit_dps))


def sensor_coverage(s: Scenario, sensors: list[Any] | None) -> Coverage:
    """What the sensors can see, one Sector per sensor (mount yaw/pitch, the device's FOV and range);
    all around with oracle perception."""
    if s.perception.mode == "oracle" or sensors is None:
        return Coverage.everywhere()
    sectors = []
    for cfg, dev in zip(s.sensors, sensors):
        c = dev.config
        fov_h, fov_v = getattr(c, "fov_h_deg", None), getattr(c, "fov_v_deg", None)
        rng = getattr(c, "max_range_m", None)
        if fov_h is None or fov_v is None or rng is None:
            continue   # no field of view (ADS-B): it covers nothing the planner could avoid by looking
        sectors.append(Sector(cfg.azimuth_deg, cfg.elevation_deg, float(fov_h), float(fov_v), float(rng)))
    return Coverage(tuple(sectors))


def avoider_for(s: Scenario, sensors: list[Any] | None = None) -> Any:
    """The ``[planner] kind`` avoider on the scenario's route, with the planners' configs from the [planner]
    table (schema.PLANNER_TABLE) and the autopilot's limits; ``sensors`` (the device models) give the
    predictive avoider its coverage."""
    p, v = s.planner, s.aircraft.airspeed_mps
    path = GlobalPath(np.asarray(s.waypoints, dtype=float), **planner_values(s, GlobalPath))
    follow = {"alpha_pf": p.alpha_pf, "path_capture_time_s": p.path_capture_time_s,
              "course_gain_per_s": p.course_gain_per_s}
    if p.kind == "predictive":
        return PredictiveAvoider(path, PredictiveConfig(
            airspeed_mps=v, limits=manoeuvre_limits(s), planning_period_s=1.0 / p.rate_hz,
            coverage=sensor_coverage(s, sensors), head_on_half_angle_deg=p.head_on_half_angle_deg, **follow,
            **planner_values(s, PredictiveConfig)))
    if p.kind == "velocity_obstacle":
        return VelocityObstacleAvoider(path, VelocityObstacleConfig(
            airspeed_mps=v, limits=manoeuvre_limits(s), **follow, **planner_values(s, VelocityObstacleConfig)))
    cfg = AvoiderConfig(
        airspeed_mps=v,
        field=FieldConfig(**planner_values(s, FieldConfig)),
        guidance=GuidanceConfig(bank_max_deg=s.aircraft.bank_max_deg, **planner_values(s, GuidanceConfig)),
        **planner_values(s, AvoiderConfig),
    )
    return (PotentialFieldAvoider if p.kind == "potential_field" else StraightToGoalAvoider)(path, cfg)


def zone_policy(s: Scenario) -> ZonePolicy:
    return ZonePolicy(bank_max_deg=s.aircraft.bank_max_deg, roll_rate_limit_degps=s.aircraft.roll_rate_limit_dps,
                      **planner_values(s, ZonePolicy))


# FlightScenario's field -> the scenario's, so that a refusal names what the user wrote
_FLIGHT_FIELDS = {"FlightScenario.initial_airspeed_mps": "aircraft.airspeed_mps",
                  "FlightScenario.bank_max_deg": "aircraft.bank_max_deg",
                  "FlightScenario.roll_rate_limit_dps": "aircraft.roll_rate_limit_dps",
                  "FlightScenario.airframe": "aircraft.airframe",
                  "FlightScenario.physics_dt_s": "simulation.physics_dt_s",
                  "FlightScenario.control_rate_hz": "simulation.control_rate_hz",
                  "FlightScenario.log_rate_hz": "simulation.log_rate_hz"}


def flight_scenario(s: Scenario) -> FlightScenario:
    """The flight core's scenario of an encounter; a value the airframe cannot fly (an airspeed outside
    its band at this bank limit) raises ScenarioError naming the scenario's field."""
    try:
        return _flight_scenario(s)
    except ValueError as exc:
        msg = str(exc)
        for a, b in _FLIGHT_FIELDS.items():
            msg = msg.replace(a, b)
        raise ScenarioError(msg) from None


def _flight_scenario(s: Scenario) -> FlightScenario:
    sim = s.simulation
    return FlightScenario(
        airframe=s.aircraft.airframe, initial_position_m=tuple(s.aircraft.start_position_m),
        initial_airspeed_mps=s.aircraft.airspeed_mps, initial_course_deg=math.degrees(initial_course_rad(s)),
        bank_max_deg=s.aircraft.bank_max_deg, roll_rate_limit_dps=s.aircraft.roll_rate_limit_dps,
        wind_mps=tuple(s.aircraft.wind_mps), physics_dt_s=sim.physics_dt_s, control_rate_hz=sim.control_rate_hz,
        log_rate_hz=sim.log_rate_hz, duration_s=s.duration_s, seed=s.seed, moving_air=moving_air(s.wind))


def mover_update(world: World) -> Callable[[Runner], None]:
    """The pre-step that moves the mocap obstacles to the step's start time (writes mocap_pos only).

    Constant-velocity movers (all of them straight lines, and their mocap ids
    contiguous): p = A + V t written in place into the mocap_pos slice, the
    same arithmetic as ``world.set_time`` (checked here at three times);
    otherwise ``world.set_time``.
    """
    ids, idx, motion = world.mover_mocap_ids, world.mover_indices, world.motion
    generic = lambda r: world.set_time(r.time_s)  # noqa: E731
    lo, hi = int(ids.min()), int(ids.max()) + 1
    if hi - lo != len(ids) or not np.array_equal(ids, np.arange(lo, hi)):
        return generic
    A = np.ascontiguousarray(motion.positions(0.0)[idx])
    V = np.ascontiguousarray(motion.velocities(0.0)[idx])
    for t in (0.37, 12.5, 1e3):
        if not np.array_equal(A + V * t, motion.positions(t)[idx]):
            return generic  # not all straight lines (waypoint motion)
    view = world.data.mocap_pos[lo:hi]
    buf = np.empty_like(A)
    mul, add = np.multiply, np.add

    def move(r: Runner) -> None:
        mul(V, r.time_s, out=buf)
        add(A, buf, out=view)

    move.linear_motion = (lo, hi, A, V)   # for the compiled loop (uavsim.flight.compiled_loop), same arithmetic
    return move


_WARM: set[str] = set()  # kernels already loaded in this process


def warm_up_kernels(s: Scenario) -> None:
    """Load the compiled (numba) kernels of the tracker and the fitter at set-up, so that no timed
    stage of the first encounter in a process pays for loading them from the on-disk cache (or, on a
    fresh machine, for compiling them once)."""

    if not _WARM:
        warm_tracking()
        _WARM.add("tracking")
    if s.shape_fitting.enabled and "fitting" not in _WARM:
        warm_fitting()
        _WARM.add("fitting")
