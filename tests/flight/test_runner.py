"""Runner: determinism, multi-rate hooks, pose interpolation, planner commands, stopping errors, CSV."""

import math
import os

import mujoco
import numpy as np
import pytest

from uavsim.flight.command import Command
from uavsim.flight.flight_scenario import FlightScenario
from uavsim.flight.runner import GroundCollision, Runner, SimulationDiverged
from uavsim.flight.trajectory import COLUMNS, read_csv

os.environ.setdefault("MUJOCO_GL", "disable")

REQUIRED = ["t_s", "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps", "roll_deg", "pitch_deg", "yaw_deg",
            "airspeed_mps", "alpha_deg", "beta_deg", "bank_cmd_deg", "course_cmd_deg"]


def _turning(duration_s=12.0, seed=3, **kw):
    return FlightScenario(duration_s=duration_s, seed=seed, wind_mps=(1.5, -1.0, 0.0), commands=(
        (1.0, Command(airspeed_mps=13.0, course_rad=math.radians(120.0), altitude_m=104.0)),), **kw)


def test_same_seed_same_log_bit_for_bit():
    a = Runner(_turning()).run().array.copy()
    b = Runner(_turning()).run().array.copy()
    assert a.shape == b.shape and a.shape[0] == 12 * 50 + 1
    assert a.tobytes() == b.tobytes()


def test_spawned_generators_are_deterministic():
    r1, r2 = Runner(_turning(seed=7)), Runner(_turning(seed=7))
    assert np.array_equal(r1.spawn_rng().normal(size=5), r2.spawn_rng().normal(size=5))
    assert not np.array_equal(r1.spawn_rng().normal(size=5), Runner(_turning(seed=8)).spawn_rng().normal(size=5))


def test_hooks_fire_at_their_own_rates_in_time_order():
    r = Runner(FlightScenario(duration_s=1.0))
    calls = []
    r.add_hook("lidar", 388.0, lambda t, run: calls.append(("lidar", t, run.time_s)))
    r.add_hook("planner", 10.0, lambda t, run: calls.append(("planner", t, run.time_s)), phase_s=0.05)
    r.run()
    lidar = [c for c in calls if c[0] == "lidar"]
    planner = [c for c in calls if c[0] == "planner"]
    assert len(lidar) == 389                      # t = 0, 1/388, ..., 1.0
    assert len(planner) == 10                     # 0.05, 0.15, ..., 0.95
    assert [c[1] for c in lidar] == [k / 388.0 for k in range(389)]   # exact, no float accumulation
    for _, t_tick, t_now in calls:                # fired by the step that reached/crossed the tick
        assert t_now - r.dt_s - 1e-12 < t_tick <= t_now + 1e-12
    assert [c[1] for c in calls] == sorted(c[1] for c in calls)


def test_pose_at_interpolates_within_the_last_step():
    r = Runner(_turning(duration_s=3.0))
    seen = []

    def hook(t, run):
        pos, quat = run.pose_at(t)
        seen.append((t, pos.copy(), quat.copy(), run._prev_t, run.time_s, run._prev_qpos.copy(),
                     run.data.qpos[:7].copy()))

    r.add_hook("sensor", 388.0, hook)
    r.run()
    for t, pos, quat, t0, t1, q0, q1 in seen[1:]:
        f = (t - t0) / (t1 - t0)
        assert pos == pytest.approx(q0[:3] + f * (q1[:3] - q0[:3]), abs=1e-9)
        assert np.linalg.norm(quat) == pytest.approx(1.0)
        # slerp stays between the two end orientations
        assert min(abs(quat @ q0[3:]), abs(quat @ q1[3:])) >= abs(q0[3:] @ q1[3:]) - 1e-9
    with pytest.raises(ValueError, match=r"Runner\.pose_at t_s = 0\.0: must lie within the last physics step"):
        r.pose_at(0.0)


def test_planner_hook_steers_through_runner_command_and_pre_step_runs_every_step():
    r = Runner(FlightScenario(duration_s=25.0, initial_airspeed_mps=12.0, bank_max_deg=30.0))
    steps = []
    r.add_pre_step(lambda run: steps.append(run.n))

    def planner(t, run):
        if t >= 2.0:
            run.command = Command(airspeed_mps=12.0, course_rad=math.radians(-90.0), climb_rate_mps=1.0)

    r.add_hook("planner", 5.0, planner)
    log = r.run()
    assert steps == list(range(r.n))
    assert log.column("course_deg")[-1] == pytest.approx(-90.0, abs=1.0)
    assert np.min(log.column("roll_deg")) > -31.0 and np.min(log.column("roll_deg")) < -25.0   # a left turn
    vz = log.column("vz_mps")[-200:]
    assert np.mean(vz) == pytest.approx(1.0, abs=0.1)


def test_state_and_csv_columns(tmp_path):
    r = Runner(_turning(duration_s=4.0))
    log = r.run()
    s = r.state
    assert s.airspeed_mps == pytest.approx(13.0, abs=0.5)
    assert set(REQUIRED) <= set(COLUMNS)
    path = r.write_csv(tmp_path / "case")
    back = read_csv(path)
    assert list(back)[: len(REQUIRED)] == REQUIRED
    for k in REQUIRED:
        np.testing.assert_array_equal(back[k], log.column(k))
    # world frame, z up: ground velocity = air velocity + wind
    assert back["z_m"][0] == 100.0


def test_ground_collision_is_a_clear_error():
    sc = FlightScenario(duration_s=30.0, min_altitude_m=95.0,
                        commands=((0.5, Command(airspeed_mps=12.0, course_rad=0.0, altitude_m=60.0)),))
    with pytest.raises(GroundCollision, match=r"t = \d+\.\d+ s: z_m = 94\.9\d+: below min_altitude_m = 95\.0 m") as e:
        Runner(sc).run()
    assert 1.0 < e.value.t_s < 30.0


def test_ground_contact_in_the_scene_stops_the_run():
    sc = FlightScenario(duration_s=60.0, initial_position_m=(0, 0, 8.0), min_altitude_m=-10.0,
                        commands=((0.5, Command(airspeed_mps=12.0, course_rad=0.0, climb_rate_mps=-2.5)),))
    with pytest.raises(GroundCollision, match=r"contact with = 'ground'"):
        Runner(sc).run()


def test_divergence_is_detected():
    # a NaN that MuJoCo meets first (it resets the data): reported with MuJoCo's warning
    r = Runner(FlightScenario(duration_s=2.0))
    r.add_pre_step(lambda run: run.data.qvel.__setitem__(3, np.nan) if run.n == 50 else None)
    with pytest.raises(SimulationDiverged, match=r"t = 0\.\d+ s: MuJoCo warnings = \['mjWARN_BADQVEL'\]"):
        r.run()
    # a NaN in the state at a control tick
    r = Runner(FlightScenario(duration_s=2.0))
    r.add_hook("poison", 4.0, lambda t, run: run.data.qvel.__setitem__(3, np.nan) if t > 0.3 else None)
    with pytest.raises(SimulationDiverged, match=r"t = 0\.500 s: state = .*nan.*: must be finite"):
        r.run()
    r = Runner(FlightScenario(duration_s=2.0))
    r.add_hook("spin", 4.0, lambda t, run: run.data.qvel.__setitem__(3, 60.0) if t > 0.3 else None)
    with pytest.raises(SimulationDiverged, match=r"body rate \|omega\| \[rad/s\] = 60\.0\d*: must be <= 30 rad/s"):
        r.run()


def test_model_checks():
    model = mujoco.MjModel.from_xml_path(str(__import__("uavsim.flight.airframe", fromlist=["x"]).scene_xml_path("aerosonde4")))
    model.opt.density = 1.2
    with pytest.raises(ValueError, match=r"Runner\.model\.opt\.density = 1\.2.*must be 0"):
        Runner(FlightScenario(), model)
    model.opt.density = 0.0
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "airframe")
    model.body_mass[bid] = 5.0
    with pytest.raises(ValueError, match=r"MJCF mass of 'airframe' = 5\.0 kg: must equal"):
        Runner(FlightScenario(), model)
    with pytest.raises(ValueError, match=r"Runner\.body_name = 'nope'"):
        Runner(FlightScenario(), body_name="nope")
    r = Runner(FlightScenario())
    with pytest.raises(ValueError, match=r"rate_hz = 0"):
        r.add_hook("x", 0, lambda t, run: None)
    with pytest.raises(ValueError, match=r"site_id name = 'radar_tail'"):
        r.site_id("radar_tail")


def test_pose_at_without_hooks_is_the_current_pose():
    r = Runner(FlightScenario(duration_s=1.0))
    r.run()
    pos, quat = r.pose_at(r.time_s)
    np.testing.assert_allclose(pos, r.position)
    np.testing.assert_allclose(quat, r.quaternion)
    with pytest.raises(ValueError, match=r"must lie within the last physics step"):
        r.pose_at(r.time_s - 0.5 * r.dt_s)


def test_obstacle_contact_is_recorded_once_not_raised():
    from dm_control import mjcf

    from uavsim.paths import models_dir

    arena = mjcf.RootElement(model="world")
    arena.worldbody.add("geom", name="floor", type="plane", size=[0, 0, 1])
    arena.worldbody.add("geom", name="mast", type="cylinder", size=[0.5, 60], pos=[0, 30, 60])
    aircraft = mjcf.from_path(str(models_dir() / "aircraft/aerosonde4/aerosonde4.xml"))
    aircraft.find("joint", "root").remove()
    arena.worldbody.attach(aircraft).add("freejoint")
    model = mujoco.MjModel.from_xml_string(arena.to_xml_string(), arena.get_assets())
    r = Runner(FlightScenario(duration_s=6.0), model, mujoco.MjData(model))
    try:
        r.run()
    except (SimulationDiverged, GroundCollision):
        pass
    assert r.contacts and r.contacts[0][1] == "mast"
    assert 1.5 < r.contacts[0][0] < 3.0          # 30 m at 12 m/s, less the nose length
    # recorded when a contact begins, not at every control tick while it lasts
    assert sum(g == "mast" for _, g in r.contacts) < 0.1 * 6.0 * 50


def test_course_is_held_over_ground_in_a_crosswind():
    """Wind (4 m/s towards east) while tracking north: the ground course is held, the nose crabs into the wind."""
    sc = FlightScenario(duration_s=40.0, initial_airspeed_mps=12.0, wind_mps=(4.0, 0.0, 0.0), commands=(
        (2.0, Command(airspeed_mps=12.0, course_rad=math.radians(90.0), altitude_m=100.0)),
        (20.0, Command(airspeed_mps=12.0, course_rad=0.0, altitude_m=100.0))))
    log = Runner(sc).run()
    tail = slice(-250, None)
    assert np.max(np.abs(log.column("course_deg")[tail])) < 0.5
    crab = math.degrees(-math.asin(4.0 / 12.0))
    assert np.mean(log.column("yaw_deg")[tail]) == pytest.approx(crab, abs=0.5)
    assert np.max(np.abs(log.column("airspeed_mps")[tail] - 12.0)) < 0.1
    assert np.max(np.abs(log.column("z_m")[tail] - 100.0)) < 0.5


def test_uavsim_demo_command(capsys, tmp_path):
    from uavsim.cli import main

    assert main(["demo", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "uavsim demo: airframe aerosonde4" in out and "result: OK" in out
    assert (tmp_path / "trajectory.csv").is_file()


def _mast_world_runner(duration_s: float, mover: bool = False) -> Runner:
    from dm_control import mjcf

    from uavsim.paths import models_dir

    arena = mjcf.RootElement(model="world")
    arena.worldbody.add("geom", name="floor", type="plane", size=[0, 0, 1])
    arena.worldbody.add("geom", name="mast", type="cylinder", size=[0.5, 60], pos=[0, 30, 60])
    if mover:
        arena.worldbody.add("body", name="bird", mocap=True, pos=[3, 15, 100]).add(
            "geom", name="bird", type="sphere", size=[0.4])
    aircraft = mjcf.from_path(str(models_dir() / "aircraft/aerosonde4/aerosonde4.xml"))
    aircraft.find("joint", "root").remove()
    arena.worldbody.attach(aircraft).add("freejoint")
    model = mujoco.MjModel.from_xml_string(arena.to_xml_string(), arena.get_assets())
    return Runner(FlightScenario(duration_s=duration_s), model, mujoco.MjData(model))


@pytest.mark.parametrize("mover", [False, True])
def test_contact_gate_changes_nothing_through_a_collision(mover):
    """Skipping the collision stage where no contact is possible (uavsim.flight.contact_gate) is exact: the same
    flight into a mast (and past a mocap bird) bit for bit, contacts included, with and without the gate."""
    runs = []
    for gated in (True, False):
        r = _mast_world_runner(4.0, mover)
        assert r.contact_gate is not None
        if mover:
            bid = mujoco.mj_name2id(r.model, mujoco.mjtObj.mjOBJ_BODY, "bird")
            mid = int(r.model.body_mocapid[bid])
            r.add_pre_step(lambda rr, mid=mid: rr.data.mocap_pos.__setitem__(mid, (3.0 - 1.5 * rr.time_s, 15.0, 100.0)))
        if not gated:
            r.contact_gate = None
        try:
            r.run()
        except (SimulationDiverged, GroundCollision):
            pass
        runs.append((r.log.as_dict(), list(r.contacts), r.n, int(r.model.opt.disableflags)))
        if gated:
            assert r.contact_gate.n_closed >= 1  # the collision stage was really skipped on the way
    (a, ca, na, fa), (b, cb, nb, fb) = runs
    assert ca and ca == cb and na == nb and fa == fb == 0
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_contact_gate_opens_only_near_a_geom():
    """Clear of the mast's box, the floor and the bird's sphere: no contact possible; within reach of any: possible."""
    from uavsim.flight.contact_gate import contact_possible

    r = _mast_world_runner(1.0, mover=True)
    g = r.contact_gate
    assert len(g.boxes) == 1 and len(g.planes) == 1 and len(g.mocap) == 1
    assert 1.88 < g.radius_m < 3.0  # half the 3.76 m span, plus the offsets of the collision geoms

    def possible(p):
        return contact_possible(np.array(p, dtype=float), g.radius_m, g.boxes, g.planes, g.mocap, r.data.mocap_pos)

    R = g.radius_m
    assert not possible([0.0, 0.0, 100.0])                   # 29.5 m from the mast's face
    assert possible([0.0, 29.5 - R + 0.01, 100.0])           # just within reach of the mast's face
    assert not possible([0.0, 29.5 - R - 0.01, 100.0])
    assert possible([0.5 + R - 0.01, 30.0, 119.0])           # beside the mast, below its top (z 120)
    assert not possible([0.0, 30.0, 120.0 + R + 0.01])       # above the top
    assert possible([500.0, 500.0, R - 0.01])                # the floor
    assert not possible([500.0, 500.0, R + 0.01])
    assert possible([3.0, 15.0 - 0.4 - R + 0.01, 100.0])     # the bird (0.4 m sphere at (3, 15, 100))
    assert not possible([3.0, 15.0 - 0.4 - R - 0.01, 100.0])
