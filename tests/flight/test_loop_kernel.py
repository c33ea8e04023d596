"""The compiled physics loop (uavsim.flight.loop_kernel) against the Python reference loop, bit for bit:
its maths one by one, flights with every kind of return to Python, and every shipped scenario."""

import copy
import math
import os

import mujoco
import numpy as np
import pytest

from uavsim.flight import compiled_loop
from uavsim.flight.command import Command
from uavsim.flight.flight_math import AP_FIELDS, autopilot_update, hypot2, pack_command, state, wrap_pi
from uavsim.flight.flight_scenario import FlightScenario
from uavsim.flight.runner import GroundCollision, Runner, SimulationDiverged
from uavsim.flight.wind import Intensity, MovingAir, Turbulence

os.environ.setdefault("MUJOCO_GL", "disable")


def _same(a, b) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def test_hypot_and_wrap_are_cpythons_bit_for_bit():
    rng = np.random.default_rng(7)
    xy = rng.normal(size=(20000, 2)) * 10.0 ** rng.uniform(-6, 6, size=(20000, 2))
    xy[::3, 1] = xy[::3, 0] * rng.uniform(0.999, 1.001, size=len(xy[::3]))   # near-equal legs
    specials = [(0.0, 0.0), (-0.0, 3.0), (3.0, 4.0), (5e-320, 1e-321), (math.inf, 1.0), (math.nan, 1.0), (1e308, 1e308)]
    for x, y in [*map(tuple, xy), *specials]:
        assert _same(hypot2(x, y), math.hypot(x, y)), (x, y)
    for a in [*rng.normal(size=5000) * 20.0, -math.pi, math.pi, 0.0, -0.0, 3 * math.pi]:
        assert _same(wrap_pi(a), (a + math.pi) % (2.0 * math.pi) - math.pi), a


def test_state_and_autopilot_are_the_references_bit_for_bit():
    """The compiled state and autopilot step on random states and every command mode give the doubles
    ``Runner._state`` and ``Autopilot.update`` give."""
    rng = np.random.default_rng(11)
    r = Runner(FlightScenario(duration_s=1.0, wind_mps=(1.5, -1.0, 0.2)), compiled_loop=False)
    r.run()
    ap0 = r.autopilot
    k = np.array((*ap0._k, r._tk, r.airframe.k_motor_mps))
    names = ("x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps", "roll_rad", "pitch_rad", "heading_rad", "p_radps",
             "q_radps", "r_radps", "airspeed_mps", "alpha_rad", "beta_rad", "course_rad", "ground_speed_mps")
    commands = [Command(airspeed_mps=13.0, course_rad=2.5, altitude_m=110.0),
                Command(airspeed_mps=9.0, turn_rate_radps=-0.3, climb_rate_mps=-1.5),
                Command(airspeed_mps=20.0, course_rad=-3.0, climb_rate_mps=2.0),
                Command(airspeed_mps=11.0, turn_rate_radps=0.2, altitude_m=60.0)]
    cmd = np.zeros(5)
    for trial in range(300):
        q = rng.normal(size=4)
        r._qpos_view[:] = (*rng.normal(size=2) * 100, 100 + rng.normal() * 10, *(q / np.linalg.norm(q)))
        r._qvel_view[:] = (*rng.normal(size=3) * [8, 8, 2] + [0, 12, 0], *rng.normal(size=3) * 0.5)
        s = r._state()
        ks = state(r._qpos_view, r._qvel_view, *r._wind)
        for n, v in zip(names, ks):
            assert _same(getattr(s, n), v), (trial, n)
        a = copy.deepcopy(ap0)
        for f in AP_FIELDS[4:]:   # integrators and set-points somewhere along a flight
            setattr(a, f, float(rng.normal() * 0.1))
        c = commands[trial % len(commands)]
        arr = np.array([getattr(a, f) for f in AP_FIELDS])
        pack_command(c, cmd)
        a.update(s, c)
        autopilot_update(k, a.dt_s, ks, cmd, arr)
        for f, v in zip(AP_FIELDS, arr):
            assert _same(getattr(a, f), v), (trial, f)


def _both(make, run=lambda r: r.run()):
    """(log, contacts, n, error text) of a runner flown by the Python reference and by the kernel."""
    out = []
    for compiled in (False, True):
        r = make(compiled)
        assert compiled_loop.eligible(r) == compiled
        err = None
        try:
            run(r)
        except (SimulationDiverged, GroundCollision) as exc:
            err = str(exc)
        out.append((r.log.array.copy(), list(r.contacts), r.n, err, [getattr(r.autopilot, f) for f in AP_FIELDS]))
    (la, ca, na, ea, pa), (lb, cb, nb, eb, pb) = out
    np.testing.assert_array_equal(la, lb)
    assert (ca, na, ea) == (cb, nb, eb)
    assert all(_same(x, y) for x, y in zip(pa, pb))
    return out[0]


def test_flight_with_a_schedule_hooks_and_steps_is_the_reference_bit_for_bit():
    cmds = ((1.0, Command(airspeed_mps=13.0, course_rad=math.radians(120.0), altitude_m=104.0)),
            (6.0, Command(airspeed_mps=11.0, turn_rate_radps=-0.2, climb_rate_mps=0.5)))
    sc = FlightScenario(duration_s=12.0, seed=3, wind_mps=(1.5, -1.0, 0.0), commands=cmds)
    poses = {}

    def make(compiled):
        r = Runner(sc, compiled_loop=compiled)
        seen = poses.setdefault(compiled, [])
        r.add_hook("pose", 37.0, lambda t, run: seen.append(run.pose_floats_at(t)), phase_s=0.013)

        def steer(t, run):   # a planner: a new Command object now and then, the same one otherwise
            if int(t) % 3 == 2:
                run.command = Command(airspeed_mps=12.5, course_rad=0.3 * t, altitude_m=100.0 + t)
        r.add_hook("planner", 2.0, steer)
        return r

    def run(r):   # single steps, a partial run, the rest
        for _ in range(7):
            r.step()
        r.run(4.0)
        r.run()
    log, *_ = _both(make, run)
    assert len(log) == 12 * 50 + 1 and poses[True] == poses[False] and len(poses[True]) > 400


def test_ground_collision_and_divergence_are_the_references():
    low = FlightScenario(duration_s=30.0, min_altitude_m=95.0,
                         commands=((0.5, Command(airspeed_mps=12.0, course_rad=0.0, altitude_m=60.0)),))
    *_, err, _ = _both(lambda c: Runner(low, compiled_loop=c))
    assert "below min_altitude_m = 95.0 m" in err

    def spin(c):
        r = Runner(FlightScenario(duration_s=2.0), compiled_loop=c)
        r.add_hook("spin", 4.0, lambda t, run: run.data.qvel.__setitem__(3, 60.0) if t > 0.3 else None)
        return r
    *_, err, _ = _both(spin)
    assert "must be <= 30 rad/s" in err

    def nan(c):   # MuJoCo meets the NaN inside the kernel's step: it warns and resets the data
        r = Runner(FlightScenario(duration_s=2.0), compiled_loop=c)
        r.add_hook("poison", 200.0, lambda t, run: run.data.qvel.__setitem__(3, np.nan) if run.n == 50 else None)
        return r
    *_, err, _ = _both(nan)
    assert "mjWARN_BADQVEL" in err or "must be finite" in err

    def warned(c):   # a warning counted outside the step (a hook's MuJoCo call): the next 10th check raises
        r = Runner(FlightScenario(duration_s=3.0), compiled_loop=c)
        r.add_hook("warn", 3.0, lambda t, run: run.data.warning.number.__setitem__(2, 1) if t > 1.2 else None)
        return r
    log, _, n, err, _ = _both(warned)
    assert "MuJoCo warnings" in err and 1.3 < n * 0.005 < 2.0   # at the 10th check after t = 1.33 s, not at once

    def clean(c):   # no warning: the 10th checks pass (in the kernel) to the end
        return Runner(FlightScenario(duration_s=3.0), compiled_loop=c)
    assert _both(clean)[3] is None


def _mast_world(compiled: bool) -> Runner:
    from dm_control import mjcf

    from uavsim.paths import models_dir

    arena = mjcf.RootElement(model="world")
    arena.worldbody.add("geom", name="floor", type="plane", size=[0, 0, 1])
    arena.worldbody.add("geom", name="mast", type="cylinder", size=[0.5, 60], pos=[0, 30, 60])
    arena.worldbody.add("body", name="bird", mocap=True, pos=[3, 15, 100]).add("geom", name="bird", type="sphere",
                                                                             size=[0.4])
    aircraft = mjcf.from_path(str(models_dir() / "aircraft/aerosonde4/aerosonde4.xml"))
    aircraft.find("joint", "root").remove()
    arena.worldbody.attach(aircraft).add("freejoint")
    model = mujoco.MjModel.from_xml_string(arena.to_xml_string(), arena.get_assets())
    r = Runner(FlightScenario(duration_s=4.0), model, mujoco.MjData(model), compiled_loop=compiled)
    mid = int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "bird")])
    A, V = np.array([[3.0, 15.0, 100.0]]), np.array([[-1.5, 0.0, 0.0]])

    def move(run):
        run.data.mocap_pos[mid:mid + 1] = A + V * run.time_s
    move.linear_motion = (mid, mid + 1, A, V)
    r.add_pre_step(move)
    return r


def test_contact_gate_and_mocap_motion_through_a_collision_are_the_reference():
    """Into a mast past a moving mocap bird: the gate opens and closes (Python's contact scan at the open
    ticks), the contacts are recorded the same, and the flight ends the same."""
    log, contacts, *_ = _both(_mast_world)
    assert contacts and contacts[0][1] == "bird"   # the bird crosses the path at 1.2 s
    r = _mast_world(True)
    try:
        r.run()
    except (SimulationDiverged, GroundCollision):
        pass
    assert r.contact_gate.n_closed >= 2   # closed after start, and again after passing the bird


def test_what_the_kernel_does_not_fly_runs_the_reference():
    assert compiled_loop.eligible(Runner(FlightScenario(duration_s=1.0)))
    turb = FlightScenario(duration_s=1.0, moving_air=MovingAir(turbulence=Turbulence(Intensity.LIGHT)))
    assert not compiled_loop.eligible(Runner(turb))
    r = Runner(FlightScenario(duration_s=1.0))
    r.add_pre_step(lambda run: None)   # an arbitrary Python pre-step
    assert not compiled_loop.eligible(r)
    r = Runner(FlightScenario(duration_s=1.0))
    r.instrument(lambda name, fn: fn)
    assert not compiled_loop.eligible(r)


def test_uavsim_loop_switch(monkeypatch):
    monkeypatch.setenv("UAVSIM_LOOP", "python")
    assert not Runner(FlightScenario(duration_s=1.0)).compiled_loop
    monkeypatch.setenv("UAVSIM_LOOP", "Compiled")
    assert Runner(FlightScenario(duration_s=1.0)).compiled_loop
    monkeypatch.setenv("UAVSIM_LOOP", "fast")
    with pytest.raises(ValueError, match=r"UAVSIM_LOOP = 'fast': must be 'compiled' or 'python'"):
        Runner(FlightScenario(duration_s=1.0))


def _encounter_both(name: str, duration_s: float | None, monkeypatch) -> int:
    """Fly ``name`` by both loops and assert they agree bit for bit; returns the columns compared."""
    from uavsim.encounter.closed_loop import run_encounter
    from uavsim.encounter.scenario import load_scenario, scenario_from_dict, scenario_to_dict
    from uavsim.flight import compiled_loop
    from uavsim.paths import scenario_path

    # the comparison means something only if the kernel really flies the "compiled" run
    assert compiled_loop.FAST.is_on(), compiled_loop.FAST.state
    s = load_scenario(scenario_path(name))
    if duration_s is not None:
        d = scenario_to_dict(s)
        d["duration_s"] = duration_s
        s = scenario_from_dict(d)
    res = []
    for mode in ("python", "compiled"):
        monkeypatch.setenv("UAVSIM_LOOP", mode)
        res.append(run_encounter(s))
    a, b = res
    assert a.trajectory.keys() == b.trajectory.keys()
    for k in a.trajectory:
        np.testing.assert_array_equal(a.trajectory[k], b.trajectory[k], err_msg=k)
    assert repr(a.metrics.as_dict()) == repr(b.metrics.as_dict())
    assert (a.n_detections, a.n_tracks, a.terminated, len(a.tracks)) == (b.n_detections, b.n_tracks, b.terminated,
                                                                         len(b.tracks))
    assert [(d.t_s, d.sensor_id, tuple(d.value)) for d in a.detections] == \
        [(d.t_s, d.sensor_id, tuple(d.value)) for d in b.detections]
    return len(a.trajectory)


SHIPPED = ("standard", "head_on", "angled_30", "random_5")


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenario_prefix_is_the_reference_bit_for_bit(name, monkeypatch):
    """The first 3 s of every shipped scenario (sensors, tracking, planning, moving obstacles), both loops."""
    assert _encounter_both(name, 3.0, monkeypatch) >= 20  # every trajectory column compared


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenario_in_full_is_the_reference_bit_for_bit(name, monkeypatch):
    assert _encounter_both(name, None, monkeypatch) >= 20


def test_laser_ticks_that_see_nothing_run_in_the_kernel_and_are_counted(monkeypatch):
    """The laser group's empty ticks (quiet test) run in the kernel: every member counts the same
    measurements as in the reference loop, the same detections come out, and most ticks never reach Python."""
    from uavsim.encounter.closed_loop import build
    from uavsim.encounter.scenario import load_scenario
    from uavsim.flight.loop_kernel import Slot
    from uavsim.paths import scenario_path

    s = load_scenario(scenario_path("standard"))
    out = []
    for mode in ("python", "compiled"):
        monkeypatch.setenv("UAVSIM_LOOP", mode)
        world, runner, loop, _ = build(s)
        runner.run(4.0)
        lasers = [h for h in loop.hooks if "lasers" in (h.quiet_test() or {})]
        radars = [h for h in loop.hooks if "radar" in (h.quiet_test() or {})]
        assert len(lasers) == 1 and len(radars) == 1
        out.append(([m.n_measurements for m in lasers[0].hooks + radars], loop.n_detections, runner.log.array.copy(),
                    getattr(runner, "_loop_buffers", None), [d.t_s for d in loop.detections]))
    (na, da, la, _, ta), (nb, db, lb, buf, tb) = out
    assert na == nb and na[0] == 4 * 388 + 1 and na[2] == 4 * 90 + 1 and da == db and ta == tb
    np.testing.assert_array_equal(la, lb)
    assert buf.st[Slot.L_SKIPPED] > 0.3 * na[0]   # the rest: at steps with a radar or planner tick, or near obstacles
    assert buf.st[Slot.R_SKIPPED] > 0.2 * na[2]   # the radar's ticks with no obstacle in its reach


def test_without_a_gate_or_with_contacts_off_the_kernel_is_the_reference():
    """No contact gate (every control tick's contact scan in Python) and a model with contacts disabled
    (no scan needed): both the reference's flight bit for bit."""
    def no_gate(c):
        r = _mast_world(c)
        r.contact_gate = None
        return r

    def contacts_off(c):
        r = _mast_world(c)
        r.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        return r
    _, contacts, *_ = _both(no_gate)
    assert contacts and contacts[0][1] == "bird"
    _, contacts, *_ = _both(contacts_off)
    assert contacts == []


def _rays_run(s, mode: str, monkeypatch):
    """Fly ``s`` by one loop; what the ray fitter was given and made, and the trajectory."""
    from uavsim.encounter.closed_loop import build

    monkeypatch.setenv("UAVSIM_LOOP", mode)
    world, runner, loop, _ = build(s)
    runner.run()
    loop.rays._rows_of_misses()
    misses, hits = loop.rays.misses.pack(-np.inf).copy(), loop.rays.hits.pack(-np.inf).copy()
    fits = [(t, tid, f.bounding_radius_m, tuple(f.center_m)) for t, tid, f in loop.fit_log]
    return runner.log.array.copy(), misses, hits, fits, getattr(runner, "_loop_buffers", None)


@pytest.mark.parametrize("lidar", [False, True])
def test_laser_misses_for_the_ray_fitter_run_in_the_kernel_bit_for_bit(lidar, monkeypatch):
    """With ``fitter = "rays"`` the laser group's ticks that see nothing still run in the kernel, which gives
    their misses to the fitter's sink: the same rays, in the same order, as the reference loop's ticks give
    (also with a lidar writing misses to the same sink at its own ticks), so the fits and the flight are the
    same bit for bit; and most laser ticks never reach Python."""
    from uavsim.encounter.scenario import load_scenario, scenario_from_dict, scenario_to_dict
    from uavsim.flight.loop_kernel import Slot
    from uavsim.paths import scenario_path

    d = scenario_to_dict(load_scenario(scenario_path("standard")))
    d["shape_fitting"]["fitter"] = "rays"
    d["duration_s"] = 30.0 if not lidar else 8.0
    if lidar:   # towards the tower from 40 m before it, so the lidar and the lasers hit and fits are made
        d["aircraft"]["start_position_m"] = [0.0, 470.0, 100.0]
        d["waypoints"] = [[0.0, 470.0, 100.0], [0.0, 1200.0, 100.0]]
        # a lidar firing at 40 Hz: the kernel runs the laser ticks of the steps between its ticks only
        d["sensors"].append({"name": "lidar_nose", "preset": "lw20c_lidar", "mount": "lidar_nose", "rate_hz": 40.0})
    s = scenario_from_dict(d)
    (la, ma, ha, fa, _), (lb, mb, hb, fb, buf) = (_rays_run(s, m, monkeypatch) for m in ("python", "compiled"))
    np.testing.assert_array_equal(la, lb)
    np.testing.assert_array_equal(ma, mb)
    np.testing.assert_array_equal(ha, hb)
    assert fa == fb and len(fa) >= 1 and len(ma) > 500
    assert set(np.unique(ma[:, 1]).tolist()) == ({0.0, 1.0, 2.0} if lidar else {0.0, 1.0})   # lidar's misses too
    n_ticks = int(d["duration_s"] * 388) + 1
    assert buf.st[Slot.L_SKIPPED] > (0.2 if lidar else 0.8) * n_ticks
