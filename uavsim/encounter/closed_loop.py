"""One closed-loop encounter, end to end.

    world (uavsim.world.assembly, obstacles moving)        -> MuJoCo model + data
    sensors at their own rates (runner hooks)     -> Detections
    [fusion of overlapping sensors, optional]     -> fused WORLD detections (sensors.fusion)
    TrackManager (sensors.tracking.manager)       -> Tracks
    superellipsoid fit per track (sensors.shapes) -> bounding radius and centre
    ZonePolicy + PotentialFieldAvoider (planners) -> Command
    Runner: autopilot, aerodynamics, physics      -> trajectory log
    uavsim.encounter.metrics against the TRUE shapes        -> EncounterResult

Data flow inside the loop, per tick of each hook (runner time t):

- sensor ``<name>`` (its preset's rate): measure with the interpolated true
  pose at t (``Runner.pose_floats_at``, the mount composed in plain floats);
  the detections due (latency) go to the track manager (or the fusion
  buffer) as one batch per tick and to the point buffer of the shape fitter.
  Returns with a noisy range <= 0 are dropped (the filters refuse them).
  Single-ray rangefinders without latency at one rate (the two LW20/C) share
  one hook ``laser_left+laser_right``: one pose per tick, each laser's ray
  from its own mount, a Detection only on a hit, both lasers' hits of the
  tick to the tracker together.
- ``fusion`` (1 / tracking.fusion_window_s, only when tracking.fusion is not
  ``central``): the window's detections seen by two or more sensors at one
  place are fused (``_fusion_tick``); the others go to the tracker as they are.
- ``fitting`` (shape_fitting.rate_hz, default 0.5 Hz): the buffered range
  returns (last ``_POINT_WINDOW_S``) are assigned to the nearest confirmed
  track (its position extrapolated to each return's time, within
  ``association_radius_m``), moved to t with the track's velocity (so a
  moving obstacle's returns pile up on one shape) and fitted, warm-started
  from the previous fit. Budget (the fit is a slow planning-level estimate,
  ~20-100 ms each): a track is fitted at most once per tick, only within
  ``max_range_m`` of the aircraft, only with >= ``min_points`` returns, and
  refitted only when the returns new since its last fit are >= ``min_points``
  and >= ``min_new_fraction`` x the returns that fit used.
- ``planning`` (planner.rate_hz): every confirmed track becomes an
  ObstacleState (centre = fitted centre carried along by the track velocity,
  or the track position before a fit; bounding radius = the fit's but never
  less than ``prior_radius_m``, which is also used before a fit: fits on a
  few returns of one face come out undersized); its zones come from
  planners.zones.ZonePolicy; the avoider's Command is the runner's new
  command.

Randomness: the run's SeedSequence (``uavsim.encounter.scenario.seed_sequence`` or
the sweep's per-run one) is spawned into one Generator per sensor and one
for the fitter's subsampling, in a fixed order; nothing else draws.

Own-aircraft state for the planner is the true state (no navigation error).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from planners.avoider import AvoiderConfig, OwnState, PotentialFieldAvoider, StraightToGoalAvoider  # noqa: E402
from planners.guidance import GuidanceConfig  # noqa: E402
from planners.obstacle import ObstacleKind, ObstacleSet, ObstacleState  # noqa: E402
from planners.potential_field import FieldConfig  # noqa: E402
from planners.waypoints import GlobalPath  # noqa: E402
from planners.zones import ZonePolicy  # noqa: E402
from sensors.detection import Detection, Frame  # noqa: E402
from sensors.devices.base import SensorHook  # noqa: E402
from sensors.devices.mount import Mount  # noqa: E402
from sensors.devices.presets import make_sensor, preset  # noqa: E402
from sensors.frames import SensorPose  # noqa: E402
from sensors.tracking.converted import Conversion, ConvertedMeasurementFilter  # noqa: E402
from sensors.tracking.ekf import SphericalEKF  # noqa: E402
from sensors.tracking.kalman import CVKalmanFilter  # noqa: E402
from sensors.tracking.manager import TrackManager  # noqa: E402
from uavsim.encounter.laser_kernel import CULL_EPS_M, laser_tick_geometry  # noqa: E402
from uavsim.encounter.metrics import ObstacleTruth, RunMetrics, compute_metrics  # noqa: E402
from uavsim.encounter.scenario import (  # noqa: E402
    Scenario,
    ScenarioError,
    config_hash,
    initial_course_rad,
    scenario_from_dict,
    scenario_to_dict,
    seed_sequence,
)
from uavsim.flight.airframe import airframe_xml_path  # noqa: E402
from uavsim.flight.flight_scenario import FlightScenario  # noqa: E402
from uavsim.flight.runner import Runner, SimulationError  # noqa: E402
from uavsim.provenance import jsonable, provenance  # noqa: E402
from uavsim.world.assembly import World, build_world  # noqa: E402
from uavsim.world.obstacles import Obstacle, Shape  # noqa: E402

_POINT_WINDOW_S = 3.0


def _is_simple_laser(sensor: Any) -> bool:
    """A single-ray rangefinder without latency (the laser group hook's fast path applies)."""
    from sensors.devices.rangefinder import Rangefinder

    return isinstance(sensor, Rangefinder) and sensor.single_ray and sensor.config.latency_s == 0.0


_CULL_MAX_SPHERES = 1024  # above this many geoms the laser rays go straight to the ray cast


def _cull_geometry(world: World) -> tuple[bool, list, list, list | None]:
    """What a laser ray can hit, for the exact cull of ``uavsim.encounter.laser_kernel.segment_may_hit``.

    (cull possible, planes [(c, n)], static bounding spheres [(c, r + eps)],
    linear movers [(a, v, r + eps)] or None). The geoms are those the
    raycaster sees (its static group, without the airframe body); movers are
    the raycaster's straight-line movers (any other motion: no cull). mj_ray
    culls by the same ``geom_rbound`` spheres, so a ray that enters none of
    them within max_range_m, and crosses no plane, is a miss.
    """
    import mujoco

    rc, model, data = world.raycaster, world.model, world.data
    mask = rc.static_geomgroup if rc.static_geomgroup is not None else rc.geomgroup
    planes, spheres = [], []
    for g in range(model.ngeom):
        grp = int(model.geom_group[g])
        if grp > 5 or not mask[grp] or int(model.geom_bodyid[g]) == rc.bodyexclude or rc.mover_start <= g < rc.mover_stop:
            continue
        c = tuple(float(v) for v in data.geom_xpos[g])
        if int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_PLANE):
            planes.append(c + tuple(float(v) for v in data.geom_xmat[g].reshape(3, 3)[:, 2]))
        elif int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_HFIELD) or not model.geom_rbound[g] > 0:
            return False, [], [], None
        else:
            spheres.append(c + (float(model.geom_rbound[g]) + CULL_EPS_M,))
    linear = rc.linear_mover_spheres() if rc.n_movers else None
    if rc.n_movers and (rc.static_geomgroup is None or linear is None):
        return False, [], [], None
    movers = [r[:6] + (r[6] + CULL_EPS_M,) for r in linear] if rc.n_movers else None
    if len(spheres) + (len(movers) if movers else 0) > _CULL_MAX_SPHERES:
        return False, [], [], None  # very many geoms: the cull loop would cost more than mj_ray's own culling
    return True, planes, spheres, movers


_RANGE_FRAMES = (Frame.SPHERICAL,)


# --------------------------------------------------------------------------
# Stage timing
# --------------------------------------------------------------------------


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


# --------------------------------------------------------------------------
# Scenario -> components
# --------------------------------------------------------------------------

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
    """One sensors.devices model per scenario sensor (preset + mount + overrides)."""
    models = []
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
        models.append(make_sensor(dev, rng))
    return models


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

    return make


def avoider_for(s: Scenario) -> Any:
    p = s.planner
    cfg = AvoiderConfig(
        airspeed_mps=s.aircraft.airspeed_mps,
        field=FieldConfig(alpha_pf=p.alpha_pf, s_max_s_per_m=p.s_max_s_per_m, theta_cut_deg=p.theta_cut_deg,
                          path_capture_time_s=p.path_capture_time_s, hysteresis_frac=p.hysteresis_frac),
        guidance=GuidanceConfig(bank_limit_deg=s.aircraft.bank_max_deg, course_gain_per_s=p.course_gain_per_s,
                                max_climb_rate_mps=p.max_climb_rate_mps, max_descent_rate_mps=p.max_descent_rate_mps),
        climb_threshold_mps=p.climb_threshold_mps,
        head_on_half_angle_deg=p.head_on_half_angle_deg,
    )
    path = GlobalPath(np.asarray(s.waypoints, dtype=float), p.acceptance_radius_m)
    return (PotentialFieldAvoider if p.kind == "potential_field" else StraightToGoalAvoider)(path, cfg)


def zone_policy(s: Scenario) -> ZonePolicy:
    p = s.planner
    return ZonePolicy(own_radius_m=p.own_radius_m, reaction_time_s=p.reaction_time_s, min_margin_m=p.min_margin_m,
                      bank_limit_deg=s.aircraft.bank_max_deg, roll_rate_limit_degps=s.aircraft.roll_rate_limit_dps,
                      lead_factor=p.lead_factor, detection_radius_m=p.detection_radius_m)


# FlightScenario's field -> the scenario's, so that a refusal names what the user wrote
_FLIGHT_FIELDS = {"FlightScenario.initial_airspeed_mps": "aircraft.airspeed_mps",
                  "FlightScenario.bank_limit_deg": "aircraft.bank_max_deg",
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
        bank_limit_deg=s.aircraft.bank_max_deg, roll_rate_limit_dps=s.aircraft.roll_rate_limit_dps,
        wind_mps=tuple(s.aircraft.wind_mps), physics_dt_s=sim.physics_dt_s, control_rate_hz=sim.control_rate_hz,
        log_rate_hz=sim.log_rate_hz, duration_s=s.duration_s, seed=s.seed)


# --------------------------------------------------------------------------
# The closed loop
# --------------------------------------------------------------------------


@dataclass
class _Fit:
    center_m: np.ndarray
    t_ref_s: float
    bounding_radius_m: float
    shape: Any


class ClosedLoop:
    """The hooks that close the loop on a Runner (see the module docstring)."""

    def __init__(self, s: Scenario, world: World, runner: Runner, seeds: np.random.SeedSequence,
                 timer: StageTimer, record: bool = True) -> None:
        self.s, self.world, self.runner, self.timer, self.record = s, world, runner, timer, record
        children = seeds.spawn(len(s.sensors) + 1)
        self.sensors = sensor_models(s, [np.random.default_rng(c) for c in children[:-1]])
        self.fit_seed = int(children[-1].generate_state(1)[0])
        tc = s.tracking
        self.tracker = TrackManager(filter_factory(s), gate_probability=tc.gate_probability,
                                    confirm_updates=tc.confirm_updates, max_coast_s=tc.max_coast_s)
        self.avoider = avoider_for(s)
        self.policy = zone_policy(s)
        self.fits: dict[int, _Fit] = {}
        self._fit_n: dict[int, tuple[float, int]] = {}  # per track: (newest return time, returns used) of its last fit
        self.n_bad_fits = 0
        self.detections: list[Detection] = []
        self.first_detection_s = np.full(len(s.obstacles), np.nan)
        self.track_rows: list[tuple] = []
        self.n_detections = 0
        self.n_dropped = 0  # returns with a noisy range <= 0 (see _sensor_tick)
        # point buffer for the fitter: (t, point(3), origin(3))
        self._pts: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.fusion = None
        self._fusion_rules: dict[int, Any] = {}
        self._fusion_buf: list[Detection] = []
        self.n_fused = 0  # fused detections given to the tracker
        self.n_superseded = 0  # detections replaced by a fused one
        if tc.fusion != "central":
            from sensors.fusion import FusionMethod, make_fusion

            self.fusion = make_fusion(FusionMethod(tc.fusion))
        self.hooks: list[SensorHook] = []
        for model in self.sensors:
            self.hooks.append(SensorHook(model, world))
        # single-ray rangefinders without latency share one hook per rate (one pose per tick; also for one laser)
        laser_groups: dict[float, list[SensorHook]] = {}
        for hook in self.hooks:
            if _is_simple_laser(hook.sensor):
                laser_groups.setdefault(float(hook.sensor.config.rate_hz), []).append(hook)
        grouped: set[int] = set()
        for hook in self.hooks:
            if id(hook) in grouped:
                continue
            group = laser_groups.get(float(hook.sensor.config.rate_hz), []) if _is_simple_laser(hook.sensor) else []
            if group:
                grouped.update(id(h) for h in group)
                runner.add_hook("+".join(h.sensor.sensor_id for h in group), hook.sensor.config.rate_hz,
                                self._laser_tick(group))
            else:
                runner.add_hook(hook.sensor.sensor_id, hook.sensor.config.rate_hz, self._sensor_tick(hook))
        if self.fusion is not None:
            self._track_fused = timer.wrap("tracking", self.tracker.update)
            runner.add_hook("fusion", 1.0 / tc.fusion_window_s, timer.wrap("fusion", self._fusion_tick))
        if s.shape_fitting.enabled:
            runner.add_hook("fitting", s.shape_fitting.rate_hz, timer.wrap("fitting", self._fit_tick))
        runner.add_hook("planning", s.planner.rate_hz, timer.wrap("planning", self._plan_tick))
        self._fit_cfg = None
        if s.shape_fitting.enabled:
            from sensors.shapes.fitting import FitConfig

            self._fit_cfg = FitConfig(max_points=s.shape_fitting.max_points, max_nfev=s.shape_fitting.max_nfev)

    # ------------------------------------------------------------ sensors
    def _sensor_tick(self, hook: SensorHook) -> Callable[[float, Runner], None]:
        """The runner hook of one sensor: true pose at t (``SensorHook.pose_from_unit_quat`` of the
        runner's interpolated pose, with the aircraft velocity at the end of the step), measure,
        deliver, track."""
        sensor, world, runner = hook.sensor, self.world, self.runner
        track = self.timer.wrap("tracking", self.tracker.update)
        immediate = sensor.config.latency_s == 0.0
        fusing = self.fusion is not None
        pose_f = runner.pose_floats_at
        pose_of = hook.pose_from_unit_quat

        def measure(t_s: float) -> list[Detection]:
            pose = pose_of(*pose_f(t_s), runner.velocity)
            dets = sensor.measure(t_s, pose, world)
            hook.n_measurements += 1
            if immediate:
                return dets
            hook.pending.extend(dets)
            return hook.deliver(runner.time_s)

        measure = self.timer.wrap(f"sensor {sensor.sensor_id}", measure)

        return self._detection_tick(measure, track, fusing)

    def _laser_tick(self, group: list[SensorHook]) -> Callable[[float, Runner], None]:
        """One runner hook for several single-ray rangefinders at one rate (e.g. the two LW20/C).

        Per tick: one compiled call (``uavsim.encounter.laser_kernel``) interpolates the
        body pose at the tick time as ``Runner.pose_floats_at`` does, forms each
        laser's origin p + R o and boresight R b and culls the rays that can
        reach no geom (exact); then one ``RayCaster.ray`` per remaining laser at
        the tick time (the movers where they are at that time), and a Detection only on a hit in
        [min_range_m, max_range_m], drawn from that laser's own Generator
        by that laser's ``Rangefinder.detection_from_range`` (its own Generator, as ``measure``);
        the tick's detections go to the tracker as one batch.
        """
        world, runner, rc = self.world, self.runner, self.world.raycaster
        ray = rc.ray
        lasers = []
        table = np.zeros((len(group), 8))
        for n, hook in enumerate(group):
            sen, cfg = hook.sensor, hook.sensor.config
            table[n, :3], table[n, 3:6] = hook.offset_m, hook.R_body_sensor[:, 0]
            table[n, 6], table[n, 7] = float(cfg.min_range_m), float(cfg.max_range_m)
            lasers.append((hook, sen, float(cfg.min_range_m), float(cfg.max_range_m)))
        track = self.timer.wrap("tracking", self.tracker.update)
        fusing = self.fusion is not None
        zero3 = np.zeros(3)
        cull, planes, static_spheres, movers = _cull_geometry(world)
        planes_a = np.array(planes, dtype=float).reshape(-1, 6)
        spheres_a = np.array(static_spheres, dtype=float).reshape(-1, 4)
        movers_a = np.array(movers or [], dtype=float).reshape(-1, 7)
        rot, rays = np.empty(9), np.empty((len(group), 6))
        geometry = laser_tick_geometry
        endpoints = runner.step_endpoints

        def measure(t_s: float) -> list[Detection]:
            t0, t1, prev_q, cur_q = endpoints()
            mask = geometry(t_s, t0, t1, prev_q, cur_q, table, cull, planes_a, spheres_a, movers_a, rot, rays)
            if mask <= 0:
                if mask < 0:
                    runner.pose_floats_at(t_s)  # raises: t_s outside the last physics step
                for hook, *_ in lasers:
                    hook.n_measurements += 1
                return []
            out: list[Detection] = []
            for n, (hook, sen, rmin, rmax) in enumerate(lasers):
                hook.n_measurements += 1
                if not mask >> n & 1:
                    continue  # no geom's bounding sphere or plane within reach: a miss (exact)
                o, d = rays[n, :3].copy(), rays[n, 3:]
                dist, gid = ray(o, d, t_s, unit=True)
                if not (rmin <= dist <= rmax):
                    continue
                pose = SensorPose(o, rot.reshape(3, 3) @ hook.R_body_sensor, zero3)
                out.extend(sen.detection_from_range(t_s, dist, gid, pose, world))
            return out

        measure = self.timer.wrap("sensor " + "+".join(h.sensor.sensor_id for h in group), measure)

        return self._detection_tick(measure, track, fusing)

    def _detection_tick(self, measure: Callable[[float], list[Detection]], track: Callable[[list[Detection]], Any],
                        fusing: bool) -> Callable[[float, Runner], None]:
        """The runner hook around a sensor's ``measure``: drop non-positive ranges, record the
        detections, then hand them to the fusion buffer or straight to the tracker."""

        def tick(t_s: float, _runner: Runner) -> None:
            dets = measure(t_s)
            if not dets:
                return
            dets = self._drop_nonpositive(dets)
            if not dets:
                return
            self._take(dets)
            if fusing:
                self._fusion_buf.extend(dets)
            else:
                track(dets)

        return tick

    def _drop_nonpositive(self, dets: list[Detection]) -> list[Detection]:
        """A return a few cm away can come out of the Gaussian range noise negative; the
        converted-measurement filters refuse r <= 0, so such returns are dropped (counted)."""
        if any(d.frame is Frame.SPHERICAL and d.value[0] <= 0.0 for d in dets):
            self.n_dropped += sum(1 for d in dets if d.frame is Frame.SPHERICAL and d.value[0] <= 0.0)
            dets = [d for d in dets if not (d.frame is Frame.SPHERICAL and d.value[0] <= 0.0)]
        return dets

    def _take(self, dets: list[Detection]) -> None:
        self.n_detections += len(dets)
        fit = self.s.shape_fitting.enabled
        for d in dets:
            if self.record:
                self.detections.append(d)
            if d.truth_id is not None and d.truth_id >= 0 and math.isnan(self.first_detection_s[d.truth_id]):
                self.first_detection_s[d.truth_id] = d.t_s
            if fit and d.frame in _RANGE_FRAMES:
                r, az, el = d.value
                ce = math.cos(el)
                local = np.array([r * ce * math.cos(az), r * ce * math.sin(az), r * math.sin(el)])
                self._pts.append((d.t_s, d.sensor_position_m + d.sensor_rotation @ local, d.sensor_position_m))

    # ------------------------------------------------------------ fusion
    def _fusion_tick(self, t_s: float, runner: Runner) -> None:
        """Fuse the window's detections of one obstacle seen by several sensors (sensors.fusion).

        Adapter: sensors.fusion measures each detection relative to its own
        sensor's position, so detections from sensors at different mounts
        (nose, wing tips 1.9 m apart) would be averaged about different
        origins. Each is therefore first re-expressed as a WORLD point whose
        reference is the aircraft CG (sensor_position_m = CG), so every
        relative vector shares one origin and position = CG + relative is
        the world point.
        """
        if not self._fusion_buf:
            return
        from sensors.fusion import relative_measurement

        dets, self._fusion_buf = self._fusion_buf, []
        tc = self.s.tracking
        cg = runner.position
        pts = np.array([_world_point(d) for d in dets])
        groups: list[list[int]] = []
        for j in range(len(dets)):
            for g in groups:
                if np.linalg.norm(pts[j] - pts[g[0]]) <= tc.fusion_radius_m:
                    g.append(j)
                    break
            else:
                groups.append([j])
        out: list[Detection] = []
        v = runner.velocity
        for g in groups:
            per: dict[str, list[int]] = {}
            for j in sorted(g, key=lambda k: dets[k].t_s):
                per.setdefault(dets[j].sensor_id, []).append(j)
            n = min(len(x) for x in per.values()) if len(per) >= 2 else 0
            used: set[int] = set()
            for i in range(1, n + 1):  # pair the sensors' detections newest first, each used once
                members = [x[-i] for x in per.values()]
                used.update(members)
                t_f = max(dets[j].t_s for j in members)
                cg_f = cg - v * (runner.time_s - t_f)  # the CG at the fused time
                common = []
                for j in members:
                    rel, cov = relative_measurement(dets[j])
                    common.append(Detection(dets[j].t_s, dets[j].sensor_id, Frame.WORLD,
                                            dets[j].sensor_position_m + rel, cov, sensor_position_m=cg_f))
                f = self._fusion_rule(pts[g[0]], t_s).fuse(common, cg_f)
                out.append(Detection(f.t_s, "fusion", Frame.WORLD, f.position_m, f.covariance, sensor_position_m=cg_f))
                self.n_fused += 1
                self.n_superseded += len(members)
            out.extend(dets[j] for j in g if j not in used)
        if out:
            self._track_fused(out)

    def _fusion_rule(self, point: np.ndarray, t_s: float) -> Any:
        """The fusion rule of the track nearest ``point`` (the weighted filter keeps per-obstacle history)."""
        from sensors.fusion import FusionMethod, make_fusion

        best, best_d = None, self.s.tracking.fusion_radius_m * 2.0
        for tr in self.tracker.tracks:
            d = float(np.linalg.norm(tr.position_m + tr.velocity_mps * (t_s - tr.t_s) - point))
            if d <= best_d:
                best, best_d = tr.track_id, d
        if best is None:
            return make_fusion(FusionMethod(self.s.tracking.fusion))
        if best not in self._fusion_rules:
            self._fusion_rules[best] = make_fusion(FusionMethod(self.s.tracking.fusion))
        return self._fusion_rules[best]

    # ------------------------------------------------------------ fitting
    def _fit_tick(self, t_s: float, _runner: Runner) -> None:
        from sensors.shapes.fitting import fit_superellipsoid

        cut = t_s - _POINT_WINDOW_S
        self._pts = [p for p in self._pts if p[0] >= cut]
        tracks = self.tracker.tracks
        live = {tr.track_id for tr in tracks}
        for tid in [k for k in self.fits if k not in live]:
            del self.fits[tid]
            self._fit_n.pop(tid, None)
        if not tracks or not self._pts:
            return
        sf = self.s.shape_fitting
        tt = np.array([p[0] for p in self._pts])
        pts = np.array([p[1] for p in self._pts])
        org = np.array([p[2] for p in self._pts])
        pos = np.array([tr.position_m for tr in tracks])
        vel = np.array([tr.velocity_mps for tr in tracks])
        tref = np.array([tr.t_s for tr in tracks])
        # each return against each track extrapolated to the return's time
        pred = pos[None, :, :] + vel[None, :, :] * (tt[:, None, None] - tref[None, :, None])
        dist = np.linalg.norm(pts[:, None, :] - pred, axis=2)
        owner = np.argmin(dist, axis=1)
        near = dist[np.arange(len(tt)), owner] <= sf.association_radius_m
        own = self.runner.position
        for j, tr in enumerate(tracks):
            if float(np.linalg.norm(pos[j] + vel[j] * (t_s - tref[j]) - own)) > sf.max_range_m:
                continue  # far tracks: radar-only returns of one spot, and outside any action zone
            sel = near & (owner == j)
            n_sel = int(np.sum(sel))
            # refit only when at least min_points returns are new since this track's last fit
            t_last, n_last = self._fit_n.get(tr.track_id, (-math.inf, 0))
            n_new = int(np.sum(sel & (tt > t_last)))
            if n_sel < sf.min_points or n_new < max(sf.min_points, sf.min_new_fraction * n_last):
                continue
            self._fit_n[tr.track_id] = (float(np.max(tt[sel])), min(n_sel, sf.max_points))
            shift = vel[j][None, :] * (t_s - tt[sel])[:, None]
            p_j, o_j = pts[sel] + shift, org[sel] + shift
            if len(p_j) > sf.max_points:
                p_j, o_j = p_j[-sf.max_points:], o_j[-sf.max_points:]
            prev = self.fits.get(tr.track_id)
            init = None
            if prev is not None:
                from uavsim.world.superellipsoid import Superellipsoid

                sh = prev.shape
                c = prev.center_m + vel[j] * (t_s - prev.t_ref_s)
                init = Superellipsoid(sh.a_m, sh.b_m, sh.c_m, sh.p, sh.q, sh.r, tuple(c), sh.yaw_rad)
            try:
                res = fit_superellipsoid(p_j, o_j, self._fit_cfg, init=init, seed=self.fit_seed + tr.track_id)
            except ValueError:
                continue
            sh = res.shape
            centre, radius = np.asarray(sh.center_m, dtype=float), float(sh.bounding_radius_m)
            if not (math.isfinite(radius) and radius <= sf.max_fit_radius_m and np.all(np.isfinite(centre))):
                self.n_bad_fits += 1  # a non-finite or absurd fit (reported to sensors.shapes) is not used
                continue
            self.fits[tr.track_id] = _Fit(centre, t_s, radius, sh)

    # ------------------------------------------------------------ planning
    def obstacle_set(self, t_s: float, v_own: np.ndarray) -> ObstacleSet:
        states = []
        prior = self.s.shape_fitting.prior_radius_m
        for tr in self.tracker.tracks:
            v = tr.velocity_mps
            fit = self.fits.get(tr.track_id)
            if fit is not None:
                centre = fit.center_m + v * (t_s - fit.t_ref_s)
                # never below the prior: early fits on a few returns of one face come out undersized
                radius = max(fit.bounding_radius_m, prior)
            else:
                centre, radius = tr.position_m + v * (t_s - tr.t_s), prior
            zones = self.policy.zones(radius, v_own, v)
            states.append(ObstacleState(tr.track_id, centre, v, zones, ObstacleKind.MOVING))
            if self.record:
                c = tr.covariance
                self.track_rows.append((t_s, tr.track_id, *centre.tolist(), *v.tolist(), radius, fit is not None,
                                        math.sqrt(c[0, 0] + c[1, 1] + c[2, 2])))
        return ObstacleSet.from_states(states)

    def _plan_tick(self, t_s: float, runner: Runner) -> None:
        self.tracker.predict(max(t_s, self.tracker.t_s))
        own = OwnState(runner.position, runner.velocity)
        runner.command = self.avoider.step(own, self.obstacle_set(t_s, own.velocity_mps))


# --------------------------------------------------------------------------
# Running and the result
# --------------------------------------------------------------------------


@dataclass
class EncounterResult:
    """One flown encounter: metrics, logs and timing.

    ``trajectory``: the runner's log columns (uavsim.flight.trajectory.COLUMNS);
    ``detections``: every delivered Detection (when recorded);
    ``tracks``: rows (t_s, track_id, x, y, z, vx, vy, vz, radius_m, fitted, sigma_pos_m)
    at each planning tick; ``timing_s``: perf_counter seconds per stage (empty for a run with
    record=False and profile=False: sweeps skip the stage timers).
    """

    scenario: Scenario
    metrics: RunMetrics
    trajectory: dict[str, np.ndarray]
    detections: list[Detection]
    tracks: list[tuple]
    n_detections: int
    n_tracks: int
    sim_time_s: float
    wall_time_s: float
    terminated: str | None = None
    timing_s: dict[str, float] = field(default_factory=dict)
    calls: dict[str, int] = field(default_factory=dict)
    cpu_time_s: float = math.nan  # process CPU time of Runner.run (robust to other load on the machine)
    n_out_of_sequence: int = 0  # detections older than their track's last update, dropped by the tracker

    @property
    def real_time_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf


def _mover_update(world: World) -> Callable[[Runner], None]:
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

    return move


_WARM: set[str] = set()  # kernels already loaded in this process


def _warm_up_kernels(s: Scenario) -> None:
    """Load the compiled (numba) kernels of the tracker and the fitter at set-up, so that no timed
    stage of the first encounter in a process pays for loading them from the on-disk cache (or, on a
    fresh machine, for compiling them once)."""
    from sensors.tracking.kernels import warm_up as warm_tracking

    if not _WARM:
        warm_tracking()
        _WARM.add("tracking")
    if s.shape_fitting.enabled and "fitting" not in _WARM:
        from sensors.shapes.fitting import warm_up as warm_fitting

        warm_fitting()
        _WARM.add("fitting")


def build(s: Scenario, seeds: np.random.SeedSequence | None = None, *, record: bool = True,
          profile: bool = False) -> tuple[World, Runner, ClosedLoop, StageTimer]:
    """World, runner and closed loop of a scenario, ready to run."""
    seeds = seeds if seeds is not None else seed_sequence(s)
    timer = StageTimer(enabled=record or profile)  # sweeps (record=False) skip the stage timers
    _warm_up_kernels(s)
    world = build_world(obstacle_truths(s), airframe=str(airframe_xml_path(s.aircraft.airframe)),
                        initial_position_m=tuple(s.aircraft.start_position_m),
                        timestep_s=s.simulation.physics_dt_s)
    runner = Runner(flight_scenario(s), world.model, world.data, prefix=world.airframe_prefix or "")
    if len(world.mover_indices):
        move = _mover_update(world)
        runner.add_pre_step(timer.wrap("obstacle motion", move) if profile else move)
    loop = ClosedLoop(s, world, runner, seeds, timer, record=record)
    if profile:
        runner.instrument(timer.wrap)
    return world, runner, loop, timer


def run_encounter(s: Scenario, seeds: np.random.SeedSequence | None = None, *, record: bool = True,
                  profile: bool = False) -> EncounterResult:
    """Fly one encounter and score it (see the module docstring)."""
    world, runner, loop, timer = build(s, seeds, record=record, profile=profile)
    terminated = None
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        runner.run(s.duration_s)
    except SimulationError as exc:  # ground contact, divergence: scored up to that time
        terminated = str(exc)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    if profile:
        others = sum(v for k, v in timer.seconds.items())
        timer.add("physics (mj_step + runner loop)", max(wall - others, 0.0), runner.n)
    traj = runner.log.as_dict()
    t = traj["t_s"]
    pos = np.stack([traj["x_m"], traj["y_m"], traj["z_m"]], axis=1)
    centres = world.motion.positions(t) if len(s.obstacles) else np.zeros((len(t), 0, 3))
    truths = [ObstacleTruth(o.shape, centres[:, i, :], o.name) for i, o in enumerate(s.obstacles)]
    metrics = compute_metrics(t, pos, np.radians(traj["roll_deg"]), truths, s.zones, np.asarray(s.waypoints),
                              detection_times_s=list(loop.first_detection_s))
    return EncounterResult(scenario=s, metrics=metrics, trajectory=traj, detections=loop.detections,
                           tracks=loop.track_rows, n_detections=loop.n_detections,
                           n_tracks=loop.tracker.n_tracks_created, sim_time_s=runner.time_s, wall_time_s=wall,
                           terminated=terminated, timing_s=dict(timer.seconds), calls=dict(timer.calls),
                           cpu_time_s=cpu, n_out_of_sequence=loop.tracker.n_out_of_sequence)


def run_config(config: dict[str, Any], seeds: np.random.SeedSequence) -> dict[str, Any]:
    """The sweep run function: plain scenario data -> JSON-able metrics (no wall times).

    A configuration the airframe cannot fly is that run's result, ``{"status": "refused", "message"}``,
    not the end of the sweep; a flown run is ``{"status": "ok", "metrics", ...}``."""
    s = scenario_from_dict(config, check_airframe=False)
    try:
        flight_scenario(s)
    except ScenarioError as exc:
        return {"status": "refused", "message": str(exc)}
    r = run_encounter(s, seeds, record=False)
    return {"status": "ok", "metrics": r.metrics.as_dict(), "terminated": r.terminated, "sim_time_s": r.sim_time_s,
            "n_detections": r.n_detections, "n_tracks": r.n_tracks, "n_out_of_sequence": r.n_out_of_sequence}


# --------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------

DETECTION_COLUMNS = ("t_s", "sensor_id", "frame", "v0", "v1", "v2", "sigma0", "sigma1", "sigma2",
                     "sensor_x_m", "sensor_y_m", "sensor_z_m", "world_x_m", "world_y_m", "world_z_m", "truth_id")
TRACK_COLUMNS = ("t_s", "track_id", "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps", "radius_m", "fitted",
                 "sigma_pos_m")


def _world_point(d: Detection) -> tuple[float, float, float]:
    if d.frame is Frame.SPHERICAL:
        r, az, el = d.value
        ce = math.cos(el)
        p = d.sensor_position_m + d.sensor_rotation @ np.array([r * ce * math.cos(az), r * ce * math.sin(az),
                                                                 r * math.sin(el)])
        return tuple(float(x) for x in p)
    if d.frame in (Frame.WORLD, Frame.WORLD_STATE):
        return tuple(float(x) for x in d.value[:3])
    return (math.nan, math.nan, math.nan)


def write_outputs(result: EncounterResult, out_dir: str | Path) -> list[Path]:
    """trajectory.csv, detections.csv, tracks.csv and metrics.json in ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    from uavsim.flight.trajectory import COLUMNS

    traj = out / "trajectory.csv"
    arr = np.stack([result.trajectory[c] for c in COLUMNS], axis=1)
    np.savetxt(traj, arr, delimiter=",", header=",".join(COLUMNS), comments="", fmt="%.17g")
    det = out / "detections.csv"
    with open(det, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(DETECTION_COLUMNS)
        for d in result.detections:
            v = list(d.value[:3]) + [math.nan] * (3 - min(3, len(d.value)))
            sig = list(np.sqrt(np.diag(d.covariance))[:3]) + [math.nan] * (3 - min(3, len(d.value)))
            w.writerow([repr(d.t_s), d.sensor_id, d.frame.value, *map(repr, map(float, v)), *map(repr, map(float, sig)),
                        *map(repr, map(float, d.sensor_position_m)), *map(repr, _world_point(d)),
                        "" if d.truth_id is None else d.truth_id])
    trk = out / "tracks.csv"
    with open(trk, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(TRACK_COLUMNS)
        for row in result.tracks:
            w.writerow([repr(float(x)) if isinstance(x, float) else int(x) for x in row])
    met = out / "metrics.json"
    doc = {"scenario": result.scenario.name, "seed": result.scenario.seed, "verdict": result.metrics.verdict(),
           "terminated": result.terminated, "sim_time_s": result.sim_time_s, "wall_time_s": result.wall_time_s,
           "real_time_factor": result.real_time_factor, "n_detections": result.n_detections,
           "n_tracks": result.n_tracks, "n_out_of_sequence": result.n_out_of_sequence,
           "metrics": result.metrics.as_dict(), "timing_s": result.timing_s,
           "provenance": provenance(config_hash(scenario_to_dict(result.scenario)), result.scenario.seed)}
    met.write_text(json.dumps(jsonable(doc), indent=2, allow_nan=False) + "\n")
    return [traj, det, trk, met]
