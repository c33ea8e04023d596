"""Driving ``uavsim.flight.loop_kernel.advance`` from a Runner: which flights it can fly, and the Python
side of each return (hooks, the controls Python must run, the collision-stage switch, the errors).

The kernel flies what ``Runner._advance`` (the reference) flies, step for step and bit for bit, when
the flight is in constant wind (no ``[wind]`` moving air), its pre-step callbacks are at most one
straight-line mocap motion (a callable with a ``linear_motion`` attribute ``(lo, hi, A, V)``: mocap
bodies lo..hi-1 at A + V t, as ``uavsim.encounter.components.mover_update`` builds) and the runner is not
instrumented with stage timers. Otherwise, or with ``UAVSIM_LOOP=python`` (or
``Runner(compiled_loop=False)``), the reference runs. Neither choice enters any scenario or its hash.

While the kernel runs, the autopilot's state lives in a float64 vector (``flight_math.AP_FIELDS``); the
``Autopilot`` object is brought up to date before Python runs a control tick and when the flight
returns, and read back after.
"""

from __future__ import annotations

import importlib
import math
import os
import re

import mujoco
import numpy as np

from uavsim import fastpath
from uavsim.flight import aero_kernel, body_rays, contact_gate
from uavsim.flight.errors import GroundCollision
from uavsim.flight.flight_math import AP_FIELDS, N_AP, pack_command
from uavsim.flight.loop_kernel import CONTROL, DONE, GATE, GROUND, HOOKS, WARNED, FSlot, Slot, advance, mj_step_address

__all__ = ["eligible", "fly", "default_on"]


def default_on() -> bool:
    """The compiled loop unless ``UAVSIM_LOOP=python`` (read at each Runner's construction)."""
    v = os.environ.get("UAVSIM_LOOP", "compiled").strip().lower()
    if v not in ("compiled", "python"):
        raise ValueError(f"UAVSIM_LOOP = {v!r}: must be 'compiled' or 'python'")
    return v == "compiled"


def eligible(runner) -> bool:
    """Whether the kernel can fly this runner's steps (see the module docstring) and its self-check passed."""
    if not runner.compiled_loop or runner.air is not None or getattr(runner, "_instrumented", False):
        return False
    if not FAST.is_on():
        return False
    pre = runner._pre_step
    return len(pre) == 0 or (len(pre) == 1 and getattr(pre[0], "linear_motion", None) is not None)


class _Buffers:
    """The arrays the kernel reads and writes, kept alive with the addresses in ``st``."""

    def __init__(self, runner) -> None:
        r, m, d = runner, runner.model, runner.data
        st = self.st = np.zeros(Slot.SIZE, dtype=np.int64)
        self.f = np.zeros(FSlot.SIZE)
        self.ap = np.zeros(N_AP)
        self.ap_k = np.array((*r.autopilot._k, r._tk, r.airframe.k_motor_mps, r.autopilot.dt_s), dtype=np.float64)
        self.cmd = np.zeros(5)
        self.warn = d.warning.number   # a view into mjData: int32 counts, every 8 bytes (after lastinfo)
        if self.warn.dtype != np.int32 or self.warn.strides != (8,) or \
                d.warning.lastinfo.ctypes.data != self.warn.ctypes.data - 4:
            raise RuntimeError("MjData.warning is not (int32 lastinfo, int32 number) pairs: the kernel cannot watch it")
        self.mocap_pos = d.mocap_pos
        if r._pre_step:
            lo, hi, A, V = r._pre_step[0].linear_motion
            self.A, self.V = np.ascontiguousarray(A, dtype=np.float64), np.ascontiguousarray(V, dtype=np.float64)
            if self.A.shape != (hi - lo, 3) or self.V.shape != (hi - lo, 3):
                raise ValueError(f"linear_motion: A {self.A.shape}, V {self.V.shape}: must be ({hi - lo}, 3)")
            st[Slot.MOCAP_LO], st[Slot.N_MOVERS] = lo, hi - lo
        else:
            self.A = self.V = np.zeros((0, 3))
        gate = r.contact_gate
        self.boxes = np.ascontiguousarray(gate.boxes if gate else np.zeros((0, 16)))
        self.planes = np.ascontiguousarray(gate.planes if gate else np.zeros((0, 7)))
        self.gmocap = np.ascontiguousarray(gate.mocap if gate else np.zeros((0, 2)))
        for a in (r._qpos_view, r._qvel_view, r._xfrc, r._consts, r._controls, r._prev_qpos, self.mocap_pos):
            if a.dtype != np.float64 or not a.flags["C_CONTIGUOUS"]:
                raise RuntimeError("a runner buffer is not contiguous float64: the kernel cannot use it")
        st[Slot.N_BOXES], st[Slot.N_PLANES], st[Slot.N_GMOCAP] = len(self.boxes), len(self.planes), len(self.gmocap)
        st[Slot.N_WARN], st[Slot.N_MOCAP] = len(self.warn), len(self.mocap_pos)
        st[Slot.CTRL_EVERY], st[Slot.LOG_EVERY] = r._ctrl_every, r._log_every
        st[Slot.MODEL], st[Slot.DATA], st[Slot.MJ_STEP] = m._address, d._address, mj_step_address()
        for slot, a in ((Slot.QPOS, r._qpos_view), (Slot.QVEL, r._qvel_view), (Slot.XFRC, r._xfrc),
                        (Slot.CONSTS, r._consts), (Slot.CONTROLS, r._controls), (Slot.MOCAP_POS, self.mocap_pos),
                        (Slot.MOVE_A, self.A), (Slot.MOVE_V, self.V), (Slot.BOXES, self.boxes),
                        (Slot.PLANES, self.planes), (Slot.GMOCAP, self.gmocap), (Slot.WARN, d.warning.lastinfo),
                        (Slot.AP, self.ap), (Slot.AP_K, self.ap_k), (Slot.CMD, self.cmd), (Slot.PREV, r._prev_qpos),
                        (Slot.FLOATS, self.f)):
            st[slot] = a.ctypes.data
        f = self.f
        f[FSlot.DT], f[FSlot.ZMIN] = r._dt, r.scenario.min_altitude_m
        f[FSlot.GATE_R] = gate.radius_m if gate else 0.0
        f[FSlot.WIND_E], f[FSlot.WIND_N], f[FSlot.WIND_U] = r._wind
        self.packed_command = None
        self.quiet_hook = None   # the hook whose empty ticks the kernel runs (``quiet_test``), set by ``fly``
        self.miss_rows = None   # its miss sink's rows callback (``quiet_test["miss_rows"]``), if it has one
        self.miss_block = np.zeros((0, 1))
        self.radar_tick = None   # the radar hook's compiled tick (``_radar_hook``)


_MISS_ROWS = 4096   # quiet laser ticks the kernel keeps for a miss sink between two returns to Python


def _quiet_hook(runner, b: _Buffers):
    """The first hook whose callback carries a ``quiet_test`` (``sensors.devices.laser_group.LaserGroupHook``),
    its geometry in ``st``; None if there is none."""
    st = b.st
    for h in runner._hooks:
        q = getattr(h.callback, "quiet_test", None)
        if not isinstance(q, dict) or "lasers" not in q:   # (a hook object as the callback: its method)
            continue
        if b.quiet_hook is not h:
            b.quiet_hook, b.quiet = h, {k: np.ascontiguousarray(q[k], dtype=np.float64)
                                        for k in ("lasers", "planes", "spheres", "boxes", "movers")}
            arrs = b.quiet
            b.quiet["rot"], b.quiet["rays"] = np.zeros(9), np.zeros((len(arrs["lasers"]), 6))
            if arrs["lasers"].shape[1:] != (8,) or arrs["planes"].shape[1:] != (6,) or \
                    arrs["spheres"].shape[1:] != (4,) or arrs["boxes"].shape[1:] != (15,) or \
                    arrs["movers"].shape[1:] != (7,):
                raise ValueError(f"hook {h.name!r}: quiet_test arrays of the wrong shape")
            for slot, k in ((Slot.L_TABLE, "lasers"), (Slot.L_PLANES, "planes"), (Slot.L_SPHERES, "spheres"),
                            (Slot.L_BOXES, "boxes"), (Slot.L_MOVERS, "movers"), (Slot.L_ROT, "rot"),
                            (Slot.L_RAYS, "rays")):
                st[slot] = arrs[k].ctypes.data
            st[Slot.N_LASERS], st[Slot.N_LPLANES] = len(arrs["lasers"]), len(arrs["planes"])
            st[Slot.N_LSPHERES], st[Slot.N_LMOVERS] = len(arrs["spheres"]), len(arrs["movers"])
            st[Slot.N_LBOXES] = len(arrs["boxes"])
            st[Slot.L_CULL] = 1 if q["cull"] else 0
            b.f[FSlot.L_PHASE], b.f[FSlot.L_RATE] = h.phase_s, h.rate_hz
            st[Slot.L_ORDER] = runner._hooks.index(h)
            b.miss_rows = q.get("miss_rows")   # a miss sink's: the quiet ticks' rays, a row per tick
            st[Slot.L_MISS_CAP] = st[Slot.L_MISS_N] = 0
            if b.miss_rows is not None:
                members = int(q["members"])
                b.miss_block = np.zeros((_MISS_ROWS, 1 + 6 * members))
                st[Slot.L_MISS_BUF], st[Slot.L_MISS_CAP] = b.miss_block.ctypes.data, _MISS_ROWS
                st[Slot.L_MISS_MEM] = members
        st[Slot.L_ON] = 1
        return h
    st[Slot.L_ON] = 0
    return None


def _radar_hook(runner, b: _Buffers):
    """The first hook whose callback carries a radar's ``quiet_test`` (``sensors.devices.base.SensorHook``):
    (hook, its test); None if there is none. Whether the test may be used is asked at each entry into the
    kernel (``_radar_ready``): the radar's compiled update must be on and its buffers built."""
    for h in runner._hooks:
        q = getattr(h.callback, "quiet_test", None)
        if isinstance(q, dict) and "radar" in q:
            b.radar_buf, b.radar_obs = np.zeros(26), None   # mount (1, 8), par (3), rot (9), rays (1, 6): R_BUF
            b.radar_buf[0:8] = q["mount"]
            b.st[Slot.R_BUF] = b.radar_buf.ctypes.data
            b.f[FSlot.R_PHASE], b.f[FSlot.R_RATE] = h.phase_s, h.rate_hz
            # a compiled tick (``q["compiled_tick"]``: ready() -> its address, or 0 while it may not run; args,
            # its argument block; sync(), Python's part of the ticks it did, called first at each return)
            b.st[Slot.R_ORDER], b.st[Slot.R_TICK] = runner._hooks.index(h), 0
            b.radar_tick = q.get("compiled_tick")
            if b.radar_tick is not None:
                b.st[Slot.R_TICK_ARG] = b.radar_tick.args.ctypes.data
            return h, q
    b.st[Slot.R_ON] = 0
    b.radar_tick = None
    return None


def _radar_ready(rq, b: _Buffers) -> bool:
    """Point the kernel at the radar's obstacle table if its quiet test may be used now (``st[R_ON]``)."""
    g = rq[1]["radar"]()
    st = b.st
    if g is None:
        st[Slot.R_ON] = 0
        return False
    obs, par = g
    if obs is not b.radar_obs:   # (the radar keeps one table per world)
        if obs.dtype != np.float64 or not obs.flags["C_CONTIGUOUS"] or obs.ndim != 2 or obs.shape[1] != 11:
            raise ValueError(f"hook {rq[0].name!r}: the radar's obstacle table must be contiguous float64 (n, 11)")
        b.radar_obs = obs   # kept alive with its address
        b.radar_buf[8:11] = par[0:3]
        st[Slot.R_OBS], st[Slot.N_ROBS] = obs.ctypes.data, len(obs)
    st[Slot.R_ON] = 1
    return True


def _ap_to_object(ap: np.ndarray, autopilot) -> None:
    for name, v in zip(AP_FIELDS, ap.tolist()):
        setattr(autopilot, name, v)


def _object_to_ap(autopilot, ap: np.ndarray) -> None:
    ap[:] = [getattr(autopilot, name) for name in AP_FIELDS]


def _python_control(runner, b: _Buffers, n: int) -> None:
    """Step n's control and log ticks (those due) by the reference, the autopilot synced both ways."""
    st = b.st
    _ap_to_object(b.ap, runner.autopilot)
    runner._nchecks = int(st[Slot.NCHECKS])
    try:
        s = runner._control() if n % runner._ctrl_every == 0 else None
        if n % runner._log_every == 0:
            runner._log(s if s is not None else runner._state())
    finally:
        _object_to_ap(runner.autopilot, b.ap)
        st[Slot.NCHECKS] = runner._nchecks


def fly(runner, n_end: int) -> None:
    """``Runner._advance(n_end)`` through the kernel (the runner checked ``eligible``)."""
    b = getattr(runner, "_loop_buffers", None)
    if b is None:
        b = runner._loop_buffers = _Buffers(runner)
    st, f = b.st, b.f
    r, opt, log = runner, runner.model.opt, runner.log
    runner._sync_controls()
    _object_to_ap(runner.autopilot, b.ap)
    flags_on = int(opt.disableflags)
    flags_off = flags_on | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    st[Slot.HAS_GATE] = 1 if (runner.contact_gate is not None and flags_on != flags_off) else 0
    st[Slot.CONTACTS_ON] = 0 if flags_on == flags_off else 1   # the model's own flags may have contacts off
    st[Slot.NCHECKS] = runner._nchecks
    st[Slot.WARN_SUM] = int(b.warn.sum())
    st[Slot.N_END] = n_end
    st[Slot.RESUME] = 0
    dt = r._dt
    # room for every row up to n_end (the log doubles as TrajectoryLog.append would)
    need = len(log) + (n_end - r.n) // r._log_every + 2
    while log._data.shape[0] < need:
        log._data = np.concatenate([log._data, np.empty_like(log._data)])
    st[Slot.LOG] = log._data.ctypes.data
    sched = r._schedule
    qh = _quiet_hook(r, b)
    rq = _radar_hook(r, b)
    hooks = r._hooks
    n_hooks = -1
    S_N, S_LOG_N, S_N_CTRL, S_L_SKIPPED, S_R_SKIPPED = Slot.N, Slot.LOG_N, Slot.N_CTRL, Slot.L_SKIPPED, Slot.R_SKIPPED
    sv, fv = memoryview(st), memoryview(f)   # (element access in plain ints and floats: cheaper than numpy's)
    try:
        while True:
            if r.command is not b.packed_command:
                pack_command(r.command, b.cmd)
                b.packed_command = r.command
            if len(hooks) != n_hooks:   # (a hook's callback may add hooks) the other hooks, without the quiet ones
                n_hooks = len(hooks)
                others = [h for h in hooks if h is not qh]
                others_r = [h for h in others if rq is None or h is not rq[0]]
                order = {id(h): i for i, h in enumerate(hooks)}
                sv[Slot.HAS_HOOKS] = has_hooks = 1 if hooks else 0
                free = qh.callback.quiet_test.get("order_free", ()) if qh is not None and b.miss_rows is not None \
                    else ()
                ordered = [h for h in others if h.name not in free]   # (the miss rows' order with them matters)
            rh = rq[0] if rq is not None and _radar_ready(rq, b) else None
            if qh is None and rh is None:
                fv[FSlot.NEXT_HOOK_T] = r._next_hook_t
            else:   # the other hooks' next tick (the first in order of those due then); the quiet hooks' schedules
                nxt, o_nxt = math.inf, len(hooks)
                for h in (others if rh is None else others_r):
                    if h.t_next < nxt:
                        nxt, o_nxt = h.t_next, order[id(h)]
                fv[FSlot.NEXT_HOOK_T] = nxt
                sv[Slot.NEXT_ORDER] = o_nxt
                if qh is not None:
                    sv[Slot.L_K], fv[FSlot.L_T] = qh.k, qh.t_next
                    if b.miss_rows is not None:   # (the hooks a miss sink's rows keep their order with)
                        fv[FSlot.NEXT_ORDERED_T] = min((h.t_next for h in ordered), default=math.inf)
                if rh is not None:
                    sv[Slot.R_K], fv[FSlot.R_T] = rh.k, rh.t_next
                    sv[Slot.R_TICK] = b.radar_tick.ready() if b.radar_tick is not None else 0
                skipped0, r_skipped0 = sv[S_L_SKIPPED], sv[S_R_SKIPPED]
            fv[FSlot.NEXT_SCHED_T] = sched[r._sched_i][0] if r._sched_i < len(sched) else math.inf
            sv[S_N] = n0 = r.n
            sv[S_LOG_N] = log._n
            ctrl0 = sv[S_N_CTRL]
            status = advance(st)
            n = r.n = sv[S_N]
            log._n = sv[S_LOG_N]
            if sv[S_N_CTRL] != ctrl0:
                r._touching = set()   # the compiled control ticks had the collision stage off: no contacts
            if has_hooks and n > n0:
                r._prev_t, r._prev_n = (n - 1) * dt, n - 1
            if qh is not None or rh is not None:
                moved = False
                if qh is not None:
                    k = sv[S_L_SKIPPED] - skipped0
                    if k:
                        qh.k, qh.t_next = sv[Slot.L_K], fv[FSlot.L_T]
                        qh.callback.quiet_test["skipped"](k)
                        moved = True
                    m = sv[Slot.L_MISS_N]
                    if m:   # before anything else Python does: the reference's order
                        sv[Slot.L_MISS_N] = 0
                        b.miss_rows(b.miss_block[:m].copy())
                if rh is not None:
                    k = sv[S_R_SKIPPED] - r_skipped0
                    if k:
                        rh.k, rh.t_next = sv[Slot.R_K], fv[FSlot.R_T]
                        rh.callback.quiet_test["skipped"](k)
                        moved = True
                        if sv[Slot.R_TICK]:   # the compiled tick's detections: Python's bookkeeping of them
                            b.radar_tick.sync()
                if moved:
                    r._next_hook_t = min(h.t_next for h in hooks)
            if status == DONE:
                return
            if status == GATE:
                on = sv[Slot.CONTACTS_ON] == 0
                sv[Slot.CONTACTS_ON] = 1 if on else 0
                opt.disableflags = flags_on if on else flags_off
                if not on:
                    runner.contact_gate.n_closed += 1
            elif status == GROUND:
                z = float(r._qpos_view[2])
                zmin = r.scenario.min_altitude_m
                raise GroundCollision(r.time_s, "z_m", z, f"below min_altitude_m = {zmin} m")
            elif status == WARNED:   # the reference's post-step, all in Python
                if r.data.time < (n - 0.5) * dt:   # MuJoCo reset the data
                    _ap_to_object(b.ap, r.autopilot)
                    r._nchecks = int(sv[Slot.NCHECKS])
                    r._control()   # raises SimulationDiverged with MuJoCo's warning
                if n * dt >= r._next_hook_t - 1e-9 * dt:
                    r._fire_hooks()
                _python_control(r, b, n)
            elif status == HOOKS:
                r._fire_hooks()
                sv[Slot.RESUME] = 1
            elif status == CONTROL:
                _python_control(r, b, n)
            else:
                raise RuntimeError(f"loop_kernel.advance returned status {status!r}")
    finally:
        opt.disableflags = flags_on
        _ap_to_object(b.ap, runner.autopilot)
        runner._nchecks = int(st[Slot.NCHECKS])


_RUNNER: list = []


def register_runner(runner_class) -> None:
    """uavsim.flight.runner hands its Runner over for the probe flight of ``_check`` (the runner imports
    this module, so this module may not import it)."""
    _RUNNER[:] = [runner_class]


def _check() -> str | None:
    """None if the kernel may fly here: its compiled parts' own self-checks pass, the installed header declares
    ``mj_step`` as the kernel calls it, and a probe flight (a schedule, a hook, a planner's command) flown
    by the kernel is the reference's bit for bit."""
    for fam in (aero_kernel.FAST, contact_gate.FAST, body_rays.FAST):
        if not fam.is_on():
            return f"the {fam.name!r} kernels it runs are off ({fam.state})"
    header = os.path.join(os.path.dirname(mujoco.__file__), "include", "mujoco", "mujoco.h")
    try:
        text = open(header, encoding="utf-8", errors="replace").read()
    except OSError:
        return f"MuJoCo {mujoco.__version__}'s header {header} is not installed: mj_step's signature cannot be confirmed"
    if not re.search(r"MJAPI\s+void\s+mj_step\s*\(\s*const\s+mjModel\s*\*\s*\w*\s*,\s*mjData\s*\*\s*\w*\s*\)\s*;", text):
        return f"MuJoCo {mujoco.__version__} does not declare void mj_step(const mjModel*, mjData*)"
    from uavsim.flight.command import Command
    from uavsim.flight.flight_scenario import FlightScenario

    if not _RUNNER:  # the runner registers itself on import (it imports this module: no static import back)
        importlib.import_module("uavsim.flight.runner")
    Runner = _RUNNER[0]

    sc = FlightScenario(duration_s=1.5, wind_mps=(1.0, -0.5, 0.0), commands=(
        (0.3, Command(airspeed_mps=13.0, course_rad=0.8, altitude_m=103.0)),))
    logs = []
    for compiled in (False, True):
        r = Runner(sc, compiled_loop=False)
        r.add_hook("planner", 3.0, lambda t, run: setattr(run, "command", Command(
            airspeed_mps=12.0, turn_rate_radps=-0.1 * t, climb_rate_mps=0.3)) if t > 0.6 else None)
        r._start()
        if compiled:
            fly(r, int(round(sc.duration_s / r.dt_s)))
        else:
            r._advance(int(round(sc.duration_s / r.dt_s)))
        logs.append(r.log.array.copy())
    if logs[0].shape != logs[1].shape or not np.array_equal(logs[0], logs[1], equal_nan=True):
        return "a probe flight through the kernel differs from the Python loop's"
    return None


FAST = fastpath.register(
    "compiled_loop", "the runner's physics loop (mover, wrench, gate, mj_step, state, checks, autopilot, log) in one "
    "compiled call", "the runner's Python loop", _check, lazy=True)
