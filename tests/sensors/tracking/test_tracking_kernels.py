"""The compiled one-track kernels (sensors.tracking.kernels) against their array references,
and the TrackManager's one-detection path against its cost-matrix path."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sensors.detection import Detection, Frame
from sensors.tracking import kalman, kernels, los_ekf
from sensors.tracking.converted import Conversion, cartesian_to_spherical, mo1998, world_conversion, world_mo1998
from sensors.tracking.gating import costs, costs_one
from sensors.tracking.manager import TrackManager
from sensors.tracking.scenario import radar_detection, world_detection
from sensors.tracking.validation import check_spd


def _spd(rng, n, scale=1.0):
    A = rng.standard_normal((n, n))
    return scale * (A @ A.T + 0.1 * np.eye(n))


def _close(a, b, rel=1e-12):
    np.testing.assert_allclose(a, b, rtol=0, atol=rel * max(1.0, float(np.max(np.abs(b)))))


def test_cv_predict_equals_f_p_ft_plus_q():
    rng = np.random.default_rng(0)
    for _ in range(50):
        x, P = rng.standard_normal(6) * 30, _spd(rng, 6, 10.0)
        dt, q = float(rng.uniform(0, 0.5)), float(rng.uniform(0, 3))
        F = kalman.transition(dt)
        xk, Pk = kernels.cv_predict(x, P, dt, q)
        _close(xk, F @ x)
        _close(Pk, F @ P @ F.T + kalman.process_noise(dt, q))
        xs, Ps = kalman.predict(x[None], P[None], dt, q)  # the stacked array path
        _close(xk, xs[0])
        _close(Pk, Ps[0])
        np.testing.assert_array_equal(Pk, Pk.T)


def test_los_update_kernel_equals_broadcast_angle_then_range_update():
    rng = np.random.default_rng(1)
    for k in range(50):
        rot = Rotation.random(random_state=k).as_matrix()
        pos = rng.standard_normal(3) * 20
        x = np.concatenate([pos + rot @ np.array([rng.uniform(10, 150), rng.uniform(-20, 20), rng.uniform(-10, 10)]),
                            rng.standard_normal(3) * 10])
        P = _spd(rng, 6, 2.0)
        sig = np.array([rng.uniform(0.02, 1.0), rng.uniform(1e-3, 0.05), rng.uniform(1e-3, 0.05)])
        r, a, e = cartesian_to_spherical(rot.T @ (x[:3] - pos))
        z = np.array([r, a, e]) + sig * rng.standard_normal(3)
        xk, Pk = kernels.los_update(x, P, z, *sig, pos, rot)
        xa, Pa = los_ekf.angle_update(x[None], P[None], z[None, 1:], sig[None, 1], sig[None, 2], pos[None], rot[None])
        xr, Pr = los_ekf.range_update(xa, Pa, z[None, 0], sig[None, 0], pos[None])
        _close(xk, xr[0], 1e-11)
        _close(Pk, Pr[0], 1e-11)
        x1, P1 = los_ekf.los_update(x, P, z, sig, pos, rot)  # the public single-track entry
        np.testing.assert_array_equal(x1, xk)
        np.testing.assert_array_equal(P1, Pk)


def test_mo1998_world_kernel_equals_array_conversion():
    rng = np.random.default_rng(2)
    for k in range(50):
        rot = Rotation.random(random_state=100 + k).as_matrix()
        pos = rng.standard_normal(3) * 10
        r, az, el = rng.uniform(1, 150), rng.uniform(-1.5, 1.5), rng.uniform(-0.7, 0.7)
        sr, sa, se = rng.uniform(0.01, 1), rng.uniform(1e-3, 0.1), rng.uniform(1e-3, 0.1)
        z, R = kernels.mo1998_world(r, az, el, sr, sa, se, pos, rot)
        zs, Rs = mo1998(r, az, el, sr, sa, se)
        assert z.shape == (3,) and R.shape == (3, 3)
        assert np.all(np.linalg.eigvalsh(0.5 * (R + R.T)) > 0.0)  # a covariance: symmetric positive definite
        _close(z, pos + rot @ zs)
        _close(R, rot @ Rs @ rot.T, 1e-11)
        d = Detection(0.0, "r", Frame.SPHERICAL, np.array([r, az, el]), np.diag([sr, sa, se]) ** 2,
                      sensor_position_m=pos, sensor_rotation=rot)
        z2, R2 = world_conversion(Conversion.MO_1998, [d, d])  # the stacked path
        zw, Rw = world_mo1998(d)
        _close(zw, z2[0])
        _close(Rw, R2[0], 1e-11)


def test_gate_d2_equals_solve():
    rng = np.random.default_rng(3)
    for _ in range(50):
        x, P, R, z = rng.standard_normal(6) * 5, _spd(rng, 6), _spd(rng, 3, 0.1), rng.standard_normal(3) * 5
        nu = z - x[:3]
        ref = float(nu @ np.linalg.solve(P[:3, :3] + R, nu))
        assert kernels.gate_d2(z, R, x, P) == pytest.approx(ref, rel=1e-10)


def test_spd_ok_agrees_with_the_numpy_checks():
    rng = np.random.default_rng(4)
    for k in range(3000):
        n = int(rng.integers(1, 7))
        A = np.round(rng.standard_normal((n, n)), 1)
        M = [A + A.T, A @ A.T, A @ A.T + 1e-3 * np.eye(n), A][k % 4]
        if k % 50 == 0:
            M = M.copy()
            M[0, -1] = np.nan if k % 100 else np.inf
        try:
            np.linalg.cholesky(M)
            chol = True
        except np.linalg.LinAlgError:
            chol = False
        finite = bool(np.all(np.isfinite(M)))
        sym = finite and float(np.abs(M - M.T).max()) <= 1e-9 * max(1.0, float(np.abs(M).max()))
        assert kernels.spd_ok(M) == (finite and sym and chol), M
    with pytest.raises(ValueError, match="not positive definite"):
        check_spd("X", "cov", np.diag([1.0, 0.0, 1.0]), 3)
    with pytest.raises(ValueError, match="not symmetric"):
        check_spd("X", "cov", np.array([[1.0, 0.5], [0.0, 1.0]]))
    with pytest.raises(ValueError, match=r"X.cov has shape \(2, 2\): must be \(3, 3\)"):
        check_spd("X", "cov", np.eye(2), 3)
    ro = np.eye(3)
    ro.setflags(write=False)
    assert check_spd("X", "cov", ro, 3) is not None  # read-only arrays take the numpy checks


def _encounter_dets(seed):
    """One detection per call: three radar targets, clutter, and lidar hits on target 0."""
    rng = np.random.default_rng(seed)
    p0 = np.array([[80.0, -10.0, 2.0], [60.0, 15.0, -1.0], [120.0, 0.0, 0.0]])
    v = np.array([[-12.0, 1.0, 0.0], [-5.0, -4.0, 0.2], [-15.0, 0.0, 0.0]])
    rot = Rotation.from_euler("z", 0.1).as_matrix()
    out = []
    for k in range(400):
        t = k / 90.0
        sensor = np.array([10.0 * t, 0.0, 0.0])
        i = k % 4
        if i < 3:
            out.append(radar_detection(rng, t, p0[i] + v[i] * t, sensor, rot, (0.07, 0.003, 0.003)))
        elif k % 8 == 3:
            out.append(world_detection(rng, t, p0[0] + v[0] * t))
        else:  # clutter
            out.append(radar_detection(rng, t, sensor + rng.uniform([20, -40, -10], [150, 40, 10]), sensor, rot))
    return out


def test_manager_one_detection_path_equals_the_cost_matrix_path(monkeypatch):
    dets = _encounter_dets(5)
    fast = TrackManager(arrays=False)   # the object paths (test_track_rows.py: the array mode against them)
    ref = TrackManager(arrays=False)
    monkeypatch.setattr(ref, "_update_one", lambda t, live, det: ref._update_many(t, live, [det]))
    for k, d in enumerate(dets):
        fast.update([d])
        ref.update([d])
        if k % 20 == 0:
            fast.predict(d.t_s + 0.02)
            ref.predict(d.t_s + 0.02)
        assert [(e.track_id, e.n_updates, e.coasting, e.confirmed, e.t_last_update_s) for e in fast._entries] == \
               [(e.track_id, e.n_updates, e.coasting, e.confirmed, e.t_last_update_s) for e in ref._entries]
        for a, b in zip(fast._entries, ref._entries):
            _close(a.filter.x, b.filter.x, 1e-9)
            _close(a.filter.P, b.filter.P, 1e-9)
    assert fast.n_tracks_created == ref.n_tracks_created >= 4  # the three targets and some clutter
    assert len(fast.tracks) >= 3


def test_cost_matrix_small_and_stacked_paths_agree():
    """gating.costs: per-pair kernels (few pairs) == stacked conversion and einsum (many)."""
    rng = np.random.default_rng(6)
    rot = Rotation.from_euler("z", -0.2).as_matrix()
    targets = np.column_stack([np.linspace(30, 140, 20), np.linspace(-30, 30, 20), np.linspace(-5, 5, 20)])
    tm = TrackManager(confirm_updates=1)
    for k in range(3):
        tm.update([radar_detection(rng, k / 90.0, p, np.zeros(3), rot) for p in targets]
                  + [world_detection(rng, k / 90.0, targets[0])])
    cart = list(tm._entries)
    assert len(cart) == 20
    dets = [radar_detection(rng, 3 / 90.0, p, np.zeros(3), rot) for p in targets] + \
           [world_detection(rng, 3 / 90.0, p) for p in targets[:3]]
    big, dim, _ = costs(cart, [], dets)  # 20 x 23 pairs, 20 radar detections: stacked
    assert big.shape == (20, 23) and np.all(dim == 3)
    for j, d in enumerate(dets):  # one column at a time: per-pair kernels
        col, _, _ = costs(cart, [], [d])
        np.testing.assert_allclose(col[:, 0], big[:, j], rtol=1e-9, atol=1e-9)
        one, sig, _ = costs_one(cart, d)
        assert (sig is None) == (d.frame is Frame.WORLD)
        np.testing.assert_allclose(one, big[:, j], rtol=1e-9, atol=1e-9)
    assert np.all(np.isfinite(big))


def test_warm_up_loads_every_kernel_with_the_hot_path_types():
    kernels.warm_up()
    for k in (kernels.cv_predict, kernels.los_update, kernels.mo1998_world, kernels.gate_d2, kernels.spd_ok):
        assert len(k.signatures) >= 1


def test_into_kernels_write_what_the_returning_kernels_return_byte_for_byte():
    """cv_predict_into, los_update_into and mo1998_world_into (what kalman.predict, batch_predict,
    the LOS-EKF update and world_mo1998 call from Python) == cv_predict, los_update, mo1998_world:
    the same bytes, the inputs untouched, and the Python entries give those bytes."""
    rng = np.random.default_rng(11)
    for k in range(300):
        rot = Rotation.random(random_state=k).as_matrix()
        pos = rng.standard_normal(3) * 20
        x = np.concatenate([pos + rot @ np.array([rng.uniform(10, 150), rng.uniform(-20, 20), rng.uniform(-10, 10)]),
                            rng.standard_normal(3) * 10])
        P = _spd(rng, 6, 10.0 ** rng.uniform(-2, 2))
        x0, P0 = x.copy(), P.copy()
        dt, q = float(rng.uniform(1e-4, 0.5)), float(rng.uniform(0.01, 3))
        sig = np.array([rng.uniform(0.02, 1.0), rng.uniform(1e-3, 0.05), rng.uniform(1e-3, 0.05)])
        z = np.array([rng.uniform(5, 300), rng.uniform(-3, 3), rng.uniform(-1.4, 1.4)])
        for into, ret, args, n in ((kernels.cv_predict_into, kernels.cv_predict, (x, P, dt, q), 6),
                                   (kernels.los_update_into, kernels.los_update, (x, P, z, *sig, pos, rot), 6),
                                   (kernels.mo1998_world_into, kernels.mo1998_world, (*z, *sig, pos, rot), 3)):
            v, m = np.full(n, np.nan), np.full((n, n), np.nan)
            into(*args, v, m)
            rv, rm = ret(*args)
            assert v.tobytes() == rv.tobytes() and m.tobytes() == rm.tobytes()
        assert x.tobytes() == x0.tobytes() and P.tobytes() == P0.tobytes()
        xp, Pp = kalman.predict(x, P, dt, q)
        rv, rm = kernels.cv_predict(x, P, dt, q)
        assert xp.tobytes() == rv.tobytes() and Pp.tobytes() == rm.tobytes()
        f = kalman.CVKalmanFilter(q_psd=q)
        f.x, f.P, f.t_s = x.copy(), P.copy(), 0.0
        kalman.batch_predict([f], dt)
        assert f.x.tobytes() == rv.tobytes() and f.P.tobytes() == rm.tobytes()


def test_snapshots_are_the_tracks_the_dataclass_builds():
    """TrackManager's snapshots (filled ``__dict__``, the freshly predicted arrays kept) == Track(...)
    of the same fields, the state and covariance those of kalman.predict, not shared with the filters."""
    import dataclasses

    from sensors.tracking.track import Track

    assert not hasattr(Track, "__post_init__")   # the snapshot skips __init__: nothing it would check
    names = [f.name for f in dataclasses.fields(Track)]
    tm = TrackManager(confirm_updates=1)
    n = 0
    for k, d in enumerate(_encounter_dets(5)):
        tm.update([d])
        if k % 7 == 0:
            tm.predict(d.t_s + 0.013 * (k % 3))
        for e, tr in zip([e for e in tm._entries if e.confirmed], tm.tracks):
            assert list(vars(tr)) == names
            ref = Track(**{name: getattr(tr, name) for name in names})
            assert vars(ref).keys() == vars(tr).keys() and all(
                np.array_equal(vars(ref)[k_], vars(tr)[k_]) for k_ in names)
            f = e.filter
            if tr.t_s > f.t_s:
                x, P = kalman.predict(f.x, f.P, tr.t_s - f.t_s, f.q_psd)
                assert tr.state.tobytes() == x.tobytes() and tr.covariance.tobytes() == P.tobytes()
                n += 1
            assert tr.state is not f.x and tr.covariance is not f.P
    assert n > 20
