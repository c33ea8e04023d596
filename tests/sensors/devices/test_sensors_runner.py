"""Sensors bound to the real runner: the aerosonde4 airframe in a built world, obstacles
moved by a pre-step hook, radar at 90 Hz and lidar rays at their own times."""

import math

import numpy as np
import pytest
from world_support import make_world

from sensors.devices.base import attach_group_to_runner, attach_to_runner
from sensors.devices.lidar import Lidar, attach_lidar_to_runner
from sensors.devices.mount import Mount
from sensors.devices.presets import make_sensor, preset
from sensors.frames import detection_point_world
from uavsim.world.obstacles import Linear, Obstacle, Shape, Static

runner_mod = pytest.importorskip("uavsim.flight.runner")
scen_mod = pytest.importorskip("uavsim.flight.flight_scenario")


def _point(d):
    r, az, el = d.value
    u = d.sensor_rotation @ np.array([math.cos(az) * math.cos(el), math.sin(az) * math.cos(el), math.sin(el)])
    p = d.sensor_position_m + r * u
    assert np.allclose(detection_point_world(d), p, atol=1e-9)
    return p


def test_radar_and_lidar_on_the_runner():
    ball = Obstacle("ball", Shape.SPHERE, (2.0,), Static((0.0, 70.0, 100.0)))
    bird = Obstacle("bird", Shape.SPHERE, (0.5,), Linear((-20.0, 40.0, 100.0), (10.0, 0.0, 0.0)))
    wall = Obstacle("wall", Shape.BOX, (60.0, 1.0, 30.0), Static((0.0, 96.0, 100.0)))
    w = make_world([ball, bird, wall], airframe="real", position=(0.0, 0.0, 100.0))
    sc = scen_mod.FlightScenario(initial_position_m=(0.0, 0.0, 100.0), duration_s=1.0)
    r = runner_mod.Runner(sc, w.model, w.data, prefix=w.airframe_prefix)
    w.bind_runner(r)
    radar = attach_to_runner(make_sensor(preset("usharp_patch", noise=False)), r, w)
    lidar = attach_lidar_to_runner(Lidar(preset("lw20c_lidar", noise=False, fov_h_deg=90.0)), r, w)
    lasers = attach_group_to_runner([make_sensor(preset("lw20c", noise=False, name="laser_left",
                                                        mount=Mount("laser_left", azimuth_deg=3.0))),
                                     make_sensor(preset("lw20c", noise=False, name="laser_right",
                                                        mount=Mount("laser_right", azimuth_deg=-3.0)))], r, w)
    r.run(1.0)
    # two lasers on one hook, 389 ticks each (k / 388 s, k = 0..388), both seeing the wall at y = 95
    for h in lasers.hooks:
        assert h.n_measurements == 389
        got = h.deliver(1.0)
        assert len(got) == 389 and all(d.truth_id == 2 for d in got)
        for d in got:
            assert abs(_point(d)[1] - 95.0) < 1e-6
    dets = radar.deliver(1.0)
    assert radar.n_measurements == 91  # ticks at k / 90 s, k = 0..90
    ball_hits = [d for d in dets if d.truth_id == 0]
    assert len(ball_hits) == 91
    for d in ball_hits:
        truth = np.linalg.norm(np.array([0.0, 70.0, 100.0]) - d.sensor_position_m) - 2.0
        assert abs(d.value[0] - truth) < 1e-6
    ys = np.array([d.sensor_position_m[1] for d in ball_hits])
    assert np.all(np.diff(ys) > 0) and 10.0 < ys[-1] - ys[0] < 14.0  # flying north at about 12 m/s
    # the bird: seen where it is at each radar tick (the reported point is on its surface
    # then; near the FOV edge it is the nearest point inside the FOV, not the nearest overall)
    bird_hits = [d for d in dets if d.truth_id == 1]
    assert bird_hits
    for d in bird_hits:
        c = bird.position_at(d.t_s)
        assert abs(np.linalg.norm(_point(d) - c) - 0.5) < 1e-6
        assert d.value[0] >= np.linalg.norm(c - d.sensor_position_m) - 0.5 - 1e-6
    # lidar: 388 rays per second, each at its own time; hit points on the wall, ball or bird surfaces
    ld = lidar.deliver(1.0)
    # 388 rays/s is above the 200 Hz physics rate: batched per step, each ray at its own time
    assert lidar.per_step and lidar.n_rays == 389 and len(ld) > 150
    assert all(abs(d.t_s * 388 - round(d.t_s * 388)) < 1e-6 for d in ld)
    for d in ld:
        pt = _point(d)
        if d.truth_id == 2:
            assert abs(pt[1] - 95.0) < 1e-6
        elif d.truth_id == 0:
            assert abs(np.linalg.norm(pt - [0.0, 70.0, 100.0]) - 2.0) < 1e-6
        elif d.truth_id == 1:
            assert abs(np.linalg.norm(pt - bird.position_at(d.t_s)) - 0.5) < 1e-6


def test_thesis_lidar_per_physics_step_on_the_runner():
    """7,000 rays/s (50 sweeps/s) > 200 Hz physics: rays batched per step, each at its own time."""
    wall = Obstacle("wall", Shape.BOX, (80.0, 1.0, 30.0), Static((0.0, 60.0, 100.0)))
    w = make_world([wall], airframe="real", position=(0.0, 0.0, 100.0))
    sc = scen_mod.FlightScenario(initial_position_m=(0.0, 0.0, 100.0), duration_s=0.2)
    r = runner_mod.Runner(sc, w.model, w.data, prefix=w.airframe_prefix)
    lid = attach_lidar_to_runner(Lidar(preset("lw20c_lidar_thesis", noise=False)), r, w)
    r.run(0.2)
    assert lid.per_step and lid.n_rays == 1401  # k = 0..1400 at k / 7000 s
    got = lid.deliver(1.0)
    ks = sorted(round(d.t_s * 7000) for d in got)
    assert ks[0] == 0 and len(set(ks)) == len(ks)
    for d in got:
        assert abs(_point(d)[1] - 59.0) < 1e-6   # every hit on the wall face, from its own pose
    ys = np.array([d.sensor_position_m[1] for d in got])
    assert ys.max() - ys.min() > 2.0            # the aircraft moved during the scan


def test_detection_point_world_equals_p_plus_r_at_local_byte_for_byte():
    """detection_point_world's ndarray.dot (C-contiguous float64 rotations, as the radar's poses) ==
    p + R @ local (matmul, the reference) byte for byte; other rotations take ``@`` itself."""
    from sensors.detection import Frame, fast_detection

    rng = np.random.default_rng(21)
    cov = np.diag([0.1, 1e-4, 1e-4])
    for k in range(3000):
        out = rng.standard_normal(12) * 10.0 ** rng.uniform(-2, 3)
        p, R = out[:3], out[3:].reshape(3, 3)   # the compiled pose's layout (views of one buffer)
        if k % 3 == 1:
            R = np.ascontiguousarray(R.T).T     # F-ordered: the fallback
        r, az, el = float(rng.uniform(0.5, 400)), float(rng.uniform(-3.1, 3.1)), float(rng.uniform(-1.5, 1.5))
        d = fast_detection(0.1, "radar", Frame.SPHERICAL, np.array([r, az, el]), cov, p, R)
        ce = math.cos(el)
        ref = p + R @ np.array([r * ce * math.cos(az), r * ce * math.sin(az), r * math.sin(el)])
        assert detection_point_world(d).tobytes() == ref.tobytes()
