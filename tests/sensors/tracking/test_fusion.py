"""Fusion rules: one contract for every rule, plus each rule's own closed-form behaviour."""

import numpy as np
import pytest

from sensors.detection import Detection, Frame
from sensors.fusion import (
    CovarianceWeightedFusion,
    FusionMethod,
    FusionRule,
    ParzenFusion,
    WeightedFilterFusion,
    make_fusion,
    relative_measurement,
)


def _world(sensor_id, point, sigma, sensor_pos=np.zeros(3), t=0.0):
    return Detection(t_s=t, sensor_id=sensor_id, frame=Frame.WORLD, value=np.asarray(point, float),
                     covariance=np.eye(3) * sigma**2, sensor_position_m=np.asarray(sensor_pos, float))


@pytest.mark.parametrize("method", list(FusionMethod))
def test_fusion_contract(method):
    rule = make_fusion(method)
    assert isinstance(rule, FusionRule)
    nav = np.array([1.0, 2.0, 3.0])
    sensor = np.array([0.5, 0.0, 0.0])
    rel_true = np.array([40.0, -3.0, 2.0])
    for k in range(3):  # identical measurements -> the fused value is that measurement
        dets = [_world(s, sensor + rel_true, sig, sensor, t=0.1 * k) for s, sig in (("a", 0.1), ("b", 0.3))]
        est = rule.fuse(dets, nav)
        np.testing.assert_allclose(est.relative_position_m, rel_true, atol=1e-6)
        np.testing.assert_allclose(est.position_m, nav + rel_true, atol=1e-6)
        assert est.covariance.shape == (3, 3) and np.all(np.linalg.eigvalsh(est.covariance) > 0)
        assert est.t_s == pytest.approx(0.1 * k)
    # Two different measurements -> the fused value lies between them on every axis.
    rule.reset()
    d = [_world("a", [10.0, 0.0, 0.0], 0.2), _world("b", [10.4, 0.4, -0.4], 0.2)]
    est = rule.fuse(d, np.zeros(3))
    assert np.all(est.relative_position_m >= np.minimum(d[0].value, d[1].value) - 1e-9)
    assert np.all(est.relative_position_m <= np.maximum(d[0].value, d[1].value) + 1e-9)
    with pytest.raises(ValueError, match="own_position_nav_m"):
        rule.fuse(d, np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="detections"):
        rule.fuse([], np.zeros(3))
    with pytest.raises(ValueError, match="positive definite"):
        rule.fuse([Detection(0.0, "c", Frame.WORLD, np.ones(3), -np.eye(3))], np.zeros(3))


def test_covariance_weighted_closed_form():
    a, b = _world("a", [1.0, 0.0, 0.0], 0.1), _world("b", [2.0, 0.0, 0.0], 0.2)
    est = CovarianceWeightedFusion().fuse([a, b], np.zeros(3))
    w = (1 / 0.01) / (1 / 0.01 + 1 / 0.04)
    assert est.relative_position_m[0] == pytest.approx(w * 1.0 + (1 - w) * 2.0)
    assert est.covariance[0, 0] == pytest.approx(1.0 / (1 / 0.01 + 1 / 0.04))


def test_parzen_single_sensor_returns_its_value_and_rejects_outlier():
    p = ParzenFusion()
    est = p.fuse([_world("a", [3.0, -2.0, 7.0], 0.5)], np.zeros(3))
    np.testing.assert_allclose(est.relative_position_m, [3.0, -2.0, 7.0], atol=1e-3 * 0.5)
    # Two agreeing sensors and one outlier (thesis Fig. 5.3 kind of case): the mode of the heavier side wins.
    dets = [_world("a", [10.0, 0, 0], 1.0), _world("b", [10.5, 0, 0], 1.0), _world("c", [16.0, 0, 0], 1.0)]
    est = p.fuse(dets, np.zeros(3))
    cw = CovarianceWeightedFusion().fuse(dets, np.zeros(3))
    assert 10.0 <= est.relative_position_m[0] <= 10.5
    assert cw.relative_position_m[0] == pytest.approx(12.1666666, abs=1e-6)


def test_weighted_filter_rejects_glitching_sensor_with_noisy_navigation():
    """Stationary obstacle, aircraft at 8 m/s, navigation noisy; sensor 'bad' glitches on 20 % of scans."""
    rng = np.random.default_rng(11)
    obstacle = np.array([60.0, 5.0, -2.0])
    wf, cw = WeightedFilterFusion(), CovarianceWeightedFusion()
    err_wf, err_mean, chosen_on_glitch = [], [], []
    for k in range(300):
        t = k / 50.0
        own = np.array([8.0 * t, 0.0, 0.0])
        nav = own + 0.02 * rng.standard_normal(3)
        good = obstacle + 0.05 * rng.standard_normal(3)
        glitch = rng.random() < 0.2
        bad = obstacle + (rng.uniform(-5, 5, 3) if glitch else 0.05 * rng.standard_normal(3))
        dets = [_world("good", good, 0.05, own, t), _world("bad", bad, 0.05, own, t)]
        est = wf.fuse(dets, nav)
        err_wf.append(np.linalg.norm(est.position_m - obstacle))
        err_mean.append(np.linalg.norm(cw.fuse(dets, nav).position_m - obstacle))
        if glitch and k > 0:
            chosen_on_glitch.append(est.sensors_used == ("good",))
    assert np.mean(chosen_on_glitch) > 0.95
    assert np.sqrt(np.mean(np.square(err_wf))) < 0.3 * np.sqrt(np.mean(np.square(err_mean)))


def test_relative_measurement_spherical_and_rejects_image():
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # boresight along world +y
    d = Detection(0.0, "radar", Frame.SPHERICAL, np.array([10.0, 0.0, 0.0]), np.diag([0.01, 1e-6, 1e-6]),
                  sensor_position_m=np.array([1.0, 2.0, 3.0]), sensor_rotation=rot)
    rel, R = relative_measurement(d)
    np.testing.assert_allclose(rel, [0.0, 10.0, 0.0], atol=1e-12)
    assert R[1, 1] == pytest.approx(0.01)
    with pytest.raises(ValueError, match="frame"):
        relative_measurement(Detection(0.0, "cam", Frame.IMAGE, np.zeros(2), np.eye(2)))


def test_make_fusion_rejects_non_enum():
    with pytest.raises(ValueError, match="FusionMethod"):
        make_fusion("weighted")
    with pytest.raises(ValueError, match="smoothing"):
        WeightedFilterFusion(smoothing=0.0)
