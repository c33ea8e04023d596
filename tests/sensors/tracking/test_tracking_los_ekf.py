"""Line-of-sight EKF update: range gain along the line of sight, honest covariance, EKF limit."""

import numpy as np

from sensors.tracking import los_ekf
from sensors.tracking.converted import cartesian_to_spherical
from sensors.tracking.ekf import spherical_update

SENSOR = np.array([1.0, -2.0, 0.5])


def _prior():
    x = np.array([81.0, 6.0, -3.0, -15.0, 1.0, 0.5])
    A = np.diag([0.3, 2.0, 1.5, 2.0, 1.0, 1.0])
    A[0, 3] = A[1, 4] = 0.2
    return x, A @ A.T


def test_range_update_moves_state_along_the_line_of_sight_only():
    x, P = _prior()
    x_new, P_new = los_ekf.range_update(x, P, 80.5, 0.07, SENSOR)
    u = (x[:3] - SENSOR) / np.linalg.norm(x[:3] - SENSOR)
    for dx in (x_new[:3] - x[:3], x_new[3:] - x[3:]):
        np.testing.assert_allclose(dx - u * (u @ dx), 0.0, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(P_new) > 0)
    # Cross-LOS position variance is not reduced by the range.
    Pi = np.eye(3) - np.outer(u, u)
    np.testing.assert_allclose(Pi @ P_new[:3, :3] @ Pi, Pi @ P[:3, :3] @ Pi, rtol=1e-9, atol=1e-9)


def test_covariance_is_the_mse_of_the_update_monte_carlo():
    # Truth drawn from the prior; the Joseph-form P+ is the MSE of the (restricted-gain) update.
    rng = np.random.default_rng(11)
    x, P = _prior()
    sig = np.array([0.07, 0.02, 0.02])
    n = 100_000
    truth = x + rng.standard_normal((n, 6)) @ np.linalg.cholesky(P).T
    r, a, e = cartesian_to_spherical(truth[:, :3] - SENSOR)
    z = np.stack([r, a, e], axis=-1) + rng.standard_normal((n, 3)) * sig
    xs = np.broadcast_to(x, (n, 6)).copy()
    Ps = np.broadcast_to(P, (n, 6, 6)).copy()
    X, PP = los_ekf.los_update(xs, Ps, z, sig, SENSOR, np.eye(3))
    err = X - truth
    mse = err.T @ err / n
    P_mean = PP.mean(axis=0)
    np.testing.assert_allclose(np.diag(mse), np.diag(P_mean), rtol=0.05)
    nees = np.einsum("ni,nij,nj->n", err, np.linalg.inv(PP), err).mean()
    assert abs(nees - 6.0) < 0.2, nees


def test_small_noise_limit_equals_the_ekf():
    # Isotropic prior blocks: the full range gain already lies along the line of sight, so with small
    # noise (negligible second-order terms) the update is the EKF's. With an anisotropic prior the
    # restricted gain gives up the prior's own along/cross correlation (suboptimal, still honest P).
    x, _ = _prior()
    P = np.block([[np.eye(3) * 4e-4, np.eye(3) * 1e-4], [np.eye(3) * 1e-4, np.eye(3) * 1e-3]])
    r, a, e = cartesian_to_spherical(x[:3] - SENSOR)
    z = np.array([r + 0.03, a + 1e-4, e - 1e-4])  # innovations of about one sigma
    R = np.diag([0.07, 1e-4, 1e-4]) ** 2
    rot = np.eye(3)
    x_l, P_l = los_ekf.los_update(x, P, z, np.sqrt(np.diag(R)), SENSOR, rot)
    x_e, P_e, _, _ = spherical_update(x, P, z, R, SENSOR, rot)
    np.testing.assert_allclose(x_l, x_e, atol=1e-5)
    np.testing.assert_allclose(P_l, P_e, atol=1e-8)


def test_rotated_sensor_and_stacking():
    x, P = _prior()
    c, s = np.cos(0.4), np.sin(0.4)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    q = rot.T @ (x[:3] - SENSOR)
    r, a, e = cartesian_to_spherical(q)
    z = np.array([r + 0.05, a - 0.01, e + 0.02])
    sig = np.array([0.07, 0.03, 0.03])
    x1, P1 = los_ekf.los_update(x, P, z, sig, SENSOR, rot)
    X, PP = los_ekf.los_update(np.stack([x, x]), np.stack([P, P]), np.stack([z, z]), np.stack([sig, sig]),
                               np.stack([SENSOR, SENSOR]), np.stack([rot, rot]))
    np.testing.assert_allclose(X[1], x1, atol=1e-12)
    np.testing.assert_allclose(PP[0], P1, atol=1e-12)


def test_track_manager_with_los_ekf_tracks_radar_and_lidar_targets():
    from sensors.tracking.converted import Conversion, ConvertedMeasurementFilter
    from sensors.tracking.manager import TrackManager
    from sensors.tracking.scenario import radar_detection, world_detection

    rng = np.random.default_rng(5)
    factory = lambda det: ConvertedMeasurementFilter(Conversion.LOS_EKF, q_psd=0.5)  # noqa: E731
    tm = TrackManager(filter_factory=factory)
    starts = np.array([[60.0, 10.0, 2.0], [80.0, -15.0, -3.0], [40.0, 0.0, 5.0]])
    vel = np.array([[-5.0, 0.0, 0.0], [-3.0, 2.0, 0.0], [0.0, -1.0, 0.5]])
    dt = 1.0 / 90.0
    for k in range(90):
        t = k * dt
        pos = starts + vel * t
        dets = [radar_detection(rng, t, p, np.zeros(3), np.eye(3), sigmas=(0.07, 0.01, 0.01), truth_id=i)
                for i, p in enumerate(pos)]
        if k % 3 == 0:  # a lidar hit on the first target every third scan
            dets.append(world_detection(rng, t, pos[0], truth_id=0))
        tm.predict(t)
        tm.update(dets)
    tracks = tm.tracks
    assert len(tracks) == 3 and all(tr.confirmed for tr in tracks)
    final = starts + vel * (89 * dt)
    for tr in tracks:
        i = int(np.argmin(np.linalg.norm(final - tr.state[:3], axis=1)))
        e = tr.state[:3] - final[i]
        assert e @ np.linalg.solve(tr.covariance[:3, :3], e) < 25.0


def test_single_track_path_equals_broadcast_path():
    rng = np.random.default_rng(3)
    for _ in range(20):
        x, P = _prior()
        x = x + rng.standard_normal(6)
        c, s = np.cos(rng.uniform(-3, 3)), np.sin(rng.uniform(-3, 3))
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        q = rot.T @ (x[:3] - SENSOR)
        r, a, e = cartesian_to_spherical(q)
        z = np.array([r, a, e]) + rng.standard_normal(3) * [0.1, 0.02, 0.02]
        sig = np.array([0.07, 0.03, 0.02])
        x1, P1 = los_ekf.los_update(x, P, z, sig, SENSOR, rot)
        X, PP = los_ekf.los_update(x[None], P[None], z[None], sig[None], SENSOR[None], rot[None])
        np.testing.assert_allclose(x1, X[0], rtol=0, atol=1e-10)
        np.testing.assert_allclose(P1, PP[0], rtol=0, atol=1e-10)


