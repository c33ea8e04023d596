"""The laser group hook (sensors.devices.laser_group): its compiled pose and exact cull against the
Python references, on the standard encounter's world."""

from pathlib import Path

import numpy as np
import pytest

from sensors.devices.base import SensorHook
from sensors.devices.hooks import sensor_hooks
from sensors.devices.laser_group import LaserGroupHook
from uavsim.encounter.scenario import load_scenario

SCEN = Path(__file__).resolve().parents[3] / "uavsim" / "scenarios"


def _ray_may_hit(px, py, pz, dx, dy, dz, rmax, planes, spheres, boxes=()):
    """Reference: whether the segment [p, p + rmax d] (d unit) crosses a plane, enters a box (c, R row-major,
    half sizes: the segment's points within half size + 1e-6 of the centre on every box axis, sampled
    exactly at the slab boundaries) or a sphere (c, r)."""
    eps = 1e-6
    for cx, cy, cz, nx, ny, nz in planes:
        h0 = (px - cx) * nx + (py - cy) * ny + (pz - cz) * nz
        h1 = h0 + rmax * (dx * nx + dy * ny + dz * nz)
        if min(h0, h1) <= eps and max(h0, h1) >= -eps:
            return True
    for b in boxes:
        c, R, h = np.array(b[:3]), np.array(b[3:12]).reshape(3, 3), np.array(b[12:15])
        o, v = R.T @ (np.array([px, py, pz]) - c), R.T @ np.array([dx, dy, dz])
        # the candidate parameters: the ends and every slab crossing; inside if one of them is in all slabs
        cand = [0.0, rmax] + [(sgn * hh - oo) / vv for oo, vv, hh in zip(o, v, h) if vv != 0.0 for sgn in (-1, 1)]
        if any(-eps <= s <= rmax + eps and np.all(np.abs(o + s * v) <= h + 1e-9) for s in cand):
            return True
    for cx, cy, cz, r in spheres:
        rx, ry, rz = cx - px, cy - py, cz - pz
        tca = min(max(rx * dx + ry * dy + rz * dz, 0.0), rmax)
        gx, gy, gz = rx - tca * dx, ry - tca * dy, rz - tca * dz
        if gx * gx + gy * gy + gz * gz <= r * r:
            return True
    return False


def test_laser_cull_never_drops_a_ray_that_hits_within_range():
    """The laser hook's bounding-sphere/plane cull is exact: every culled ray is a miss within range,
    on rays aimed near the standard encounter's obstacles (static tower, movers, ground) at random times."""
    from sensors.devices.laser_group import cull_geometry
    from uavsim.encounter.closed_loop import build

    s = load_scenario(SCEN / "standard.toml")
    world, runner, _, _ = build(s, record=False)
    cull, planes, static, movers, boxes = cull_geometry(world)
    assert cull and planes and boxes and movers   # the tower is a box, tested as one
    rc, rng = world.raycaster, np.random.default_rng(5)
    rmax, culled, hits = 100.0, 0, 0
    for _ in range(3000):
        t = float(rng.uniform(0.0, 60.0))
        centres = world.motion.positions(t)
        target = centres[rng.integers(len(centres))] + rng.normal(size=3) * 4.0
        u = rng.normal(size=3)
        o = target + u / np.linalg.norm(u) * rng.uniform(10.0, 130.0)
        o[2] = max(o[2], 1.0)
        d = (target - o) / np.linalg.norm(target - o)
        spheres = static + [(ax + vx * t, ay + vy * t, az + vz * t, r) for ax, ay, az, vx, vy, vz, r in movers]
        dist, _ = rc.ray(o, d, t, unit=True)
        if dist <= rmax:
            hits += 1
        if not _ray_may_hit(*o, *d, rmax, planes, spheres, boxes):
            culled += 1
            assert not dist <= rmax, (o, d, t, dist)
    assert culled > 300 and hits > 300  # both cases well exercised
    # rays through the tower's bounding sphere (60 m across the middle) that pass close by the 6 x 6 m box
    # or graze it: the box test culls most of them, and every culled one misses within range
    (bx, by, bz), R, h = boxes[0][:3], np.array(boxes[0][3:12]).reshape(3, 3), np.array(boxes[0][12:15])
    in_sphere = 0
    for _ in range(3000):
        t = float(rng.uniform(0.0, 60.0))
        target = np.array([bx, by, bz]) + R @ (h * rng.uniform(-1.0, 1.0, 3) + rng.normal(size=3) * 2.0)
        o = target + np.array([*rng.normal(size=2) * 40.0, rng.normal() * 5.0])
        d = (target - o) / np.linalg.norm(target - o)
        o = o - d * rng.uniform(0.0, 20.0)
        dist, _ = rc.ray(o, d, t, unit=True)
        spheres = static + [(ax + vx * t, ay + vy * t, az + vz * t, r) for ax, ay, az, vx, vy, vz, r in movers]
        if not _ray_may_hit(*o, *d, rmax, planes, spheres, boxes):
            in_sphere += 1
            assert not dist <= rmax, (o, d, t, dist)
    assert in_sphere > 300


def test_compiled_laser_cull_matches_the_python_reference():
    """sensors.devices.laser_kernel.segment_may_hit gives the plain-Python segment test's verdict on every ray,
    movers included."""
    from sensors.devices.laser_group import cull_geometry
    from sensors.devices.laser_kernel import segment_may_hit
    from uavsim.encounter.closed_loop import build

    s = load_scenario(SCEN / "standard.toml")
    world, _, _, _ = build(s, record=False)
    _, planes, static, movers, boxes = cull_geometry(world)
    pa, ma, ba = (np.array(x, dtype=float) for x in (planes, movers, boxes))
    sa = np.array(static, dtype=float).reshape(-1, 4)
    rng = np.random.default_rng(11)
    agree = hits = 0
    for _ in range(3000):
        t = float(rng.uniform(0.0, 60.0))
        centres = world.motion.positions(t)
        target = centres[rng.integers(len(centres))] + rng.normal(size=3) * 6.0
        o = target + rng.normal(size=3) * 60.0
        d = (target - o) / np.linalg.norm(target - o)
        rmax = float(rng.uniform(5.0, 120.0))
        spheres = static + [(ax + vx * t, ay + vy * t, az + vz * t, r) for ax, ay, az, vx, vy, vz, r in movers]
        ref = _ray_may_hit(*o, *d, rmax, planes, spheres, boxes)
        assert segment_may_hit(*o, *d, rmax, t, pa, sa, ba, ma) == ref
        hits += ref
        agree += 1
    assert 300 < hits < 2700  # both verdicts exercised


def test_compiled_laser_pose_matches_runner_pose_floats_at():
    """laser_tick_geometry's interpolated pose and rays equal Runner.pose_floats_at's, composed in numpy."""
    from sensors.devices.laser_kernel import laser_tick_geometry
    from uavsim.encounter.closed_loop import build

    s = load_scenario(SCEN / "standard.toml")
    _, runner, _, _ = build(s, record=False)
    rng = np.random.default_rng(3)
    table = np.array([[0.1, 1.88, 0.0, *(v / np.linalg.norm(v)), 0.2, 100.0]
                      for v in rng.normal(size=(3, 3))])
    e = np.zeros((0, 6))
    for _ in range(40):
        runner.step()
        t0, t1 = runner.step_endpoints()[:2]
        t = float(rng.uniform(t0, t1))
        rot, rays = np.empty(9), np.empty((3, 6))
        mask = laser_tick_geometry(t, t0, t1, *runner.step_endpoints()[2:], table, False,
                                   e, np.zeros((0, 4)), np.zeros((0, 15)), np.zeros((0, 7)), rot, rays)
        assert mask == 0b111
        x, y, z, w, i, j, k = runner.pose_floats_at(t)
        from uavsim.flight.attitude import quat_to_rotmat

        R = np.asarray(quat_to_rotmat(w, i, j, k), dtype=float).reshape(3, 3)
        np.testing.assert_allclose(rot.reshape(3, 3), R, atol=1e-14)
        for n in range(3):
            np.testing.assert_allclose(rays[n, :3], np.array([x, y, z]) + R @ table[n, :3], atol=1e-12)
            np.testing.assert_allclose(rays[n, 3:], R @ table[n, 3:6], atol=1e-14)
        assert laser_tick_geometry(t1 + 1.0, t0, t1, *runner.step_endpoints()[2:], table, False,
                                   e, np.zeros((0, 4)), np.zeros((0, 15)), np.zeros((0, 7)), rot, rays) == -1




def _standard_world_and_sensors(lasers_see_obstacles: bool = False):
    """The standard encounter's world, runner and sensor factory; with ``lasers_see_obstacles`` two
    static spheres and a mover are where the two lasers (+-69.2 deg) look within the first seconds."""
    from uavsim.encounter.closed_loop import build
    from uavsim.encounter.components import sensor_models
    from uavsim.encounter.scenario import scenario_from_dict, scenario_to_dict

    s = load_scenario(SCEN / "standard.toml")
    if lasers_see_obstacles:
        d = scenario_to_dict(s)
        ob = d["obstacles"][0]
        d["obstacles"] = [{**ob, "name": n, "position_m": p, "velocity_mps": v, "shape": {**ob["shape"], "radius_m": 3.0}}
                          for n, p, v in [("left", [-28.0, 20.0, 100.0], [0.0, 0.0, 0.0]),
                                          ("right", [28.0, 25.0, 100.0], [0.0, 0.0, 0.0]),
                                          ("mover", [-26.0, 40.0, 100.0], [0.0, 3.0, 0.0])]]
        s = scenario_from_dict(d)
    world, runner, _, _ = build(s, record=False)
    return s, world, runner, sensor_models


def test_sensor_hooks_group_the_lasers_at_one_rate_and_keep_the_others_single():
    s, world, _, sensor_models = _standard_world_and_sensors()
    sens = sensor_models(s, [np.random.default_rng(k) for k in range(len(s.sensors))])
    hooks = sensor_hooks(sens, world)
    groups = [h for h in hooks if isinstance(h, LaserGroupHook)]
    assert len(groups) == 1 and [m.sensor.sensor_id for m in groups[0].hooks] == ["laser_left", "laser_right"]
    assert groups[0].name == "laser_left+laser_right" and groups[0].rate_hz == 388.0
    assert sorted(m.sensor.sensor_id for h in hooks for m in h.hooks) == sorted(x.sensor_id for x in sens)
    assert all(isinstance(h, SensorHook) for h in sensor_hooks(sens, world, group_lasers=False))
    radar = next(x for x in sens if x.sensor_id.startswith("radar"))
    with pytest.raises(ValueError, match="LaserGroupHook sensors = .*single-ray rangefinders"):
        LaserGroupHook([radar], world)


def test_laser_group_tick_equals_each_lasers_own_hook_on_the_same_flight():
    """LaserGroupHook.tick and SensorHook.tick per laser, at the same tick times of one flight, with twin
    Generators: the same detections (times, truth, noisy ranges; sensor poses to rounding)."""
    s, world, runner, sensor_models = _standard_world_and_sensors(lasers_see_obstacles=True)

    def lasers():
        sens = sensor_models(s, [np.random.default_rng(k) for k in range(len(s.sensors))])
        return [x for x in sens if x.sensor_id.startswith("laser")]

    group, singles = LaserGroupHook(lasers(), world), [SensorHook(x, world) for x in lasers()]
    got = want = 0
    for _ in range(600):   # 3 s of flight towards the obstacles
        runner.step()
        t0, t1 = runner.step_endpoints()[:2]
        for t in np.arange(np.ceil(t0 * 388.0), np.floor(t1 * 388.0) + 1) / 388.0:
            a = group.tick(float(t), runner)
            b = [d for h in singles for d in h.tick(float(t), runner)]
            assert [(d.t_s, d.sensor_id, d.truth_id) for d in a] == [(d.t_s, d.sensor_id, d.truth_id) for d in b]
            for x, y in zip(a, b):
                np.testing.assert_allclose(x.value, y.value, rtol=0, atol=1e-9)
                np.testing.assert_allclose(x.sensor_position_m, y.sensor_position_m, rtol=0, atol=1e-9)
            got, want = got + len(a), want + len(b)
    assert got > 20 and [h.n_measurements for h in group.hooks] == [h.n_measurements for h in singles]


def test_range_rate_sensors_move_with_the_lever_arm():
    """SensorHook.pose_from_runner: a range-rate device's velocity is v + omega x (R offset), here with a
    runner mock in a steady yaw (omega along body z) and the sensor 2 m out on the left wing."""
    from sensors.devices.mount import Mount
    from sensors.devices.presets import make_sensor, preset

    _, world, _, _ = _standard_world_and_sensors()
    cfg = preset("usharp_patch", noise=False, mount=Mount("laser_left"))
    cfg = type(cfg)(**{**{f: getattr(cfg, f) for f in cfg.__dataclass_fields__}, "gives_range_rate": True})
    hook = SensorHook(make_sensor(cfg), world)

    class Runner:
        velocity = np.array([0.0, 15.0, 0.0])
        body_rates_flu = np.array([0.0, 0.0, 0.3])

        @staticmethod
        def pose_floats_at(t_s):
            return 0.0, 0.0, 100.0, 1.0, 0.0, 0.0, 0.0

    pose = hook.pose_from_runner(0.0, Runner())
    lever = pose.position_m - np.array([0.0, 0.0, 100.0])
    np.testing.assert_allclose(pose.velocity_mps, Runner.velocity + np.cross([0.0, 0.0, 0.3], lever), atol=1e-12)
    assert abs(lever[1]) > 1.0   # a real lever arm


def test_laser_group_miss_sink_gives_the_misses_cast_and_leaves_the_detections_alone():
    """``miss_sink`` (the rays fitter's free space) gets exactly the cast rays without a return within
    reach, in the world frame at their tick time, and draws nothing: the detections are those of a twin
    group without it, bit for bit."""
    from uavsim.encounter.closed_loop import build
    from uavsim.encounter.components import sensor_models
    from uavsim.encounter.scenario import scenario_from_dict, scenario_to_dict

    d = scenario_to_dict(load_scenario(SCEN / "standard.toml"))
    ob = d["obstacles"][0]
    # left: a flat ellipsoid 1.5 m above the laser's line (inside its bounding sphere, so cast, and missed; a
    # static box would be culled as a box, exactly, and never cast); right: a ball
    d["obstacles"] = [{**ob, "name": "plate", "position_m": [-28.0, 20.0, 101.5], "velocity_mps": [0.0, 0.0, 0.0],
                       "shape": {"kind": "ellipsoid", "a_m": 4.0, "b_m": 4.0, "c_m": 0.5}},
                      {**ob, "name": "ball", "position_m": [28.0, 25.0, 100.0], "velocity_mps": [0.0, 0.0, 0.0],
                       "shape": {**ob["shape"], "radius_m": 3.0}}]
    s = scenario_from_dict(d)
    world, runner, _, _ = build(s, record=False)

    def lasers():
        sens = sensor_models(s, [np.random.default_rng(k) for k in range(len(s.sensors))])
        return [x for x in sens if x.sensor_id.startswith("laser")]

    with_sink, plain = LaserGroupHook(lasers(), world), LaserGroupHook(lasers(), world)
    misses = []
    with_sink.miss_sink = lambda sid, t, o, d: misses.append((sid, t.copy(), o.copy(), d.copy()))
    n_det = 0
    for _ in range(600):
        runner.step()
        t0, t1 = runner.step_endpoints()[:2]
        for t in np.arange(np.ceil(t0 * 388.0), np.floor(t1 * 388.0) + 1) / 388.0:
            a, b = with_sink.tick(float(t), runner), plain.tick(float(t), runner)
            assert [(d.t_s, d.sensor_id, d.value.tobytes()) for d in a] == [(d.t_s, d.sensor_id, d.value.tobytes())
                                                                            for d in b]
            n_det += len(a)
    assert n_det > 20 and len(misses) > 20
    rc = world.raycaster
    for sid, t, o, d in misses[:: max(1, len(misses) // 200)]:
        assert sid in ("laser_left", "laser_right") and t.shape == (1,) and o.shape == d.shape == (1, 3)
        assert abs(np.linalg.norm(d[0]) - 1.0) < 1e-12
        dist, _ = rc.ray(o[0], d[0], float(t[0]), unit=True)
        assert not dist <= 100.0   # no return within the LW20/C's reach


def test_laser_group_miss_sink_gets_the_culled_rays_too_and_every_tick_gives_a_hit_or_a_miss():
    """The rays the exact cull drops are misses (no geom within reach), and the sink gets them: with a
    ball beside the beam (its bounding sphere is the ball, so a near miss is culled, not cast) every tick
    of every laser is either a detection or a miss, and the culled misses pass the ball within metres."""
    from uavsim.encounter.closed_loop import build
    from uavsim.encounter.components import sensor_models
    from uavsim.encounter.scenario import scenario_from_dict, scenario_to_dict

    d = scenario_to_dict(load_scenario(SCEN / "standard.toml"))
    ob = d["obstacles"][0]
    d["obstacles"] = [{**ob, "name": "ball", "position_m": [28.0, 25.0, 100.0], "velocity_mps": [0.0, 0.0, 0.0],
                       "shape": {**ob["shape"], "radius_m": 3.0}}]
    s = scenario_from_dict(d)
    world, runner, _, _ = build(s, record=False)
    sens = sensor_models(s, [np.random.default_rng(k) for k in range(len(s.sensors))])
    group = LaserGroupHook([x for x in sens if x.sensor_id.startswith("laser")], world)
    misses = []
    group.miss_sink = lambda sid, t, o, dd: misses.append((sid, float(t[0]), o[0].copy(), dd[0].copy()))
    n_det = n_ticks = 0
    for _ in range(800):
        runner.step()
        t0, t1 = runner.step_endpoints()[:2]
        for t in np.arange(np.ceil(t0 * 388.0), np.floor(t1 * 388.0) + 1) / 388.0:
            n_det += len(group.tick(float(t), runner))
            n_ticks += 1
    n_lasers = len(group.hooks)
    assert n_det > 10 and n_det + len(misses) == n_ticks * n_lasers
    centre = np.array([28.0, 25.0, 100.0])
    near = []
    for _sid, t, o, dd in misses:
        along = float((centre - o) @ dd)
        near.append(float(np.linalg.norm(centre - o - max(0.0, min(along, 100.0)) * dd)))
        dist, _ = world.raycaster.ray(o, dd, t, unit=True)
        assert not dist <= 100.0
    near = np.array(near)
    assert np.any((near > 3.0) & (near < 4.0))   # culled rays that pass within 1 m of the ball's surface


def test_miss_rows_become_one_sink_call_in_tick_then_member_order():
    """The compiled loop's miss rows (a tick's time, then each member's origin and direction) are given as
    ``tick`` gives them: tick by tick, member by member, with each ray's own sensor id."""
    from sensors.devices.laser_group import miss_rows_as_rays

    rows = np.array([[0.5, 1, 2, 3, 0, 1, 0, 4, 5, 6, 1, 0, 0],
                     [0.6, 7, 8, 9, 0, 0, 1, 10, 11, 12, 0, 1, 0]], dtype=float)
    ids, t, o, d = miss_rows_as_rays(("left", "right"), rows)
    assert ids == ["left", "right", "left", "right"]
    np.testing.assert_array_equal(t, [0.5, 0.5, 0.6, 0.6])
    np.testing.assert_array_equal(o, [[1, 2, 3], [4, 5, 6], [7, 8, 9], [10, 11, 12]])
    np.testing.assert_array_equal(d, [[0, 1, 0], [1, 0, 0], [0, 0, 1], [0, 1, 0]])
