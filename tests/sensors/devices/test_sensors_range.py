"""Rangefinder, ultrasonic, radar, camera and ADS-B against known geometry (noise off),
FOV edges, range limits, occlusion, movers at the measurement time, the own airframe."""

import math

import numpy as np
import pytest
from world_support import make_world

from sensors.detection import Frame
from sensors.devices.base import SensorHook
from sensors.devices.mount import Mount
from sensors.devices.presets import make_sensor, preset
from sensors.devices.rangefinder import Beam
from sensors.frames import SensorPose, rot_z
from uavsim.world.obstacles import Linear, Obstacle, Shape, Static

O = np.array([0.0, 0.0, 50.0])
POSE = SensorPose(O, np.eye(3))


def sensor(name, **kw):
    return make_sensor(preset(name, noise=False, **kw))


def test_rangefinder_ray_and_cone():
    w = make_world([Obstacle("wall", Shape.BOX, (1.0, 20.0, 20.0), Static((31.0, 0.0, 50.0))),
                    Obstacle("pole", Shape.CYLINDER, (0.05, 30.0), Static((10.0, 0.02, 50.0)))])
    dets = sensor("lw20c").measure(0.0, POSE, w)
    assert len(dets) == 1 and dets[0].frame is Frame.SPHERICAL
    assert abs(dets[0].value[0] - (10.0 - math.sqrt(0.05 ** 2 - 0.02 ** 2))) < 1e-9 and dets[0].truth_id == 1
    # 0.3-deg beam at 10 m is 5 cm wide: a cone (nearest hit) still sees a thin pole 4 cm off axis
    far_pole = make_world([Obstacle("wall", Shape.BOX, (1.0, 20.0, 20.0), Static((31.0, 0.0, 50.0))),
                           Obstacle("pole", Shape.CYLINDER, (0.01, 30.0), Static((10.0, 0.03, 50.0)))])
    assert sensor("lw20c").measure(0.0, POSE, far_pole)[0].truth_id == 0
    cone = sensor("lw20c", beam=Beam.CONE, cone_rings=3).measure(0.0, POSE, far_pole)
    assert cone[0].truth_id == 1 and cone[0].value[0] < 10.0
    # range limit: SF30/C reaches 50 m; the wall at 30 m is seen, at 60 m it is not
    far = make_world([Obstacle("wall", Shape.BOX, (1.0, 20.0, 20.0), Static((61.0, 0.0, 50.0)))])
    assert sensor("sf30c").measure(0.0, POSE, far) == [] and len(sensor("sf30d").measure(0.0, POSE, far)) == 1


def test_rangefinder_never_sees_own_airframe():
    obs = [Obstacle("behind", Shape.BOX, (1.0, 5.0, 5.0), Static((-20.0, 0.0, 50.0)))]
    for airframe in ("standin", "real"):
        w = make_world(obs, airframe=airframe)
        # mounted on the nose looking backwards: the ray passes through the whole fuselage
        cfg = preset("lw20c", noise=False, mount=Mount("laser_nose", azimuth_deg=180.0))
        hook = SensorHook(make_sensor(cfg), w)
        p, R = w.aircraft_pose()
        dets = hook.measure_at(0.0, (p, R))
        assert len(dets) == 1 and dets[0].truth_id == 0
        assert abs(dets[0].value[0] - (hook.sensor_pose(p, R).position_m[0] + 19.0)) < 1e-9


def test_ultrasonic_nearest_echo_in_beam():
    w = make_world([Obstacle("wall", Shape.BOX, (0.5, 5.0, 5.0), Static((6.5, 0.0, 50.0))),
                    Obstacle("post", Shape.CYLINDER, (0.1, 5.0), Static((4.0, 1.2, 50.0)))])
    det = sensor("mb1202").measure(0.0, POSE, w)
    assert len(det) == 1 and det[0].truth_id == 1  # the post is 17 deg off axis, inside the 50-deg beam
    assert 4.0 - 0.1 <= math.hypot(4.0, 1.2) - 0.1 <= det[0].value[0] + 1e-9 < 4.4
    assert det[0].covariance[1, 1] == pytest.approx((math.radians(25.0) / 2) ** 2)
    assert sensor("mb1242", fov_h_deg=10.0, fov_v_deg=10.0).measure(0.0, POSE, w)[0].truth_id == 0
    far = make_world([Obstacle("wall", Shape.BOX, (0.5, 5.0, 5.0), Static((8.0, 0.0, 50.0)))])
    assert sensor("mb1222").measure(0.0, POSE, far) and not sensor("mb1242").measure(0.0, POSE, far)


def test_radar_reports_the_nearest_point_exactly():
    w = make_world([Obstacle("ball", Shape.SPHERE, (2.0,), Static((60.0, 10.0, 55.0))),
                    Obstacle("box", Shape.BOX, (1.0, 3.0, 2.0), Static((40.0, -12.0, 50.0)))])
    dets = {d.truth_id: d for d in sensor("usharp_patch").measure(0.0, POSE, w)}
    c = np.array([60.0, 10.0, 55.0]) - O
    r, az, el = dets[0].value
    assert abs(r - (np.linalg.norm(c) - 2.0)) < 1e-9
    assert abs(az - math.atan2(c[1], c[0])) < 1e-9 and abs(el - math.atan2(c[2], math.hypot(c[0], c[1]))) < 1e-9
    # the box's nearest point is on its near face, at the corner region closest to the sensor (y = -9)
    r, az, el = dets[1].value
    near = np.array([39.0, -9.0, 50.0]) - O
    assert abs(r - np.linalg.norm(near)) < 1e-9 and abs(az - math.atan2(near[1], near[0])) < 1e-9
    assert dets[0].range_rate_mps is None


def test_radar_fov_edges_range_limit_and_occlusion():
    half = math.radians(25.0)
    def ball_at(az, d=50.0, r=0.5):
        return Obstacle("ball", Shape.SPHERE, (r,), Static(tuple(O + (d + r) * np.array([math.cos(az), math.sin(az), 0]))))
    radar = sensor("usharp_patch")
    assert len(radar.measure(0.0, POSE, make_world([ball_at(half - 1e-4)]))) == 1
    # whole ball outside the FOV
    assert radar.measure(0.0, POSE, make_world([ball_at(half + math.radians(2.0))])) == []
    # centre just outside, edge still inside: the fan finds the visible part, inside the FOV
    part = radar.measure(0.0, POSE, make_world([ball_at(half + 0.004)]))
    assert len(part) == 1 and abs(part[0].value[1]) <= half + 1e-12 and radar.n_fallback == 1
    # range limit (120 m) on the nearest point
    assert len(radar.measure(0.0, POSE, make_world([ball_at(0.0, d=119.9)]))) == 1
    assert radar.measure(0.0, POSE, make_world([ball_at(0.0, d=120.1)])) == []
    # occlusion: a wall in front hides the ball entirely, then partly
    wall = Obstacle("wall", Shape.BOX, (0.5, 5.0, 5.0), Static((20.0, 0.0, 50.0)))
    hidden = radar.measure(0.0, POSE, make_world([wall, ball_at(0.0)]))
    assert [d.truth_id for d in hidden] == [0]
    ball = Obstacle("ball2", Shape.SPHERE, (2.0,), Static((60.0, 14.0, 50.0)))
    radar.n_fallback = 0
    peek = radar.measure(0.0, POSE, make_world([wall, ball]))
    got = {d.truth_id: d for d in peek}
    # the nearest point is behind the wall's edge, but the top of the ball peeks past it
    assert 1 in got and radar.n_fallback == 1
    r, az, el = got[1].value
    assert np.linalg.norm(np.array(ball.motion.position_m) - O) - 2.0 < r
    assert math.tan(az) > 5.0 / 19.5  # past the wall's near edge (y = 5 at x = 19.5)


def test_radar_mover_at_measurement_time_and_range_rate():
    v = np.array([-10.0, 2.0, 0.0])
    w = make_world([Obstacle("uav", Shape.ELLIPSOID, (1.0, 1.0, 1.0), Linear((80.0, -10.0, 50.0), tuple(v)))])
    pose = SensorPose(O, np.eye(3), velocity_mps=np.array([5.0, 0.0, 0.0]))
    radar = sensor("srd_d1")
    for t in (5.0, 6.0):
        c = np.array([80.0, -10.0, 50.0]) + v * t
        d = radar.measure(t, pose, w)[0]
        u = (c - O) / np.linalg.norm(c - O)
        assert abs(d.value[0] - (np.linalg.norm(c - O) - 1.0)) < 1e-6
        assert d.range_rate_mps == pytest.approx((v - [5.0, 0, 0]) @ u, abs=1e-6)
    assert radar.measure(0.0, pose, w) == []  # at t = 0 it is 80 m away, beyond the SRD-D1's 30 m


def test_camera_eq_4_17_fov_and_occlusion():
    cam = sensor("d435")
    f = preset("d435").focal_length_m
    w = make_world([Obstacle("a", Shape.SPHERE, (0.2,), Static((8.0, 2.0, 51.0))),
                    Obstacle("b", Shape.SPHERE, (0.2,), Static((3.0, 3.5, 50.0))),      # 49 deg left: outside 45
                    Obstacle("c", Shape.SPHERE, (0.2,), Static((8.0, -2.0, 49.0))),
                    Obstacle("blocker", Shape.BOX, (0.1, 0.5, 0.5), Static((4.0, -1.0, 49.5)))])
    R = rot_z(-0.1)  # camera yawed 0.1 rad right: b is 55 deg off its axis
    dets = {d.truth_id: d for d in cam.measure(0.0, SensorPose(O, R), w)}
    assert set(dets) == {0, 3}
    loc = R.T @ (np.array([8.0, 2.0, 51.0]) - O)
    assert np.allclose(dets[0].value, f * loc[1:] / loc[0], atol=1e-15) and dets[0].frame is Frame.IMAGE


def test_adsb_reports_cooperative_intruders_only():
    w = make_world([Obstacle("ga", Shape.ELLIPSOID, (2.0, 2.0, 0.5), Linear((500.0, 0.0, 60.0), (-20.0, 0, 0)),
                             cooperative=True),
                    Obstacle("bird", Shape.SPHERE, (0.3,), Linear((50.0, 0.0, 50.0), (-5.0, 0, 0))),
                    Obstacle("behind", Shape.BOX, (1, 1, 1), Static((-30.0, 0.0, 50.0)))])
    d = sensor("pingrx").measure(2.0, POSE, w)
    assert len(d) == 1 and d[0].truth_id == 0 and d[0].frame is Frame.WORLD_STATE
    assert np.allclose(d[0].value, [460.0, 0, 60.0, -20.0, 0, 0])


def test_radar_on_superellipsoid_meshes_within_the_chord_error():
    from scipy.optimize import minimize
    rng = np.random.default_rng(0)
    radar = sensor("usharp_patch")
    for _ in range(6):
        a, b, c = rng.uniform(0.5, 3, 3)
        cen = np.array([rng.uniform(20, 60), rng.uniform(-10, 10), 50 + rng.uniform(-5, 5)])
        ob = Obstacle("se", Shape.SUPERELLIPSOID, (a, b, c), Static(tuple(cen)), yaw_rad=float(rng.uniform(0, 3)),
                      exponents=(2.0, 2.0, 3.0), max_chord_error_m=0.005)
        w = make_world([ob])
        det = radar.measure(0.0, POSE, w)
        se = ob.superellipsoid(0.0)
        x0 = cen - (cen - O) / np.linalg.norm(cen - O) * min(a, b, c)
        sol = minimize(lambda x: np.sum((x - O) ** 2), x0, method="SLSQP", options={"ftol": 1e-14, "maxiter": 500},
                       constraints=[{"type": "eq", "fun": lambda x, se=se: se.gamma(x[None])[0] - 1.0}])
        exact = math.sqrt(sol.fun)
        assert len(det) == 1 and -1e-6 <= det[0].value[0] - exact <= w.chord_error_m[0] + 1e-6
