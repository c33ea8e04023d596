"""The runner's physics loop in one compiled call: steps run in numba, Python only where it is needed.

``advance(st)`` does what ``Runner._advance`` does per physics step (the readable reference) for as
many steps as it can: the straight-line motion of the mocap obstacles, the airframe wrench
(``uavsim.flight.aero_kernel``), the contact gate's test, the pose kept for hook interpolation,
``mj_step`` (MuJoCo's C function, called at its address on the bindings' model and data, as
``sensors.devices.mjc`` does for the ray casts), and at the control and log ticks the state, the
numeric checks, the autopilot and the log row (``uavsim.flight.flight_math``, the reference's
floating-point order). It returns to Python, with a status, when Python must act:

=============  ========================================================================================
``DONE``        step ``n_end`` done
``GATE``        before a step: the contact gate's answer changed (Python switches the collision stage)
``GROUND``      before a step: z below the minimum altitude (Python raises ``GroundCollision``)
``WARNED``      after ``mj_step``: MuJoCo counted a warning (Python finishes the step: its checks raise)
``HOOKS``       after ``mj_step``: hook ticks are due (Python fires them, then resumes the step here); the
                ticks of a hook with a *quiet test* that would see nothing (a laser group whose rays, fixed
                to the airframe, reach no bounding volume; a radar whose cull leaves no candidate) are
                counted here instead, and so are a radar's ticks its *compiled tick* completes (a C
                function the hook gives: the encounter's radar-and-tracker tick,
                ``uavsim.encounter.radar_tick``) when they come before every tick due in Python
``CONTROL``     at a control tick Python must run: contacts possible (the contact scan), the 10th check
                with MuJoCo's warning counts nonzero (Python raises), a scheduled command, or a numeric
                check failed (Python raises)
=============  ========================================================================================

Everything is passed as one int64 vector ``st`` (``Slot``): counters, flags and the addresses of the
buffers (numpy arrays the runner keeps alive), so that one call costs about a microsecond of
dispatch. ``Runner(compiled_loop=...)`` selects it; ``tests/flight/test_loop_kernel.py`` checks it
against the reference bit for bit.
"""

from __future__ import annotations

import ctypes
import glob
import math
import os

import mujoco
import numba
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from uavsim.flight.aero_kernel import airframe_wrench
from uavsim.flight.body_rays import laser_tick_geometry, radar_quiet
from uavsim.flight.contact_gate import contact_possible
from uavsim.flight.flight_math import autopilot_update, log_row, state

DONE, GATE, GROUND, WARNED, HOOKS, CONTROL = 1, 2, 3, 4, 5, 6


class Slot:
    """Indices into ``st``."""
    N, N_END, LOG_N, NCHECKS, CTRL_EVERY, LOG_EVERY, CONTACTS_ON, HAS_HOOKS, HAS_GATE, RESUME = range(10)
    N_CTRL, N_MOVERS, MOCAP_LO, WARN_SUM, STATUS, N_BOXES, N_PLANES, N_GMOCAP, LOG_CAP, N_WARN = range(10, 20)
    N_MOCAP = 20
    # a hook with a quiet test (rays fixed to the airframe, uavsim.flight.body_rays): its schedule and geometry
    L_ON, L_K, L_SKIPPED, N_LASERS, N_LPLANES, N_LSPHERES, N_LMOVERS, L_CULL = range(21, 29)
    # addresses
    MODEL, DATA, MJ_STEP, QPOS, QVEL, XFRC, CONSTS, CONTROLS, MOCAP_POS, MOVE_A, MOVE_V = range(30, 41)
    BOXES, PLANES, GMOCAP, WARN, AP, AP_K, CMD, LOG, PREV, FLOATS = range(41, 51)
    L_TABLE, L_PLANES, L_SPHERES, L_MOVERS, L_ROT, L_RAYS = range(51, 57)
    # a radar hook with a quiet test (uavsim.flight.body_rays.radar_quiet): on, tick index, ticks counted here,
    # obstacles, the address of its obstacle table (n, 11) and of its float block (mount 8, par 3, rot 9, rays 6)
    R_ON, R_K, R_SKIPPED, N_ROBS, R_OBS, R_BUF = range(57, 63)
    L_BOXES, N_LBOXES = range(63, 65)   # the laser hook's static boxes (body_rays.segment_may_hit)
    # the laser hook's miss rows (a miss sink, ``LaserGroupHook.quiet_test``): the address of a float64 block
    # (capacity, 1 + 6 members), its capacity (0: no rows kept), the rows written, the members
    L_MISS_BUF, L_MISS_CAP, L_MISS_N, L_MISS_MEM = range(65, 69)
    # the radar hook's compiled tick (0: none) and its argument block's address; the hooks' order indices
    # (Runner._fire_hooks' tie-break) of the radar, the laser hook and the other hook due next
    R_TICK, R_TICK_ARG, R_ORDER, L_ORDER, NEXT_ORDER = range(69, 74)
    SIZE = 76


class FSlot:
    """Indices into the float64 vector at ``st[Slot.FLOATS]``."""
    DT, NEXT_HOOK_T, NEXT_SCHED_T, ZMIN, GATE_R, WIND_E, WIND_N, WIND_U, L_T, L_PHASE, L_RATE = range(11)
    R_T, R_PHASE, R_RATE = range(11, 14)
    NEXT_ORDERED_T = 14   # the next tick of the other hooks a laser miss sink's rows must keep their order with
    SIZE = 16


# the slots as module constants (numba freezes global ints; it does not read class attributes)
_S_AP = Slot.AP
_S_AP_K = Slot.AP_K
_S_BOXES = Slot.BOXES
_S_CMD = Slot.CMD
_S_CONSTS = Slot.CONSTS
_S_CONTACTS_ON = Slot.CONTACTS_ON
_S_CONTROLS = Slot.CONTROLS
_S_CTRL_EVERY = Slot.CTRL_EVERY
_S_DATA = Slot.DATA
_S_FLOATS = Slot.FLOATS
_S_GMOCAP = Slot.GMOCAP
_S_HAS_GATE = Slot.HAS_GATE
_S_HAS_HOOKS = Slot.HAS_HOOKS
_S_LOG = Slot.LOG
_S_LOG_EVERY = Slot.LOG_EVERY
_S_LOG_N = Slot.LOG_N
_S_MJ_STEP = Slot.MJ_STEP
_S_MOCAP_LO = Slot.MOCAP_LO
_S_MOCAP_POS = Slot.MOCAP_POS
_S_MODEL = Slot.MODEL
_S_MOVE_A = Slot.MOVE_A
_S_MOVE_V = Slot.MOVE_V
_S_N = Slot.N
_S_NCHECKS = Slot.NCHECKS
_S_N_BOXES = Slot.N_BOXES
_S_N_CTRL = Slot.N_CTRL
_S_N_END = Slot.N_END
_S_N_GMOCAP = Slot.N_GMOCAP
_S_N_MOCAP = Slot.N_MOCAP
_S_N_MOVERS = Slot.N_MOVERS
_S_N_PLANES = Slot.N_PLANES
_S_N_WARN = Slot.N_WARN
_S_PLANES = Slot.PLANES
_S_PREV = Slot.PREV
_S_QPOS = Slot.QPOS
_S_QVEL = Slot.QVEL
_S_RESUME = Slot.RESUME
_S_WARN = Slot.WARN
_S_WARN_SUM = Slot.WARN_SUM
_S_XFRC = Slot.XFRC
_F_DT = FSlot.DT
_F_GATE_R = FSlot.GATE_R
_F_NEXT_HOOK_T = FSlot.NEXT_HOOK_T
_F_NEXT_SCHED_T = FSlot.NEXT_SCHED_T
_F_WIND_E = FSlot.WIND_E
_F_WIND_N = FSlot.WIND_N
_F_WIND_U = FSlot.WIND_U
_F_ZMIN = FSlot.ZMIN

_S_L_ON = Slot.L_ON
_S_L_K = Slot.L_K
_S_L_SKIPPED = Slot.L_SKIPPED
_S_N_LASERS = Slot.N_LASERS
_S_N_LPLANES = Slot.N_LPLANES
_S_N_LSPHERES = Slot.N_LSPHERES
_S_N_LMOVERS = Slot.N_LMOVERS
_S_L_CULL = Slot.L_CULL
_S_L_TABLE = Slot.L_TABLE
_S_L_PLANES = Slot.L_PLANES
_S_L_SPHERES = Slot.L_SPHERES
_S_L_MOVERS = Slot.L_MOVERS
_S_L_ROT = Slot.L_ROT
_S_L_RAYS = Slot.L_RAYS
_F_L_T = FSlot.L_T
_F_L_PHASE = FSlot.L_PHASE
_F_L_RATE = FSlot.L_RATE
_S_R_ON = Slot.R_ON
_S_R_K = Slot.R_K
_S_R_SKIPPED = Slot.R_SKIPPED
_S_N_ROBS = Slot.N_ROBS
_S_R_OBS = Slot.R_OBS
_S_R_BUF = Slot.R_BUF
_S_L_BOXES = Slot.L_BOXES
_S_N_LBOXES = Slot.N_LBOXES
_S_L_MISS_BUF = Slot.L_MISS_BUF
_S_L_MISS_CAP = Slot.L_MISS_CAP
_S_L_MISS_N = Slot.L_MISS_N
_S_L_MISS_MEM = Slot.L_MISS_MEM
_S_R_TICK = Slot.R_TICK
_S_R_TICK_ARG = Slot.R_TICK_ARG
_S_R_ORDER = Slot.R_ORDER
_S_L_ORDER = Slot.L_ORDER
_S_NEXT_ORDER = Slot.NEXT_ORDER
_F_R_T = FSlot.R_T
_F_R_PHASE = FSlot.R_PHASE
_F_R_RATE = FSlot.R_RATE
_F_SIZE = FSlot.SIZE
_F_NEXT_ORDERED_T = FSlot.NEXT_ORDERED_T

_I8P = ir.IntType(8).as_pointer()


@intrinsic
def _f64p(typingctx, addr):
    sig = types.CPointer(types.float64)(addr)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.DoubleType().as_pointer())

    return sig, codegen


@intrinsic
def _i32p(typingctx, addr):
    sig = types.CPointer(types.int32)(addr)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.IntType(32).as_pointer())

    return sig, codegen


@intrinsic
def _mj_step(typingctx, fn, m, d):
    """mj_step(m, d) at address fn (pointers as integers)."""
    sig = types.void(fn, m, d)

    def codegen(context, builder, signature, args):
        f, mp, dp = args
        fnty = ir.FunctionType(ir.VoidType(), [_I8P, _I8P])
        builder.call(builder.inttoptr(f, fnty.as_pointer()), [builder.inttoptr(mp, _I8P), builder.inttoptr(dp, _I8P)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _call_tick(typingctx, fn, a, t, t0, t1, qa, qb):
    """A compiled tick at address fn: int64 (int64 a, double t, double t0, double t1, int64 qa, int64 qb)."""
    sig = types.int64(fn, a, t, t0, t1, qa, qb)

    def codegen(context, builder, signature, args):
        i64, f64 = ir.IntType(64), ir.DoubleType()
        fnty = ir.FunctionType(i64, [i64, f64, f64, f64, i64, i64])
        return builder.call(builder.inttoptr(args[0], fnty.as_pointer()), list(args[1:]))

    return sig, codegen


@numba.njit(cache=True)
def _before(t, order, t_other, order_other) -> bool:
    """Whether a tick (t, hook order) fires before another in ``Runner._fire_hooks`` (time, then order)."""
    return t < t_other or (t == t_other and order < order_other)


_STEP_ADDR: int | None = None


def mj_step_address() -> int:
    """Address of ``mj_step`` in the bindings' libmujoco (declared ``void mj_step(const mjModel*, mjData*)``)."""
    global _STEP_ADDR
    if _STEP_ADDR is None:
        libs = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
        if not libs:
            raise RuntimeError(f"no libmujoco.so* beside the bindings in {os.path.dirname(mujoco.__file__)}")
        _STEP_ADDR = ctypes.cast(ctypes.CDLL(libs[0]).mj_step, ctypes.c_void_p).value
    return _STEP_ADDR


@numba.njit(cache=True)
def _arr(st, slot, n):
    return numba.carray(_f64p(st[slot]), (n,))


@numba.njit(cache=True)
def _control_and_log(st, f, n, qpos, qvel) -> int:
    """The control and log ticks of step n (after its hooks); returns CONTROL if Python must run them."""
    ce, le = st[_S_CTRL_EVERY], st[_S_LOG_EVERY]
    is_ctrl, is_log = n % ce == 0, n % le == 0
    if not (is_ctrl or is_log):
        return 0
    t = n * f[_F_DT]
    # the 10th check reads MuJoCo's warning counts (Runner.check_mujoco_warnings): with every count 0 (their
    # sum WARN_SUM, watched after each mj_step) it passes, so only a nonzero sum needs Python
    if is_ctrl and (st[_S_CONTACTS_ON] != 0 or ((st[_S_NCHECKS] + 1) % 10 == 0 and st[_S_WARN_SUM] != 0)
                    or f[_F_NEXT_SCHED_T] <= t + 1e-9):
        return CONTROL
    s = state(qpos, qvel, f[_F_WIND_E], f[_F_WIND_N], f[_F_WIND_U])
    ap = _arr(st, _S_AP, 16)
    if is_ctrl:
        ok = True
        for i in range(6):
            v = s[i]
            if not math.isfinite(v):
                ok = False
        p, q, r = s[9], s[10], s[11]
        if not (math.isfinite(p) and math.isfinite(q) and math.isfinite(r)):
            ok = False
        if not ok or math.sqrt(p * p + q * q + r * r) > 30.0 or s[12] > 100.0:
            return CONTROL   # the reference raises SimulationDiverged with its message
        st[_S_NCHECKS] += 1
        apk = _arr(st, _S_AP_K, 64)   # Autopilot._k, thrust constant, k_motor, the control period
        autopilot_update(apk, apk[63], s, _arr(st, _S_CMD, 5), ap)
        c = _arr(st, _S_CONTROLS, 4)
        c[0], c[1], c[2], c[3] = ap[0], ap[1], ap[2], ap[3]
        st[_S_N_CTRL] += 1
    if is_log:
        k = st[_S_LOG_N]
        log_row(numba.carray(_f64p(st[_S_LOG] + 8 * 28 * k), (28,)), t, s, ap)
        st[_S_LOG_N] = k + 1
    return 0


@numba.njit(cache=True)
def _hooks_need_python(st, f, n, dt, prev, qpos) -> bool:
    """Whether hook ticks due at step n need Python: the runner's test (``Runner._advance``: n dt >= the next
    tick - 1e-9 dt), except that the due ticks of the quiet-test hooks that would see nothing are counted and
    passed here: a laser group's whose rays all miss every bounding volume (``laser_tick_geometry``'s mask
    0) and a radar's whose cull leaves no candidate (``radar_quiet``), each hook's in time order up to its
    first tick that would see something. Such a tick only counts a measurement in the reference (no
    detection, no ray, no random draw, nothing another hook reads or writes), so where it falls among the
    other hooks' ticks of the step does not matter; every other due tick goes to Python, in the
    reference's order.

    A laser group with a miss sink (``st[L_MISS_CAP]`` > 0) gives each such tick's rays to its sink: the
    tick time and the members' rays (origin, direction: ``laser_tick_geometry``'s, as the reference's
    tick computes them) are written as one row of the miss block, which Python hands to the sink in order
    when the kernel returns. Its ticks are run here only in steps where no hook whose ticks must keep
    their order with the sink's rows is due (``f[NEXT_ORDERED_T]``: a reader of the misses, another
    writer; the rows then come before anything such a hook does next, as in the reference) and while the
    block has room; otherwise they go to Python.

    A radar tick whose cull leaves a candidate runs the hook's compiled tick (``st[R_TICK]``, if any) when
    it fires before every tick due in Python in this step (the other hooks' next, the laser hook's first
    that goes to Python: the compiled tick changes what later ticks read). It returns 1 when it has done
    the tick (measured, tracked, its detections kept for Python's bookkeeping), else 0 with nothing
    changed that the tick in Python would not redo alike: the tick then goes to Python (0 is also what a
    C function numba compiled returns when its code raised: Python then raises it)."""
    nxt_py = f[_F_NEXT_HOOK_T]   # the next tick of the other hooks
    lon, ron = st[_S_L_ON] != 0, st[_S_R_ON] != 0
    nxt = nxt_py
    if lon and f[_F_L_T] < nxt:
        nxt = f[_F_L_T]
    if ron and f[_F_R_T] < nxt:
        nxt = f[_F_R_T]
    if not n * dt >= nxt - 1e-9 * dt:
        return False
    t_lim = n * dt + 1e-9 * dt   # Runner._fire_hooks' bound
    need = nxt_py <= t_lim
    t_lpy = math.inf   # the laser hook's first tick due in Python
    t0, t1 = (n - 1) * dt, n * dt
    cap = st[_S_L_MISS_CAP]
    if lon and f[_F_L_T] <= t_lim and cap > 0 and f[_F_NEXT_ORDERED_T] <= t_lim:
        need = True   # a miss sink's ticks in Python, in their order with the hooks due in this step
        t_lpy = f[_F_L_T]
    elif lon and f[_F_L_T] <= t_lim:
        nl = st[_S_N_LASERS]
        nm = st[_S_L_MISS_MEM]
        width = 1 + 6 * nm
        table = numba.carray(_f64p(st[_S_L_TABLE]), (nl, 8))
        planes = numba.carray(_f64p(st[_S_L_PLANES]), (st[_S_N_LPLANES], 6))
        spheres = numba.carray(_f64p(st[_S_L_SPHERES]), (st[_S_N_LSPHERES], 4))
        movers = numba.carray(_f64p(st[_S_L_MOVERS]), (st[_S_N_LMOVERS], 7))
        boxes = numba.carray(_f64p(st[_S_L_BOXES]), (st[_S_N_LBOXES], 15))
        rot, rays = _arr(st, _S_L_ROT, 9), numba.carray(_f64p(st[_S_L_RAYS]), (nl, 6))
        while f[_F_L_T] <= t_lim:
            if laser_tick_geometry(f[_F_L_T], t0, t1, prev, qpos, table, st[_S_L_CULL] != 0, planes, spheres,
                                   boxes, movers, rot, rays) != 0:
                need = True   # a ray to cast (or a tick outside the step): the hook's own tick in Python
                t_lpy = f[_F_L_T]
                break
            if cap > 0:   # the tick's misses, a row of the sink's block
                m = st[_S_L_MISS_N]
                if m >= cap:
                    need = True   # the block is full: this tick in Python
                    t_lpy = f[_F_L_T]
                    break
                row = numba.carray(_f64p(st[_S_L_MISS_BUF] + 8 * width * m), (width,))
                row[0] = f[_F_L_T]
                for i in range(nm):
                    for j in range(6):
                        row[1 + 6 * i + j] = rays[i, j]
                st[_S_L_MISS_N] = m + 1
            k = st[_S_L_K] + 1
            st[_S_L_K] = k
            f[_F_L_T] = f[_F_L_PHASE] + k / f[_F_L_RATE]
            st[_S_L_SKIPPED] += 1
    if ron and f[_F_R_T] <= t_lim:
        b = st[_S_R_BUF]
        mount, par = numba.carray(_f64p(b), (1, 8)), numba.carray(_f64p(b + 64), (3,))
        rot, rays = numba.carray(_f64p(b + 88), (9,)), numba.carray(_f64p(b + 160), (1, 6))
        obs = numba.carray(_f64p(st[_S_R_OBS]), (st[_S_N_ROBS], 11))
        tick, o_r = st[_S_R_TICK], st[_S_R_ORDER]
        while f[_F_R_T] <= t_lim:
            t_r = f[_F_R_T]
            q = radar_quiet(t_r, t0, t1, prev, qpos, mount, par, obs, rot, rays)
            if q != 1 and not (q == 0 and tick != 0 and _before(t_r, o_r, nxt_py, st[_S_NEXT_ORDER])
                               and _before(t_r, o_r, t_lpy, st[_S_L_ORDER])
                               and _call_tick(tick, st[_S_R_TICK_ARG], t_r, t0, t1, prev.ctypes.data,
                                              qpos.ctypes.data) == 1):
                need = True   # a candidate (or a tick outside the step): the radar's own tick in Python
                break
            k = st[_S_R_K] + 1
            st[_S_R_K] = k
            f[_F_R_T] = f[_F_R_PHASE] + k / f[_F_R_RATE]
            st[_S_R_SKIPPED] += 1
    return need


@numba.njit(cache=True)
def advance(st) -> int:
    """Step until ``st[N_END]`` or until Python must act (see the module docstring); returns the status."""
    f = _arr(st, _S_FLOATS, _F_SIZE)
    qpos, qvel, xfrc = _arr(st, _S_QPOS, 7), _arr(st, _S_QVEL, 6), _arr(st, _S_XFRC, 6)
    consts, controls = _arr(st, _S_CONSTS, 44), _arr(st, _S_CONTROLS, 4)
    nm = st[_S_N_MOVERS]
    mocap_pos = numba.carray(_f64p(st[_S_MOCAP_POS]), (st[_S_N_MOCAP], 3))
    A = numba.carray(_f64p(st[_S_MOVE_A]), (nm, 3))
    V = numba.carray(_f64p(st[_S_MOVE_V]), (nm, 3))
    boxes = numba.carray(_f64p(st[_S_BOXES]), (st[_S_N_BOXES], 16))
    planes = numba.carray(_f64p(st[_S_PLANES]), (st[_S_N_PLANES], 7))
    gmocap = numba.carray(_f64p(st[_S_GMOCAP]), (st[_S_N_GMOCAP], 2))
    warn = numba.carray(_i32p(st[_S_WARN]), (st[_S_N_WARN], 2))   # mjData.warning: (lastinfo, number) pairs
    prev = _arr(st, _S_PREV, 7)
    dt, zmin, radius = f[_F_DT], f[_F_ZMIN], f[_F_GATE_R]
    lo = st[_S_MOCAP_LO]
    n = st[_S_N]
    if st[_S_RESUME] != 0:   # step n's hooks have run: its control and log ticks
        st[_S_RESUME] = 0
        if _control_and_log(st, f, n, qpos, qvel) == CONTROL:
            return CONTROL
    while n < st[_S_N_END]:
        t = n * dt
        for i in range(nm):
            for j in range(3):
                mocap_pos[lo + i, j] = A[i, j] + V[i, j] * t
        z = airframe_wrench(qpos, qvel, consts, controls, xfrc)
        if z < zmin:
            return GROUND
        if st[_S_HAS_GATE] != 0:
            possible = contact_possible(qpos, radius, boxes, planes, gmocap, mocap_pos)
            if possible != (st[_S_CONTACTS_ON] != 0):
                return GATE
        if st[_S_HAS_HOOKS] != 0:
            for i in range(7):
                prev[i] = qpos[i]
        _mj_step(st[_S_MJ_STEP], st[_S_MODEL], st[_S_DATA])
        n += 1
        st[_S_N] = n
        w = 0
        for i in range(warn.shape[0]):
            w += warn[i, 1]
        if w != st[_S_WARN_SUM]:
            st[_S_WARN_SUM] = w
            return WARNED
        if _hooks_need_python(st, f, n, dt, prev, qpos):
            return HOOKS
        if _control_and_log(st, f, n, qpos, qvel) == CONTROL:
            return CONTROL
    return DONE
