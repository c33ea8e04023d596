"""Noise: over 10,000 samples the empirical sigmas are within 3 % of the configured ones
(thesis 7.3: 3 sigma = accuracy, angle sigma = accuracy at half the range); same seed,
same detections; the runner adapter delivers after the latency."""

import math

import numpy as np
import pytest
from world_support import make_world

from sensors.devices.base import SensorHook, attach_to_runner
from sensors.devices.lidar import Lidar
from sensors.devices.presets import make_sensor, preset
from sensors.frames import SensorPose
from uavsim.world.obstacles import Linear, Obstacle, Shape, Static

N = 10_000
O = np.array([0.0, 0.0, 50.0])
POSE = SensorPose(O, np.eye(3))


def _check_sigma(errors, sigma):
    emp = np.std(errors, ddof=1)
    assert abs(emp / sigma - 1.0) < 0.03, (emp, sigma)
    assert abs(np.mean(errors)) < 4 * sigma / math.sqrt(len(errors))


def test_rangefinder_noise_sigmas():
    w = make_world([Obstacle("wall", Shape.BOX, (1.0, 10.0, 10.0), Static((41.0, 0.0, 50.0)))])
    cfg = preset("lw20c")
    laser = make_sensor(cfg, np.random.default_rng(1))
    vals = np.array([laser.measure(i / 388.0, POSE, w)[0].value for i in range(N)])
    assert cfg.sigma_range_m == pytest.approx(0.2 / 3) and cfg.sigma_angle_rad == pytest.approx((0.2 / 3) / 50.0)
    _check_sigma(vals[:, 0] - 40.0, cfg.sigma_range_m)
    _check_sigma(vals[:, 1], cfg.sigma_angle_rad)
    _check_sigma(vals[:, 2], cfg.sigma_angle_rad)


def test_radar_noise_sigmas_and_range_rate_noise():
    w = make_world([Obstacle("ball", Shape.SPHERE, (1.0,), Static((21.0, 0.0, 50.0)))])
    cfg = preset("srd_d1")
    radar = make_sensor(cfg, np.random.default_rng(2))
    dets = [radar.measure(i / 10.0, POSE, w)[0] for i in range(N)]
    vals = np.array([d.value for d in dets])
    _check_sigma(vals[:, 0] - 20.0, cfg.accuracy_m / 3)
    _check_sigma(vals[:, 1], (cfg.accuracy_m / 3) / (cfg.max_range_m / 2))
    _check_sigma(vals[:, 2], (cfg.accuracy_m / 3) / (cfg.max_range_m / 2))
    _check_sigma(np.array([d.range_rate_mps for d in dets]), cfg.range_rate_accuracy_mps / 3)
    assert np.allclose(dets[0].covariance, np.diag([(0.2) ** 2, (0.2 / 15) ** 2, (0.2 / 15) ** 2]))


def test_lidar_and_adsb_noise_sigmas():
    w = make_world([Obstacle("wall", Shape.BOX, (1.0, 200.0, 10.0), Static((31.0, 0.0, 50.0))),
                    Obstacle("ga", Shape.SPHERE, (1.0,), Linear((500.0, 0.0, 60.0), (-20.0, 0, 0)), cooperative=True)])
    cfg = preset("lw20c_lidar", fov_h_deg=20.0)
    lid = Lidar(cfg, np.random.default_rng(3))
    track = lambda t: (np.tile(O, (len(t), 1)), np.tile(np.eye(3), (len(t), 1, 1)))
    scan = lid.scan(0.0, N / cfg.rate_hz, track, w)
    dets = lid.detections(scan, w)
    assert len(dets) == N
    vals = np.array([d.value for d in dets])
    az = cfg.servo_angles_rad[lid.position_index(scan.index)]
    _check_sigma(vals[:, 0] - 30.0 / np.cos(az), cfg.sigma_range_m)
    _check_sigma(vals[:, 1] - az, cfg.sigma_angle_rad)
    acfg = preset("pingrx")
    adsb = make_sensor(acfg, np.random.default_rng(4))
    t = np.arange(N) * 0.002
    v = np.array([adsb.measure(ti, POSE, w)[0].value for ti in t])
    truth = np.column_stack([500.0 - 20.0 * t, np.zeros(N), np.full(N, 60.0), np.full(N, -20.0), np.zeros(N), np.zeros(N)])
    _check_sigma((v - truth)[:, 0], 10.0)
    _check_sigma((v - truth)[:, 4], 1.0)


def test_camera_and_ultrasonic_noise_sigmas():
    w = make_world([Obstacle("ball", Shape.SPHERE, (0.3,), Static((6.0, 1.0, 50.5))),
                    Obstacle("wall", Shape.BOX, (0.5, 5.0, 5.0), Static((5.5, 0.0, 40.0)))])
    ccfg = preset("d435")
    cam = make_sensor(ccfg, np.random.default_rng(5))
    z = np.array([cam.measure(i / 30.0, POSE, w)[0].value for i in range(N)])
    truth = ccfg.focal_length_m * np.array([1.0, 0.5]) / 6.0
    _check_sigma(z[:, 0] - truth[0], ccfg.image_sigma_m)
    _check_sigma(z[:, 1] - truth[1], ccfg.image_sigma_m)
    ucfg = preset("mb1242", fov_h_deg=10.0, fov_v_deg=10.0)
    us = make_sensor(ucfg, np.random.default_rng(6))
    wall = make_world([Obstacle("wall", Shape.BOX, (0.5, 5.0, 5.0), Static((4.5, 0.0, 50.0)))])
    r = np.array([us.measure(i / 40.0, POSE, wall)[0].value[0] for i in range(N)])
    _check_sigma(r - 4.0, ucfg.accuracy_m / 3)


def test_same_seed_bit_identical_and_noise_off_exact():
    w = make_world([Obstacle("ball", Shape.SPHERE, (1.0,), Static((31.0, 2.0, 50.0)))])
    runs = []
    for _ in range(2):
        radar = make_sensor(preset("usharp_patch"), np.random.default_rng(np.random.SeedSequence(7)))
        runs.append(np.array([radar.measure(i / 90.0, POSE, w)[0].value for i in range(50)]))
    assert np.array_equal(runs[0], runs[1])
    exact = make_sensor(preset("usharp_patch", noise=False)).measure(0.0, POSE, w)[0]
    assert exact.value[0] == pytest.approx(math.hypot(31.0, 2.0) - 1.0, abs=1e-9)


def test_fast_detections_equal_validated_ones():
    from sensors.detection import Detection
    w = make_world([Obstacle("ball", Shape.SPHERE, (1.0,), Static((31.0, 2.0, 50.0))),
                    Obstacle("wall", Shape.BOX, (1.0, 50.0, 10.0), Static((41.0, 0.0, 50.0)))])
    dets = make_sensor(preset("srd_d1", max_range_m=60.0), np.random.default_rng(0)).measure(0.0, POSE, w)
    lid = Lidar(preset("lw20c_lidar"), np.random.default_rng(1))
    track = lambda t: (np.tile(O, (len(t), 1)), np.tile(np.eye(3), (len(t), 1, 1)))
    dets += lid.measure_span(0.0, 0.1, track, w)
    assert len(dets) > 10
    for d in dets:
        v = Detection(d.t_s, d.sensor_id, d.frame, d.value, d.covariance, d.sensor_position_m, d.sensor_rotation,
                      d.range_rate_mps, d.truth_id)
        for f in ("t_s", "sensor_id", "frame", "range_rate_mps", "truth_id"):
            assert getattr(v, f) == getattr(d, f)
        for f in ("value", "covariance", "sensor_position_m", "sensor_rotation"):
            a, b = getattr(v, f), getattr(d, f)
            assert a.dtype == b.dtype == np.float64 and a.shape == b.shape and np.array_equal(a, b)
        assert isinstance(d.t_s, float) and (d.truth_id is None or isinstance(d.truth_id, int))


class FakeRunner:
    """The runner's hook API (uavsim.flight.runner): add_hook(name, rate_hz, callback(t, runner)), pose_at(t)."""

    def __init__(self, v):
        self.hooks, self.v = [], np.asarray(v, float)

    def add_hook(self, name, rate_hz, callback):
        self.hooks.append((name, rate_hz, callback))

    def pose_at(self, t):
        return (np.array([0.0, 0.0, 50.0]) + self.v * t, np.array([1.0, 0.0, 0.0, 0.0]), self.v)

    def run(self, t_end):
        for _name, rate, cb in self.hooks:
            for k in range(1, int(round(t_end * rate)) + 1):
                cb(k / rate, self)


def test_runner_adapter_rate_pose_and_latency():
    w = make_world([Obstacle("wall", Shape.BOX, (1.0, 10.0, 10.0), Static((41.0, 0.0, 50.0)))])
    runner = FakeRunner([10.0, 0.0, 0.0])
    cfg = preset("usharp_patch", noise=False, latency_s=0.05)
    wall = make_world([Obstacle("wall", Shape.BOX, (1.0, 10.0, 10.0), Static((41.0, 0.0, 50.0)))])
    hook = attach_to_runner(make_sensor(cfg), runner, wall)
    assert runner.hooks[0][:2] == ("radar_nose", 90.0)
    runner.run(1.0)
    assert hook.n_measurements == 90
    early = hook.deliver(0.5)
    assert all(d.t_s + 0.05 <= 0.5 + 1e-12 for d in early) and len(early) == 40
    d = early[-1]
    # the sensor is 0.6 m ahead of the body origin, which moves at 10 m/s
    assert d.value[0] == pytest.approx(40.0 - (0.6 + 10.0 * d.t_s), abs=1e-9)
    assert np.allclose(d.sensor_position_m, [0.6 + 10.0 * d.t_s, 0, 50.0])
    assert len(hook.deliver(2.0)) == 50 and hook.deliver(3.0) == []
    assert isinstance(SensorHook(make_sensor(cfg), w).sensor_pose(O, np.eye(3)), SensorPose)
