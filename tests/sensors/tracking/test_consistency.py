import numpy as np
import pytest

from sensors.consistency import average_bounds, gate_threshold, nees, nis, position_rmse


def test_bounds_reproduce_reference_numbers():
    assert average_bounds(6, 100) == pytest.approx((5.34, 6.70), abs=0.005)
    assert average_bounds(3, 100) == pytest.approx((2.54, 3.50), abs=0.005)
    assert gate_threshold(3, 0.99) == pytest.approx(11.345, abs=1e-3)


def test_nees_of_consistent_gaussian_errors_averages_dof():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((6, 6))
    P = A @ A.T + np.eye(6)
    e = rng.standard_normal((20000, 6)) @ np.linalg.cholesky(P).T
    x = rng.standard_normal(6)
    v = nees(x + e, x, np.broadcast_to(P, (20000, 6, 6)))
    assert v.mean() == pytest.approx(6.0, abs=0.1)
    assert nis(np.array([2.0, 0.0]), np.diag([4.0, 1.0])) == pytest.approx(1.0)


def test_rmse_and_bad_input():
    t = np.zeros((4, 3))
    est = np.array([[1.0, 0, 0], [-1.0, 0, 2], [1.0, 0, 0], [-1.0, 0, 2]])
    np.testing.assert_allclose(position_rmse(t, est), [1.0, 0.0, np.sqrt(2.0)])
    with pytest.raises(ValueError, match="dof"):
        average_bounds(0, 10)
    with pytest.raises(ValueError, match="shape"):
        nees(np.zeros(3), np.zeros(3), np.eye(2))
