"""Headless multi-rate flight runner: physics step, autopilot rate, hooks at their own rates.

Each physics step (dt = scenario.physics_dt_s):

1. pre-step callbacks ``cb(runner)`` (e.g. moving mocap obstacles);
2. aerodynamic force/moment and thrust (``uavsim.flight.aero_kernel``) from the state, surfaces and
   air (the constant wind, or ``uavsim.flight.air``'s moving air), written to ``data.xfrc_applied`` of
   the airframe body (world-frame force at the COM and world-frame torque);
3. ``mujoco.mj_step``; the step counter n (an int) gives time n * dt exactly (``compiled_loop``: 1-6 compiled);
4. hooks whose tick times t_k = phase_s + k / rate_hz (k an int, no accumulated float drift) fall in
   (t_{n-1}, t_n], in time order, called as ``cb(t_k, runner)``; ``runner.pose_at(t_k)`` interpolates
   the pose within the step (position linear, orientation slerp);
5. every control period: ground/contact/divergence checks, the command schedule, the autopilot
   (which reads ``runner.command``, so planner hooks steer by setting it);
6. every log period: one row of the trajectory log.

Nothing here draws random numbers but the moving air's turbulence (its own generator, ``air.air_seed``
of the flight's SeedSequence); ``spawn_rng()`` hands components generators spawned from the
scenario's SeedSequence, so the same seed gives the same log bit for bit.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from uavsim.flight import compiled_loop as compiled_loops
from uavsim.flight.aero_kernel import airframe_wrench, airframe_wrench_air, pack_constants
from uavsim.flight.aerodynamics import AeroModel, trim_point
from uavsim.flight.air import AirTable
from uavsim.flight.airframe import Airframe, find_airframe_body, load_airframe, scene_xml_path
from uavsim.flight.attitude import aviation_from_rotmat, euler_rates, quat_from_aviation, quat_to_rotmat
from uavsim.flight.autopilot import AircraftState, Autopilot, AutopilotConfig
from uavsim.flight.command import Command
from uavsim.flight.contact_gate import ContactGate, contact_possible
from uavsim.flight.errors import GroundCollision, SimulationDiverged, SimulationError
from uavsim.flight.flight_scenario import FlightScenario
from uavsim.flight.hooks import Hook as _Hook
from uavsim.flight.hooks import due_order as _due_order
from uavsim.flight.trajectory import TrajectoryLog

__all__ = ["Runner", "SimulationError", "SimulationDiverged", "GroundCollision", "AircraftState"]

_DEG = 180.0 / math.pi


class Runner:
    """Fly one FlightScenario in a MuJoCo model (the airframe's own scene by default).

    Args:
        scenario: the flight.
        model, data: an existing model/data holding the airframe (e.g. a world
            built by uavsim.world.assembly); compiled from the airframe's scene.xml if omitted.
        body_name: full name of the airframe body (e.g. "aerosonde4/airframe");
            by default ``prefix + "airframe"`` or the single body named "*/airframe".
        prefix: name prefix of the attached airframe ("" in its own scene).
        autopilot_config: loop gains/limits; by default built from the scenario's
            bank and roll-rate limits.
        seeds: the flight's SeedSequence, from which the moving air's turbulence draws (an encounter
            passes its run's); by default ``SeedSequence(scenario.seed)``.
        compiled_loop: fly the steps in ``uavsim.flight.loop_kernel`` where it can (same results bit for
            bit, ``uavsim.flight.compiled_loop``); False: this module's Python loop, the readable reference.
            By default on unless ``UAVSIM_LOOP=python``.
    """

    def __init__(self, scenario: FlightScenario, model: mujoco.MjModel | None = None,
                 data: mujoco.MjData | None = None, *, body_name: str | None = None, prefix: str = "",
                 autopilot_config: AutopilotConfig | None = None,
                 seeds: np.random.SeedSequence | None = None, compiled_loop: bool | None = None) -> None:
        self.scenario = scenario
        self.compiled_loop = compiled_loops.default_on() if compiled_loop is None else bool(compiled_loop)
        self.airframe: Airframe = load_airframe(scenario.airframe)
        if model is None:
            model = mujoco.MjModel.from_xml_path(str(scene_xml_path(scenario.airframe)))
            data = None
        if data is None:
            data = mujoco.MjData(model)
        self.model, self.data = model, data
        if model.opt.density != 0.0 or model.opt.viscosity != 0.0:
            raise ValueError(f"Runner.model.opt.density = {model.opt.density!r} (viscosity {model.opt.viscosity!r}): "
                             "must be 0: MuJoCo's fluid model would add drag on top of the coefficient model")
        model.opt.timestep = scenario.physics_dt_s
        self.body_id = find_airframe_body(model, body_name, prefix)
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, self.body_id)
        self.prefix = name[: -len("airframe")] if name.endswith("airframe") else prefix
        # the free joint: on the airframe body or on an attachment-frame ancestor at the same pose
        root = self.body_id
        while model.body_jntnum[root] == 0 and model.body_parentid[root] != 0:
            if np.any(np.abs(model.body_pos[root]) > 1e-9) or np.any(np.abs(model.body_quat[root] - [1, 0, 0, 0]) > 1e-9):
                raise ValueError(f"Runner.body_name = {name!r}: the airframe must sit at the origin of the "
                                 "free-jointed frame it is attached to")
            root = model.body_parentid[root]
        jnt = model.body_jntadr[root]
        if jnt < 0 or int(model.jnt_type[jnt]) != int(mujoco.mjtJoint.mjJNT_FREE):
            raise ValueError(f"Runner.body_name = {name!r}: the airframe needs a free joint (found none)")
        self._qadr = int(model.jnt_qposadr[jnt])
        self._vadr = int(model.jnt_dofadr[jnt])
        if abs(model.body_mass[self.body_id] - self.airframe.mass_kg) > 1e-6 * self.airframe.mass_kg:
            raise ValueError(f"Runner: MJCF mass of {name!r} = {float(model.body_mass[self.body_id])!r} kg: must equal the "
                             f"coefficient file's mass_kg = {self.airframe.mass_kg!r}")
        if np.any(np.abs(model.body_ipos[self.body_id]) > 1e-9):
            raise ValueError(f"Runner: inertial pos of {name!r} = {model.body_ipos[self.body_id].tolist()!r}: must be 0 "
                             "(the body origin is the CG)")
        self.airframe_geoms = frozenset(int(g) for g in np.flatnonzero(model.geom_bodyid == self.body_id))
        self._ground_geoms = frozenset(
            int(g) for g in range(model.ngeom)
            if int(model.geom_type[g]) in (int(mujoco.mjtGeom.mjGEOM_PLANE), int(mujoco.mjtGeom.mjGEOM_HFIELD)))

        self.aero = AeroModel(self.airframe)
        self._tk = 0.5 * self.airframe.rho_kgpm3 * self.airframe.S_prop_m2 * self.airframe.C_prop
        self._dt = scenario.physics_dt_s
        self._ctrl_every = int(round(1.0 / (scenario.control_rate_hz * self._dt)))
        self._log_every = int(round(1.0 / (scenario.log_rate_hz * self._dt)))
        cfg = autopilot_config or AutopilotConfig.from_degrees(scenario.bank_max_deg, scenario.roll_rate_limit_dps)
        self.autopilot = Autopilot(self.airframe, cfg, self._ctrl_every * self._dt)
        self._wind = tuple(float(w) for w in scenario.wind_mps)
        self._schedule = sorted(scenario.commands, key=lambda c: c[0])
        self._sched_i = 0
        self.seed_sequence = np.random.SeedSequence(scenario.seed)
        air = scenario.moving_air   # None (or nothing on): the constant wind alone
        self.air: AirTable | None = None if air is None or air.still else AirTable(
            air, self._dt, scenario.initial_airspeed_mps, float(scenario.initial_position_m[2]), self.airframe.b_m,
            seeds if seeds is not None else self.seed_sequence)
        n_rows = int(scenario.duration_s * scenario.log_rate_hz) + 2
        self.log = TrajectoryLog(n_rows)
        self._hooks: list[_Hook] = []
        self._next_hook_t = math.inf
        self._pre_step: list[Callable] = []
        self.contacts: list[tuple[float, str]] = []
        self._touching: set[str] = set()
        self._nchecks = 0
        self.n = 0
        self._xfrc = data.xfrc_applied[self.body_id]
        self._qpos_view = data.qpos[self._qadr:self._qadr + 7]
        self._qvel_view = data.qvel[self._vadr:self._vadr + 6]
        # the per-step wrench in one compiled call (uavsim.flight.aero_kernel); controls refreshed per control tick
        self._consts = pack_constants(self.aero._c, self._wind, self._tk, self.airframe.k_motor_mps)
        self._controls = np.zeros(4)
        self._wrench, self._wrench_air = airframe_wrench, airframe_wrench_air
        self._consts_air = None if self.air is None else np.concatenate([self._consts, self.air.shear_constants])
        self._init_state()
        # steps with no contact possible skip MuJoCo's collision stage (exact; uavsim.flight.contact_gate)
        self.contact_gate = ContactGate.build(model, data, self.body_id)
        self._prev_qpos = data.qpos[self._qadr:self._qadr + 7].copy()
        self._prev_t, self._prev_n, self._started = 0.0, 0, False

    # ------------------------------------------------------------------ setup
    def _init_state(self) -> None:
        sc, af, d = self.scenario, self.airframe, self.data
        V = sc.initial_airspeed_mps
        chi = math.radians(sc.initial_course_deg)
        we, wn, wu = self._wind if self.air is None else \
            tuple(c + m for c, m in zip(self._wind, self.air.wind_at(0, float(sc.initial_position_m[2]))))
        cross = we * math.cos(chi) - wn * math.sin(chi)      # wind component right of the course
        if abs(cross) >= V:
            raise ValueError(f"FlightScenario.wind_mps = {sc.wind_mps!r}: cross-wind {abs(cross):.2f} m/s (with the "
                             f"shear and gusts at the start) must be < initial airspeed {V} m/s")
        heading = chi + math.asin(-cross / V)
        tp = trim_point(af, V)
        quat = quat_from_aviation(0.0, tp.alpha_rad, heading)
        qa, va = self._qadr, self._vadr
        d.qpos[qa:qa + 3] = sc.initial_position_m
        d.qpos[qa + 3:qa + 7] = quat
        d.qvel[va:va + 3] = (V * math.sin(heading) + we, V * math.cos(heading) + wn, wu)
        d.qvel[va + 3:va + 6] = 0.0
        d.time = 0.0
        mujoco.mj_forward(self.model, d)
        self.autopilot.reset_to_trim(V)
        z0 = float(sc.initial_position_m[2])
        self.command = Command(airspeed_mps=V, course_rad=chi, altitude_m=z0)

    def spawn_rng(self) -> np.random.Generator:
        """A new Generator from the scenario's SeedSequence (deterministic in call order)."""
        return np.random.default_rng(self.seed_sequence.spawn(1)[0])

    def add_hook(self, name: str, rate_hz: float, callback: Callable[[float, "Runner"], None],
                 phase_s: float = 0.0) -> None:
        """Call ``callback(t_tick_s, runner)`` at t = phase_s + k / rate_hz, k = 0, 1, 2, ...

        Fired after the physics step that reaches or crosses the tick time (ties in
        time: in the order hooks were added); ``runner.pose_at(t_tick_s)`` gives the
        interpolated pose.  A tick at t = 0 fires before the first step.
        """
        if not isinstance(rate_hz, (int, float)) or not math.isfinite(rate_hz) or rate_hz <= 0:
            raise ValueError(f"Runner.add_hook rate_hz = {rate_hz!r}: must be a finite number > 0 Hz")
        if not math.isfinite(phase_s) or phase_s < 0:
            raise ValueError(f"Runner.add_hook phase_s = {phase_s!r}: must be >= 0 s")
        if any(h.name == name for h in self._hooks):
            raise ValueError(f"Runner.add_hook name = {name!r}: already used")
        h = _Hook(name, float(rate_hz), callback, float(phase_s))
        t_now = self.time_s
        if self._started:   # skip ticks already in the past
            h.k = max(0, math.ceil((t_now - h.phase_s) * h.rate_hz - 1e-9))
            h.t_next = h.phase_s + h.k / h.rate_hz
        self._hooks.append(h)
        self._next_hook_t = min(self._next_hook_t, h.t_next)

    def add_pre_step(self, callback: Callable[["Runner"], None]) -> None:
        """Call ``callback(runner)`` before every physics step."""
        self._pre_step.append(callback)

    def site_id(self, name: str) -> int:
        """Id of an airframe site by its unprefixed name (e.g. "radar_nose")."""
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, self.prefix + name)
        if sid < 0:
            raise ValueError(f"Runner.site_id name = {name!r}: no site {self.prefix + name!r} in the model")
        return sid

    # --------------------------------------------------------------- accessors
    @property
    def dt_s(self) -> float:
        return self._dt

    @property
    def time_s(self) -> float:
        return self.n * self._dt

    @property
    def position(self) -> np.ndarray:
        return self.data.qpos[self._qadr:self._qadr + 3].copy()

    @property
    def quaternion(self) -> np.ndarray:
        return self.data.qpos[self._qadr + 3:self._qadr + 7].copy()

    @property
    def velocity(self) -> np.ndarray:
        """World-frame ground velocity [m/s]."""
        return self.data.qvel[self._vadr:self._vadr + 3].copy()

    @property
    def body_rates_flu(self) -> np.ndarray:
        """Body angular velocity, FLU axes [rad/s]."""
        return self.data.qvel[self._vadr + 3:self._vadr + 6].copy()

    @property
    def state(self) -> AircraftState:
        return self._state()

    def _state(self) -> AircraftState:
        qa, va = self._qadr, self._vadr
        x, y, z, qw, qx, qy, qz = self.data.qpos[qa:qa + 7].tolist()
        vx, vy, vz, p, q, r = self.data.qvel[va:va + 6].tolist()
        R = quat_to_rotmat(qw, qx, qy, qz)
        roll, pitch, heading = aviation_from_rotmat(R)
        we, wn, wu = self._wind
        if self.air is None:
            ax, ay, az = vx - we, vy - wn, vz - wu
        else:   # the air data an airspeed probe and vanes would sense: shear, gusts and turbulence included
            g = self.air.sample(self.n, z)
            ax, ay, az = vx - (we + g[0]), vy - (wn + g[1]), vz - (wu + g[2])
        u = R[0] * ax + R[3] * ay + R[6] * az
        v = R[1] * ax + R[4] * ay + R[7] * az
        w = R[2] * ax + R[5] * ay + R[8] * az
        if self.air is not None:
            u, v, w = u - g[3], v - g[4], w - g[5]
        Va, alpha, beta = self.aero.air_data(u, v, w)
        return AircraftState(self.time_s, x, y, z, vx, vy, vz, roll, pitch, heading, p, -q, -r,
                             Va, alpha, beta, math.atan2(vx, vy), math.hypot(vx, vy), (qw, qx, qy, qz))

    def step_endpoints(self) -> tuple[float, float, np.ndarray, np.ndarray]:
        """(t0, t1 [s], free-joint qpos at t0, at t1) of the last physics step: what ``pose_at``
        interpolates, for compiled callers that interpolate themselves. The arrays are the runner's own
        buffers (read only; valid until the next step)."""
        self._keep_start()
        return self._prev_t, self.time_s, self._prev_qpos, self._qpos_view

    def _keep_start(self) -> None:
        if self._prev_n != self.n - 1:     # no hook ran this step: the start pose was not kept
            self._prev_qpos[:] = self._qpos_view
            self._prev_t, self._prev_n = self.time_s, self.n

    def instrument(self, wrap: Callable[[str, Callable], Callable]) -> None:
        """Wrap the per-step stages with ``wrap(name, fn)`` (a stage timer): "aerodynamics" (the wrench),
        "autopilot" (the control step) and "logging". Call before ``run``; the flight then runs in Python."""
        self._instrumented = True
        self._wrench = wrap("aerodynamics", self._wrench)
        self._wrench_air = wrap("aerodynamics", self._wrench_air)
        self._control = wrap("autopilot", self._control)
        self._log = wrap("logging", self._log)

    def pose_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(position [m], quaternion w,x,y,z) at a time within the last physics step: ``pose_floats_at``
        as arrays (position linear, orientation slerp between the step's start and end states; the start
        is kept only while hooks are registered, so without hooks only t_s = time_s is valid)."""
        x, y, z, w, i, j, k = self._interpolate(t_s, "pose_at")
        return np.array((x, y, z)), np.array((w, i, j, k))

    def pose_floats_at(self, t_s: float) -> tuple[float, float, float, float, float, float, float]:
        """``pose_at`` in plain floats, (x, y, z [m], qw, qx, qy, qz), for hooks that fire hundreds of times a
        second (rangefinders), where numpy arrays would cost more than the maths."""
        return self._interpolate(t_s, "pose_floats_at")

    def _interpolate(self, t_s: float, caller: str) -> tuple[float, float, float, float, float, float, float]:
        self._keep_start()
        t0, t1 = self._prev_t, self.time_s
        tol = 1e-9 * max(1.0, t1)
        if not (t0 - tol <= t_s <= t1 + tol):
            raise ValueError(f"Runner.{caller} t_s = {t_s!r}: must lie within the last physics step "
                             f"[{t0}, {t1}] s")
        ax, ay, az, aw, ai, aj, ak = self._prev_qpos.tolist()
        bx, by, bz, bw, bi, bj, bk = self._qpos_view.tolist()
        f = 0.0 if t1 <= t0 else min(1.0, max(0.0, (t_s - t0) / (t1 - t0)))
        x, y, z = ax + f * (bx - ax), ay + f * (by - ay), az + f * (bz - az)
        dot = aw * bw + ai * bi + aj * bj + ak * bk
        if dot < 0.0:
            bw, bi, bj, bk, dot = -bw, -bi, -bj, -bk, -dot
        if dot > 0.9995:
            w, i, j, k = aw + f * (bw - aw), ai + f * (bi - ai), aj + f * (bj - aj), ak + f * (bk - ak)
        else:
            th = math.acos(dot)
            s = math.sin(th)
            c0, c1 = math.sin((1 - f) * th) / s, math.sin(f * th) / s
            w, i, j, k = c0 * aw + c1 * bw, c0 * ai + c1 * bi, c0 * aj + c1 * bj, c0 * ak + c1 * bk
        nq = math.sqrt(w * w + i * i + j * j + k * k)
        return x, y, z, w / nq, i / nq, j / nq, k / nq

    # ------------------------------------------------------------------- loop
    def check_mujoco_warnings(self) -> None:
        """Raise SimulationDiverged if MuJoCo has counted any warning (checked every 10 control periods)."""
        counts = self.data.warning.number
        if counts.any():
            names = [mujoco.mjtWarning(i).name for i in range(len(counts)) if counts[i]]
            raise SimulationDiverged(self.time_s, "MuJoCo warnings", names, "MuJoCo reported a numerical problem")

    def _checks(self, s: AircraftState) -> None:
        t = self.time_s
        vals = (s.x_m, s.y_m, s.z_m, s.vx_mps, s.vy_mps, s.vz_mps, s.p_radps, s.q_radps, s.r_radps)
        if not all(math.isfinite(v) for v in vals):
            raise SimulationDiverged(t, "state", vals, "must be finite")
        rate = math.sqrt(s.p_radps ** 2 + s.q_radps ** 2 + s.r_radps ** 2)
        if rate > 30.0:
            raise SimulationDiverged(t, "body rate |omega| [rad/s]", rate, "must be <= 30 rad/s")
        if s.airspeed_mps > 100.0:
            raise SimulationDiverged(t, "airspeed_mps", s.airspeed_mps, "must be <= 100 m/s")
        self._nchecks += 1
        if self._nchecks % 10 == 0:
            self.check_mujoco_warnings()
        d = self.data
        touching: set[str] = set()
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in self.airframe_geoms or g2 in self.airframe_geoms:
                other = g2 if g1 in self.airframe_geoms else g1
                gname = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, other) or f"geom {other}"
                if other in self._ground_geoms:
                    raise GroundCollision(t, "contact with", gname, "the airframe touched the ground")
                touching.add(gname)
        for gname in sorted(touching - self._touching):   # each contact once, when it begins
            self.contacts.append((t, gname))
        self._touching = touching

    def _control(self) -> AircraftState:
        # MuJoCo resets the data (time back to 0) when it meets a bad state: catch that at once
        if abs(self.data.time - self.n * self._dt) > 1e-6 * max(1.0, self.data.time):
            self.check_mujoco_warnings()
            raise SimulationDiverged(self.time_s, "data.time", float(self.data.time),
                                     f"must equal n dt = {self.time_s}: the MuJoCo data was reset")
        s = self._state()
        self._checks(s)
        t = self.time_s
        sched = self._schedule
        while self._sched_i < len(sched) and sched[self._sched_i][0] <= t + 1e-9:
            self.command = sched[self._sched_i][1]
            self._sched_i += 1
        self.autopilot.update(s, self.command)
        self._sync_controls()
        return s

    def _sync_controls(self) -> None:
        ap, c = self.autopilot, self._controls
        c[0], c[1], c[2], c[3] = ap.elevator, ap.aileron, ap.rudder, ap.throttle

    def _log(self, s: AircraftState) -> None:
        ap = self.autopilot
        rr, _, _ = euler_rates(s.roll_rad, s.pitch_rad, s.p_radps, s.q_radps, s.r_radps)
        self.log.append((
            s.t_s, s.x_m, s.y_m, s.z_m, s.vx_mps, s.vy_mps, s.vz_mps,
            s.roll_rad * _DEG, s.pitch_rad * _DEG, s.heading_rad * _DEG,
            s.airspeed_mps, s.alpha_rad * _DEG, s.beta_rad * _DEG, ap.bank_cmd * _DEG, ap.course_cmd * _DEG,
            s.course_rad * _DEG, rr * _DEG, s.p_radps * _DEG, s.q_radps * _DEG, s.r_radps * _DEG,
            ap.throttle, ap.elevator * _DEG, ap.aileron * _DEG, ap.rudder * _DEG,
            ap.altitude_cmd, ap.climb_cmd, ap.airspeed_cmd, ap.bank_demand * _DEG))

    def _fire_hooks(self) -> None:
        """Call every hook whose tick fell in the last step, in (tick time, order added) order."""
        t_lim = self.n * self._dt + 1e-9 * self._dt
        due, nxt = [], math.inf
        for order, h in enumerate(self._hooks):
            tn = h.t_next
            if tn <= t_lim:
                k, ph, rate = h.k, h.phase_s, h.rate_hz
                while tn <= t_lim:
                    due.append((tn, order, h))
                    k += 1
                    tn = ph + k / rate
                h.k, h.t_next = k, tn
            if tn < nxt:
                nxt = tn
        self._next_hook_t = nxt  # a hook added by a callback lowers it (add_hook)
        if len(due) > 1:
            due.sort(key=_due_order)
        for t_k, _, h in due:
            h.callback(t_k, self)

    def _start(self) -> None:
        self._started = True
        if self._next_hook_t <= 1e-9 * self._dt:
            self._fire_hooks()
        self._log(self._control())

    def step(self) -> None:
        """Advance one physics step (and whatever control, hooks and logging fall due)."""
        if not self._started:
            self._start()
        self._advance(self.n + 1)

    def run(self, duration_s: float | None = None) -> TrajectoryLog:
        """Step until ``duration_s`` (default: the scenario's) has elapsed since t = 0; returns the log."""
        end = self.scenario.duration_s if duration_s is None else float(duration_s)
        n_end = int(round(end / self._dt))
        if not self._started:
            self._start()
        self._advance(n_end)
        self.check_mujoco_warnings()
        return self.log

    def _advance(self, n_end: int) -> None:
        """The physics loop: pre-step callbacks, the airframe wrench (``uavsim.flight.aero_kernel``), mj_step,
        then whatever hooks, control and logging fall due (in ``uavsim.flight.loop_kernel`` where it can)."""
        if compiled_loops.eligible(self):
            return compiled_loops.fly(self, n_end)
        model, data = self.model, self.data
        qpos, qvel, xf = self._qpos_view, self._qvel_view, self._xfrc
        wrench, consts, controls = self._wrench, self._consts, self._controls
        air = self.air   # the moving air's table holds a block of steps at a time (uavsim.flight.air)
        if air is not None:
            wrench_air, consts_air, n_next = self._wrench_air, self._consts_air, -1
        self._sync_controls()  # the autopilot's surfaces may have been set from outside between calls
        zmin = self.scenario.min_altitude_m
        mj_step = mujoco.mj_step
        ctrl_every, log_every = self._ctrl_every, self._log_every
        pre = self._pre_step
        hooks = self._hooks
        dt = self._dt
        prev = self._prev_qpos
        opt = model.opt
        flags_on = int(opt.disableflags)
        flags_off = flags_on | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        gate = self.contact_gate if flags_on != flags_off else None
        if gate is not None:
            possible, g_r, g_s, g_p, g_m, mocap_pos = contact_possible, gate.radius_m, gate.boxes, gate.planes, \
                gate.mocap, data.mocap_pos
        contacts_on = True
        try:
            while self.n < n_end:
                for cb in pre:
                    cb(self)
                if air is None:
                    z = wrench(qpos, qvel, consts, controls, xf)
                else:
                    if self.n >= n_next:
                        table, n0, n_next = air.block(self.n)
                    z = wrench_air(qpos, qvel, consts_air, controls, xf, table, self.n - n0)
                if z < zmin:
                    raise GroundCollision(self.time_s, "z_m", z, f"below min_altitude_m = {zmin} m")
                if gate is not None and possible(qpos, g_r, g_s, g_p, g_m, mocap_pos) != contacts_on:
                    contacts_on = not contacts_on
                    opt.disableflags = flags_on if contacts_on else flags_off
                    if not contacts_on:
                        self.contact_gate.n_closed += 1
                if hooks:
                    prev[:] = qpos
                    self._prev_t = self.n * dt
                    self._prev_n = self.n
                mj_step(model, data)
                n = self.n = self.n + 1
                if data.time < (n - 0.5) * dt:  # MuJoCo met a bad state and reset the data: stop here
                    self._control()  # raises SimulationDiverged with MuJoCo's warning
                if n * dt >= self._next_hook_t - 1e-9 * dt:
                    self._fire_hooks()
                s = None
                if n % ctrl_every == 0:
                    s = self._control()
                if n % log_every == 0:
                    self._log(s if s is not None else self._state())
        finally:
            opt.disableflags = flags_on

    def write_csv(self, out_dir) -> "Path":
        """Write ``out_dir/trajectory.csv``; returns its path."""
        return self.log.write_csv(out_dir)


compiled_loops.register_runner(Runner)
