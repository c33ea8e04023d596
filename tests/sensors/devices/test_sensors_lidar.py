"""Scanning lidar: schedule, each ray at its own time and pose (motion smear), movers, tilt."""

import math

import numpy as np
import pytest
from world_support import make_world

from sensors.devices.lidar import Lidar, SweepPattern, linear_pose_track
from sensors.devices.presets import preset
from sensors.frames import SensorPose, rot_z
from uavsim.world.obstacles import Linear, Obstacle, Shape, Static

WALL_X = 49.0
WALL = Obstacle("wall", Shape.BOX, (1.0, 100.0, 30.0), Static((WALL_X + 1.0, 0.0, 50.0)))


def test_schedule_bounce_and_sawtooth():
    lid = Lidar(preset("lw20c_lidar", noise=False, fov_h_deg=2.0))
    assert lid.config.n_positions == 5 and lid.config.rays_per_sweep == 4
    assert lid.position_index(np.arange(10)).tolist() == [0, 1, 2, 3, 4, 3, 2, 1, 0, 1]
    saw = Lidar(preset("lw20c_lidar", noise=False, fov_h_deg=2.0, pattern=SweepPattern.SAWTOOTH))
    assert saw.position_index(np.arange(7)).tolist() == [0, 1, 2, 3, 4, 0, 1]
    k = lid.ray_numbers(0.0, 1.0)
    assert k[0] == 1 and k[-1] == 388 and len(k) == 388
    assert np.allclose(np.degrees(lid.config.servo_angles_rad[[0, -1]]), [-1.0, 1.0])
    full = preset("lw20c_lidar", fov_h_deg=360.0)
    assert full.n_positions == 720


def test_thesis_setting_sweeps_50_times_a_second():
    for fov in (30.0, 35.0, 70.0):
        lid = Lidar(preset("lw20c_lidar_thesis", noise=False, fov_h_deg=fov))
        k = lid.ray_numbers(0.0, 1.0)
        idx = lid.position_index(k)
        # servo reversals (ends of sweeps) in one second: one every rays_per_sweep rays
        ends = np.sum((idx == 0) | (idx == lid.config.n_positions - 1))
        assert ends == 50 and len(k) == 50 * lid.config.rays_per_sweep
        assert lid.config.sweep_period_s == pytest.approx(0.02)


def test_sweep_over_a_wall_smears_with_the_aircraft_motion():
    """Flying at the wall at 15 m/s while yawing at 0.5 rad/s: each ray's range matches the
    analytic hit from the pose at its own time; a sweep assumed instantaneous would be off by metres."""
    w = make_world([WALL])
    lid = Lidar(preset("lw20c_lidar", noise=False))
    v, yaw_rate, p0 = np.array([15.0, 3.0, 0.0]), 0.5, np.array([0.0, 0.0, 50.0])

    def track(times):
        t = np.atleast_1d(times)
        return p0 + v * t[:, None], np.stack([rot_z(yaw_rate * ti) for ti in t])

    scan = lid.sweep(0.0, track, w)
    assert len(scan.t_s) == lid.config.rays_per_sweep == 140
    assert scan.t_s[-1] - scan.t_s[0] == pytest.approx(139 / 388.0)
    az = lid.config.servo_angles_rad[lid.position_index(scan.index)]
    px = p0[0] + v[0] * scan.t_s
    expected = (WALL_X - px) / np.cos(az + yaw_rate * scan.t_s)
    assert np.all(np.isfinite(scan.range_m))
    assert np.max(np.abs(scan.range_m - expected)) < 1e-9
    # world hit points all lie on the wall plane
    assert np.allclose(scan.hit_points_world()[:, 0], WALL_X, atol=1e-9)
    # where on the wall each ray lands, analytically, from the pose at its own time
    y_hit = p0[1] + v[1] * scan.t_s + (WALL_X - px) * np.tan(az + yaw_rate * scan.t_s)
    assert np.max(np.abs(scan.hit_points_world()[:, 1] - y_hit)) < 1e-9
    # the smear: a sweep taken as instantaneous (all rays from the start pose) puts the
    # points metres away (5.4 m flown and 10 deg of yaw during the 0.36-s sweep)
    y_frozen = p0[1] + (WALL_X - p0[0]) * np.tan(az)
    assert np.max(np.abs(y_hit - y_frozen)) > 5.0
    assert np.max(np.abs((WALL_X - p0[0]) / np.cos(az) - scan.range_m)) > 1.0
    # detections carry each ray's own time and sensor pose
    dets = lid.detections(scan, w)
    assert len(dets) == 140
    k = 77
    assert dets[k].t_s == scan.t_s[k] and np.allclose(dets[k].sensor_position_m, p0 + v * scan.t_s[k])
    assert dets[k].value[1] == pytest.approx(az[k])


def test_span_and_single_ray_measure_agree():
    w = make_world([WALL])
    lid = Lidar(preset("lw20c_lidar", noise=False))
    pa, pb = SensorPose([0, 0, 50.0], np.eye(3)), SensorPose([0.15, 0.0, 50.0], rot_z(0.01))
    track = linear_pose_track(pa, 0.0, pb, 0.01)
    span = lid.measure_span(0.0, 0.01, track, w)
    assert [round(d.t_s * 388) for d in span] == [1, 2, 3]
    for d in span:
        P, R = track(np.array([d.t_s]))
        single = lid.measure(d.t_s, SensorPose(P[0], R[0]), w)
        assert np.allclose(single[0].value, d.value, atol=1e-12)


def test_lidar_sees_a_mover_at_each_ray_time_and_range_limit():
    # a ball crossing the boresight; at the time of each ray the ball is where the motion says
    ball = Obstacle("ball", Shape.SPHERE, (1.0,), Linear((30.0, -12.0, 50.0), (0.0, 40.0, 0.0)))
    w = make_world([ball])
    lid = Lidar(preset("lw20c_lidar", noise=False))
    track = lambda t: (np.tile([0.0, 0.0, 50.0], (len(np.atleast_1d(t)), 1)), np.tile(np.eye(3), (len(np.atleast_1d(t)), 1, 1)))
    scan = lid.scan(0.0, 0.72, track, w)
    hits = np.isfinite(scan.range_m)
    assert hits.sum() >= 2
    centres = ball.position_at(scan.t_s[hits])
    pts = scan.hit_points_world()
    assert np.allclose(np.linalg.norm(pts - centres, axis=1), 1.0, atol=1e-9)
    # beyond 100 m: nothing
    far = make_world([Obstacle("wall", Shape.BOX, (1.0, 500.0, 30.0), Static((102.0, 0.0, 50.0)))])
    assert not np.any(np.isfinite(lid.scan(0.0, 0.3, track, far).range_m))


def test_tilted_scan_plane():
    w = make_world([WALL])
    tilt = 10.0
    lid = Lidar(preset("lw20c_lidar", noise=False, tilt_deg=tilt))
    track = lambda t: (np.tile([0.0, 0.0, 50.0], (len(np.atleast_1d(t)), 1)), np.tile(np.eye(3), (len(np.atleast_1d(t)), 1, 1)))
    scan = lid.sweep(0.0, track, w)
    pts = scan.hit_points_world()
    # a plane tilted up about y meets the wall x = 49 along z - 50 = 49 tan(tilt)
    assert np.allclose(pts[:, 2] - 50.0, WALL_X * math.tan(math.radians(tilt)), atol=1e-9)


def test_miss_sink_gets_the_rays_without_a_return_and_changes_no_detection():
    """``Lidar.miss_sink`` gets the rays of ``scan`` and ``measure`` that found no return within reach
    (world origin and unit direction at their time); the hits and detections are unchanged."""
    w = make_world([WALL])
    lid, twin = Lidar(preset("lw20c_lidar", noise=False)), Lidar(preset("lw20c_lidar", noise=False))
    got = []
    lid.miss_sink = lambda sid, t, o, d: got.append((sid, t.copy(), o.copy(), d.copy()))
    pose = SensorPose([0, 0, 50.0], rot_z(0.6))   # the sweep runs off the wall's end: hits and misses
    track = linear_pose_track(pose, 0.0, pose, 1.0)
    scan, ref = lid.scan(0.0, 0.72, track, w), twin.scan(0.0, 0.72, track, w)
    np.testing.assert_array_equal(scan.range_m, ref.range_m)
    t = np.concatenate([g[1] for g in got])
    miss = ~np.isfinite(scan.range_m)
    assert 0 < miss.sum() < len(miss)
    np.testing.assert_array_equal(t, scan.t_s[miss])
    d = np.concatenate([g[3] for g in got])
    np.testing.assert_allclose(d, np.einsum("nij,nj->ni", scan.rotation[miss], scan.direction_sensor[miss]), atol=1e-12)
    got.clear()
    k = int(np.flatnonzero(miss)[0])
    tk = float(scan.t_s[k])
    assert lid.measure(tk, pose, w) == [] and twin.measure(tk, pose, w) == []
    assert len(got) == 1 and got[0][0] == "lidar_nose" and got[0][1][0] == tk
    np.testing.assert_allclose(got[0][3][0], d[0], atol=1e-12)   # the scan's first miss, as measure casts it
    np.testing.assert_allclose(got[0][2][0], [0.0, 0.0, 50.0], atol=0)
    kh = int(np.flatnonzero(~miss)[0])
    assert len(lid.measure(float(scan.t_s[kh]), pose, w)) == 1 and len(got) == 1
