"""Every track filter through one contract, plus filterpy agreement and closed-form checks."""

import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

from sensors.detection import Detection, Frame
from sensors.tracking import kalman
from sensors.tracking.camera_ekf import CameraEKF
from sensors.tracking.converted import Conversion, ConvertedMeasurementFilter
from sensors.tracking.ekf import SphericalEKF, spherical_jacobian
from sensors.tracking.kalman import CVKalmanFilter
from sensors.tracking.scenario import radar_detection, world_detection
from sensors.tracking.track import TrackFilter

RADAR_FILTERS = [lambda c=c: ConvertedMeasurementFilter(c, q_psd=0.1) for c in Conversion] + [
    lambda: SphericalEKF(q_psd=0.1)
]
RADAR_IDS = [c.value for c in Conversion] + ["ekf"]


def _camera_detection(rng, t, target, cam_pos, f=0.004, sigma=2e-6):
    q = target - cam_pos  # camera axes = world axes (rotation I)
    uv = f * q[1:] / q[0] + sigma * rng.standard_normal(2)
    return Detection(t, "cam", Frame.IMAGE, uv, np.eye(2) * sigma**2, sensor_position_m=cam_pos)


def _scenarios():
    """(name, filter factory, detection generator(rng, t) -> Detection, truth(t) -> state)."""
    out = []
    target0, vel = np.array([60.0, 4.0, -3.0]), np.array([-10.0, 1.0, 0.5])
    truth = lambda t: np.concatenate([target0 + vel * t, vel])  # noqa: E731
    out.append(("cv_kf", lambda: CVKalmanFilter(q_psd=0.1), lambda rng, t: world_detection(rng, t, truth(t)[:3]), truth))
    for name, fac in zip(RADAR_IDS, RADAR_FILTERS):
        gen = lambda rng, t: radar_detection(rng, t, truth(t)[:3], np.array([8.0 * t, 0, 0]), np.eye(3))  # noqa: E731
        out.append((name, fac, gen, truth))
    static = np.array([40.0, 6.0, 2.0])
    out.append((
        "camera_ekf", lambda: CameraEKF(0.004, sigma_x_mps=0.001, initial_range_m=30.0, initial_range_sigma_m=20.0),
        lambda rng, t: _camera_detection(rng, t, static, np.array([0.0, -10.0 * t, 0.0])),
        lambda t: np.concatenate([static, np.zeros(3)]),
    ))
    return out


SCENARIOS = _scenarios()


@pytest.mark.parametrize("name,factory,gen,truth", SCENARIOS, ids=[s[0] for s in SCENARIOS])
def test_filter_contract(name, factory, gen, truth):
    rng = np.random.default_rng(5)
    f = factory()
    assert isinstance(f, TrackFilter)
    f.initialise(gen(rng, 0.0))
    assert f.x.shape == (6,) and f.P.shape == (6, 6) and f.t_s == 0.0
    tr0 = np.trace(f.P[:3, :3])
    for k in range(1, 180):
        t = k / 90.0
        f.predict(t)
        d = gen(rng, t)
        nu, S = f.innovation(d)
        assert nu.shape[0] == S.shape[0] and np.all(np.linalg.eigvalsh(S) > 0)
        f.update(d)
    assert f.t_s == pytest.approx(179 / 90.0)
    assert np.trace(f.P[:3, :3]) < tr0
    np.testing.assert_allclose(f.P, f.P.T, atol=1e-12)
    err = f.x[:3] - truth(f.t_s)[:3]
    bound = 3.0 if name == "camera_ekf" else 0.5
    assert np.linalg.norm(err) < bound, err
    # A negative time step is refused, naming the field.
    with pytest.raises(ValueError, match="dt_s"):
        f.predict(f.t_s - 0.01)
    # A covariance that is not symmetric positive definite is refused.
    d = gen(rng, f.t_s)
    bad = Detection(d.t_s, d.sensor_id, d.frame, d.value, -d.covariance,
                    sensor_position_m=d.sensor_position_m, sensor_rotation=d.sensor_rotation)
    with pytest.raises(ValueError, match="positive definite"):
        f.update(bad)


def test_nan_measurement_refused():
    with pytest.raises(ValueError, match="finite"):
        Detection(0.0, "radar", Frame.SPHERICAL, np.array([10.0, np.nan, 0.0]), np.eye(3))
    with pytest.raises(ValueError, match="finite"):
        from sensors.tracking.validation import check_finite

        check_finite("CVKalmanFilter", "detection.value", np.array([np.nan]))


def test_asymmetric_covariance_refused():
    f = CVKalmanFilter()
    cov = np.eye(3)
    cov[0, 1] = 0.5
    with pytest.raises(ValueError, match="(?s)CVKalmanFilter.detection.covariance.*not symmetric"):
        f.initialise(Detection(0.0, "l", Frame.WORLD, np.zeros(3), cov))


def test_linear_kf_matches_filterpy_to_1e12():
    rng = np.random.default_rng(42)
    q, dt = 0.7, 1.0 / 90.0
    kf = KalmanFilter(dim_x=6, dim_z=3)
    kf.F = kalman.transition(dt).copy()
    kf.Q = Q_continuous_white_noise(dim=2, dt=dt, spectral_density=q, block_size=3, order_by_dim=False)
    np.testing.assert_allclose(kf.Q, kalman.process_noise(dt, q), rtol=0, atol=1e-15)
    kf.H = np.hstack([np.eye(3), np.zeros((3, 3))])
    mine = CVKalmanFilter(q_psd=q, initial_velocity_sigma_mps=5.0)
    first = world_detection(rng, 0.0, np.array([10.0, 0.0, 2.0]), sigma_m=0.1)
    mine.initialise(first)
    kf.x = mine.x.copy()
    kf.P = mine.P.copy()
    for k in range(1, 300):
        R = np.diag(rng.uniform(0.01, 0.2, 3))
        d = Detection(k * dt, "l", Frame.WORLD, np.array([10.0 - 0.1 * k, 0.01 * k, 2.0]) + rng.standard_normal(3) * 0.1, R)
        kf.predict()
        kf.update(d.value, R=R)
        mine.predict(k * dt)
        mine.update(d)
        np.testing.assert_allclose(mine.x, kf.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(mine.P, kf.P, rtol=0, atol=1e-12)


def test_batch_update_matches_single_tracks():
    rng = np.random.default_rng(1)
    n = 7
    X = rng.standard_normal((n, 6))
    A = rng.standard_normal((n, 6, 6))
    P = A @ np.swapaxes(A, -1, -2) + np.eye(6)
    Z = rng.standard_normal((n, 3))
    B = rng.standard_normal((n, 3, 3))
    R = B @ np.swapaxes(B, -1, -2) + 0.1 * np.eye(3)
    Xp, Pp = kalman.predict(X, P, 0.05, 2.0)
    Xu, Pu, _, _ = kalman.update_position(Xp, Pp, Z, R)
    for i in range(n):
        xp, pp = kalman.predict(X[i], P[i], 0.05, 2.0)
        xu, pu, _, _ = kalman.update_position(xp, pp, Z[i], R[i])
        np.testing.assert_allclose(Xu[i], xu, atol=1e-12)
        np.testing.assert_allclose(Pu[i], pu, atol=1e-12)
        np.testing.assert_allclose(kalman.inv3(R[i]), np.linalg.inv(R[i]), rtol=1e-10, atol=1e-12)


def test_spherical_jacobian_matches_finite_differences():
    from sensors.tracking.converted import cartesian_to_spherical

    q = np.array([30.0, -7.0, 5.0])
    J = spherical_jacobian(q)
    h = 1e-6
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = h
        num = (np.array(cartesian_to_spherical(q + dq)) - np.array(cartesian_to_spherical(q - dq))) / (2 * h)
        np.testing.assert_allclose(J[:, j], num, rtol=1e-6, atol=1e-9)


def test_camera_range_unobservable_head_on():
    """Thesis 4.2.2's limit: flying straight at a static obstacle leaves its range nearly unobserved."""
    rng = np.random.default_rng(2)
    target = np.array([40.0, 0.0, 0.0])
    f = CameraEKF(0.004, sigma_x_mps=0.001, initial_range_m=30.0, initial_range_sigma_m=20.0)
    f.initialise(_camera_detection(rng, 0.0, target, np.zeros(3)))
    for k in range(1, 90):
        t = k / 90.0
        f.predict(t)
        f.update(_camera_detection(rng, t, target, np.array([2.0 * t, 0.0, 0.0])))
    assert np.sqrt(f.P[0, 0]) > 5.0  # range sigma hardly shrinks from the 20 m prior
    assert np.sqrt(f.P[1, 1]) < 0.5  # while the bearing is well known


@pytest.mark.parametrize("conversion", list(Conversion))
def test_stacked_manager_path_equals_one_by_one(conversion):
    """converted.batch_update / kalman.batch_predict (the TrackManager's path) == per-filter calls."""
    from sensors.tracking.converted import batch_update
    from sensors.tracking.kalman import batch_predict

    rng = np.random.default_rng(9)
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    targets = [np.array([3.0 + i, 40.0 + 5 * i, -2.0 + i]) for i in range(4)]
    a = [ConvertedMeasurementFilter(conversion, q_psd=0.3) for _ in targets]
    b = [ConvertedMeasurementFilter(conversion, q_psd=0.3) for _ in targets]
    for fa, fb, p in zip(a, b, targets):
        d = radar_detection(rng, 0.0, p, np.zeros(3), rot, (0.1, 0.01, 0.02))
        fa.initialise(d)
        fb.initialise(d)
    for k in range(1, 20):
        t = 0.05 * k
        dets = [radar_detection(rng, t, p, np.array([0.0, 2.0 * t, 0.0]), rot, (0.1, 0.01, 0.02)) for p in targets]
        batch_predict(a, t)
        batch_update(a, dets)
        for f, d in zip(b, dets):
            f.predict(t)
            f.update(d)
    for fa, fb in zip(a, b):
        np.testing.assert_allclose(fa.x, fb.x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(fa.P, fb.P, rtol=0, atol=1e-9)
