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

- sensor ``<name>`` (its preset's rate): the hooks of ``sensors.devices.hooks.sensor_hooks``
  (the ones the sensor benchmark times) measure with the interpolated true pose at t
  (``SensorHook.pose_from_runner``); the detections due (latency) go to the track manager (or
  the fusion buffer) as one batch per tick and to the point buffer of the shape fitter.
  Returns with a noisy range <= 0 are dropped (the filters refuse them). Single-ray
  rangefinders without latency at one rate (the two LW20/C) share one ``LaserGroupHook``
  ``laser_left+laser_right``: one compiled pose and exact cull per tick, a Detection only on a hit.
- ``fusion`` (1 / tracking.fusion_window_s, only when tracking.fusion is not
  ``central``): the window's detections seen by two or more sensors at one
  place are fused (``FusionStage``); the others go to the tracker as they are.
- ``fitting`` (shape_fitting.rate_hz, default 0.5 Hz): the buffered range
  returns (last ``_POINT_WINDOW_S``) are assigned to the nearest confirmed
  track (its position extrapolated to each return's time, within
  ``association_radius_m``), moved to t with the track's velocity (so a
  moving obstacle's returns pile up on one shape) and fitted, warm-started
  from the previous fit. Budget (the fit is a slow planning-level estimate,
  ~20-100 ms each): a track is fitted at most once per tick, only within
  ``max_range_m`` of the aircraft, only with >= ``min_points`` returns, and
  refitted only when the returns new since its last fit are >= ``min_points``
  and >= ``min_new_fraction`` x the returns that fit used. With
  ``shape_fitting.fitter = "rays"`` the beam sensors' rays as cast (hits and
  misses) are fitted with the safe fitter first (``uavsim.encounter.ray_fitting``);
  a track without such a fit (e.g. only a radar sees it) keeps the point fit.
  Every fit the planner is given is logged in ``ClosedLoop.fit_log`` (time, track id, fit).
- ``planning`` (planner.rate_hz): what the planner knows of the obstacles
  (``[perception] mode``: the confirmed tracks and their fits, or the truth;
  ``uavsim.encounter.perception``), with zones from planners.zones.ZonePolicy;
  the avoider's Command is the runner's new command.

Randomness: the run's SeedSequence (``uavsim.encounter.scenario.seed_sequence`` or
the sweep's per-run one) is spawned into one Generator per sensor and one
for the fitter's subsampling, in a fixed order; the ``[wind]`` turbulence draws from its own child
(``uavsim.flight.air.air_seed``, a fixed spawn key that leaves those spawns as they were); nothing
else draws.

Own-aircraft state for the planner is the true state (no navigation error).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import Any, Callable

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from planners.avoider import OwnState  # noqa: E402
from planners.obstacle import ObstacleSet  # noqa: E402
from sensors.detection import Detection, Frame  # noqa: E402
from sensors.devices.hooks import DetectionHook, sensor_hooks  # noqa: E402
from sensors.frames import detection_point_world  # noqa: E402
from sensors.shapes.fitting import FitConfig, fit_superellipsoid
from uavsim.encounter.components import (  # noqa: E402
    StageTimer,
    avoider_for,
    flight_scenario,
    mover_update,
    obstacle_truths,
    sensor_models,
    tracker_for,
    warm_up_kernels,
    zone_policy,
)
from uavsim.encounter.fusion_stage import FusionStage  # noqa: E402
from uavsim.encounter.metrics import ObstacleTruth, RunMetrics, compute_metrics  # noqa: E402
from uavsim.encounter.outputs import EncounterResult  # noqa: E402
from uavsim.encounter.perception import track_obstacles, truth_obstacles  # noqa: E402
from uavsim.encounter.radar_tick import RadarTick  # noqa: E402
from uavsim.encounter.scenario import (  # noqa: E402
    Scenario,
    ScenarioError,
    scenario_from_dict,
    seed_sequence,
)
from uavsim.flight.airframe import airframe_xml_path  # noqa: E402
from uavsim.flight.runner import Runner, SimulationError  # noqa: E402
from uavsim.world.assembly import World, build_world  # noqa: E402
from uavsim.world.superellipsoid import Superellipsoid

_POINT_WINDOW_S = 3.0


_RANGE_FRAMES = (Frame.SPHERICAL,)


# --------------------------------------------------------------------------
# Stage timing
# --------------------------------------------------------------------------


# --------------------------------------------------------------------------
# Scenario -> components
# --------------------------------------------------------------------------


# --------------------------------------------------------------------------
# The closed loop
# --------------------------------------------------------------------------


@dataclass
class _Fit:
    center_m: np.ndarray
    t_ref_s: float
    bounding_radius_m: float
    shape: Any


def _writes_misses(hook) -> bool:
    """Whether a sensor hook gives misses to a sink (a laser group's or a lidar's ``miss_sink``)."""
    sensors = [getattr(hook, "sensor", None)] + [h.sensor for h in getattr(hook, "hooks", ())]
    return getattr(hook, "miss_sink", None) is not None or \
        any(getattr(x, "miss_sink", None) is not None for x in sensors)


class ClosedLoop:
    """The hooks that close the loop on a Runner (see the module docstring)."""

    def __init__(self, s: Scenario, world: World, runner: Runner, seeds: np.random.SeedSequence,
                 timer: StageTimer, record: bool = True) -> None:
        self.s, self.world, self.runner, self.timer, self.record = s, world, runner, timer, record
        children = seeds.spawn(len(s.sensors) + 1)
        self.sensors = sensor_models(s, [np.random.default_rng(c) for c in children[:-1]])
        self.fit_seed = int(children[-1].generate_state(1)[0])
        tc = s.tracking
        self.tracker = tracker_for(s, self.sensors)
        self.avoider = avoider_for(s, self.sensors)
        self._predictive = s.planner.kind in ("predictive", "velocity_obstacle")   # read bank and covariances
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
        self.fusion: FusionStage | None = None
        if tc.fusion != "central":
            self.fusion = FusionStage(tc.fusion, tc.fusion_radius_m, self.tracker,
                                      timer.wrap("tracking", self.tracker.update))
        self.hooks = sensor_hooks(self.sensors, world)
        self.rays: Any = None   # uavsim.encounter.ray_fitting.RayFitting with fitter = "rays"
        if s.shape_fitting.enabled and s.shape_fitting.fitter == "rays":
            # imported here: its compiled kernels (fast-path family "rays") are then registered only when used;
            # made before the hooks are added: a laser group's quiet test then gives the compiled loop its misses
            from uavsim.encounter.ray_fitting import RayFitting
            self.rays = RayFitting(s.shape_fitting, self.sensors, self.hooks, self.fit_seed)
        self._miss_quiet: list[dict] = []   # the quiet tests that give the compiled loop's misses to a sink
        for hook in self.hooks:
            runner.add_hook(hook.name, hook.rate_hz, self._sensor_tick(hook))
        if self.fusion is not None:
            runner.add_hook("fusion", 1.0 / tc.fusion_window_s, timer.wrap("fusion", self.fusion.tick))
        if s.shape_fitting.enabled:
            runner.add_hook("fitting", s.shape_fitting.rate_hz, timer.wrap("fitting", self._fit_tick))
        runner.add_hook("planning", s.planner.rate_hz, timer.wrap("planning", self._plan_tick))
        if self.rays is not None:   # the hooks that neither read nor write the misses: a laser group's rows of
            # them, given by the compiled loop, need not keep their order with these hooks' ticks
            free = frozenset(h.name for h in self.hooks if not _writes_misses(h)) | {"planning", "fusion"}
            for q in self._miss_quiet:
                q["order_free"] = free
        self._fit_cfg = None
        if s.shape_fitting.enabled:
            self._fit_cfg = FitConfig(max_points=s.shape_fitting.max_points, max_nfev=s.shape_fitting.max_nfev)
        self.fit_log: list[tuple[float, int, Any]] = []   # every fit stored: (t_s, track id, fit)

    # ------------------------------------------------------------ sensors
    def _sensor_tick(self, hook: DetectionHook) -> Callable[[float, Runner], None]:
        """The runner hook around one sensor hook (``sensors.devices.hooks``): measure at t, drop
        non-positive ranges, record the detections, then hand them to the fusion buffer or straight
        to the tracker as one batch."""
        runner = self.runner
        measure = self.timer.wrap(f"sensor {hook.name}", lambda t_s: hook.tick(t_s, runner))
        track = self.timer.wrap("tracking", self.tracker.update)
        fusion = self.fusion

        def tick(t_s: float, _runner: Runner) -> None:
            dets = measure(t_s)
            if not dets:
                return
            dets = self._drop_nonpositive(dets)
            if not dets:
                return
            self._take(dets)
            if fusion is not None:
                fusion.add(dets)
            else:
                track(dets)

        if hasattr(hook, "quiet_test"):
            # the compiled loop runs the ticks that see nothing (no detections; a miss sink is given their
            # misses, LaserGroupHook.give_miss_rows), and a radar's ticks in compiled code where they apply
            tick.quiet_test = hook.quiet_test()
            if isinstance(tick.quiet_test, dict) and "miss_rows" in tick.quiet_test:
                self._miss_quiet.append(tick.quiet_test)
            if isinstance(tick.quiet_test, dict) and "radar" in tick.quiet_test and RadarTick.applies(self, hook):
                tick.quiet_test["compiled_tick"] = RadarTick(self, hook)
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
                self._pts.append((d.t_s, detection_point_world(d), d.sensor_position_m))
                if self.rays is not None:
                    self.rays.take(d)

    # ------------------------------------------------------------ fitting
    def _fit_tick(self, t_s: float, _runner: Runner) -> None:
        ray_fits = None
        if self.rays is not None:   # the safe fits of the rays first; the point fits for the other tracks
            made = self.rays.fit_tick(t_s, self.tracker.tracks, self.runner.position)
            self.fit_log.extend((t_s, tid, f) for tid, f in made.items())
            ray_fits = self.rays.fits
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
            if ray_fits is None or tr.track_id not in ray_fits:
                self.fit_log.append((t_s, tr.track_id, self.fits[tr.track_id]))

    # ------------------------------------------------------------ planning
    def obstacle_set(self, t_s: float, p_own: np.ndarray, v_own: np.ndarray) -> ObstacleSet:
        """What the planner is given at ``t_s`` (``[perception] mode``, ``uavsim.encounter.perception``)."""
        rows = self.track_rows if self.record else None
        pc = self.s.perception
        if pc.mode == "sensors":
            fits = self.fits if self.rays is None else {**self.fits, **self.rays.fits}   # a ray fit first
            return track_obstacles(self.tracker.tracks, fits, self.s.shape_fitting.prior_radius_m, self.policy,
                                   t_s, v_own, rows, with_covariance=self._predictive)
        known = ~np.isnan(self.first_detection_s) if pc.mode == "oracle_detected" else None
        return truth_obstacles(self.world, t_s, p_own, v_own, pc.range_m, self.policy, known, rows)

    def _plan_tick(self, t_s: float, runner: Runner) -> None:
        self.tracker.predict(max(t_s, self.tracker.t_s))
        if self._predictive:   # the bank the planner predicts from, within +-90 deg (beyond: out of control)
            bank = min(max(runner.state.roll_rad, -0.5 * math.pi), 0.5 * math.pi)
            own = OwnState(runner.position, runner.velocity, bank_rad=bank)
        else:
            own = OwnState(runner.position, runner.velocity)
        runner.command = self.avoider.step(own, self.obstacle_set(t_s, own.position_m, own.velocity_mps))


# --------------------------------------------------------------------------
# Running and the result
# --------------------------------------------------------------------------


def build(s: Scenario, seeds: np.random.SeedSequence | None = None, *, record: bool = True,
          profile: bool = False) -> tuple[World, Runner, ClosedLoop, StageTimer]:
    """World, runner and closed loop of a scenario, ready to run."""
    seeds = seeds if seeds is not None else seed_sequence(s)
    timer = StageTimer(enabled=record or profile)  # sweeps (record=False) skip the stage timers
    warm_up_kernels(s)
    world = build_world(obstacle_truths(s), airframe=str(airframe_xml_path(s.aircraft.airframe)),
                        initial_position_m=tuple(s.aircraft.start_position_m),
                        timestep_s=s.simulation.physics_dt_s)
    runner = Runner(flight_scenario(s), world.model, world.data, prefix=world.airframe_prefix or "", seeds=seeds)
    if len(world.mover_indices):
        move = mover_update(world)
        runner.add_pre_step(timer.wrap("obstacle motion", move) if profile else move)
    loop = ClosedLoop(s, world, runner, seeds, timer, record=record)
    if profile:
        runner.instrument(timer.wrap)
    return world, runner, loop, timer


def run_encounter(s: Scenario, seeds: np.random.SeedSequence | None = None, *, record: bool = True,
                  profile: bool = False) -> EncounterResult:
    """Fly one encounter and score it (see the module docstring)."""
    world, runner, loop, timer = build(s, seeds, record=record, profile=profile)
    t0, c0 = time.perf_counter(), time.process_time()
    terminated = fly(runner, s.duration_s)
    return finish(world, runner, loop, timer, terminated, time.perf_counter() - t0, time.process_time() - c0,
                  profile=profile)


def fly(runner: Runner, duration_s: float) -> str | None:
    """Run a built encounter to ``duration_s``: None, or the message of the SimulationError (ground contact,
    divergence) that ended it early (the encounter is scored up to that time)."""
    try:
        runner.run(duration_s)
    except SimulationError as exc:
        return str(exc)
    return None


def finish(world: World, runner: Runner, loop: ClosedLoop, timer: StageTimer, terminated: str | None, wall: float,
           cpu: float, *, profile: bool = False) -> EncounterResult:
    """The scored result of a flown encounter (``loop.s`` is its scenario)."""
    s = loop.s
    if profile:
        others = sum(v for k, v in timer.seconds.items())
        timer.add("physics (mj_step + runner loop)", max(wall - others, 0.0), runner.n)
    traj = runner.log.as_dict()
    metrics = flight_metrics(s, world, traj, loop)
    return EncounterResult(scenario=s, metrics=metrics, trajectory=traj, detections=loop.detections,
                           tracks=loop.track_rows, n_detections=loop.n_detections,
                           n_tracks=loop.tracker.n_tracks_created, sim_time_s=runner.time_s, wall_time_s=wall,
                           terminated=terminated, timing_s=dict(timer.seconds), calls=dict(timer.calls),
                           cpu_time_s=cpu, n_out_of_sequence=loop.tracker.n_out_of_sequence)


def flight_metrics(s: Scenario, world: World, traj: dict[str, np.ndarray], loop: ClosedLoop) -> RunMetrics:
    """The metrics of a flown encounter: its logged trajectory ``traj`` (``runner.log.as_dict()``) against the
    true obstacles moved along their motion (``uavsim.encounter.metrics.compute_metrics``)."""
    t = traj["t_s"]
    pos = np.stack([traj["x_m"], traj["y_m"], traj["z_m"]], axis=1)
    centres = world.motion.positions(t) if len(s.obstacles) else np.zeros((len(t), 0, 3))
    truths = [ObstacleTruth(o.shape, centres[:, i, :], o.name) for i, o in enumerate(s.obstacles)]
    return compute_metrics(t, pos, np.radians(traj["roll_deg"]), truths, s.zones, np.asarray(s.waypoints),
                           detection_times_s=list(loop.first_detection_s))


def run_config(config: dict[str, Any], seeds: np.random.SeedSequence) -> dict[str, Any]:
    """The sweep run function: plain scenario data -> JSON-able metrics (no wall times).

    A configuration the airframe cannot fly is that run's result, ``{"status": "refused", "message"}``,
    not the end of the sweep; a flown run is ``{"status": "ok", "metrics", ...}``."""
    s = scenario_from_dict(config, check_airframe=False)
    try:
        flight_scenario(s)
    except ScenarioError as exc:
        return {"status": "refused", "message": str(exc)}
    return sweep_result(run_encounter(s, seeds, record=False))


def sweep_result(r: EncounterResult) -> dict[str, Any]:
    """A flown encounter as the sweep run function returns it (``run_config``)."""
    return {"status": "ok", "metrics": r.metrics.as_dict(), "terminated": r.terminated, "sim_time_s": r.sim_time_s,
            "n_detections": r.n_detections, "n_tracks": r.n_tracks, "n_out_of_sequence": r.n_out_of_sequence}


# --------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------


