"""Global waypoints and path (thesis 6.2, 6.3.5): find_closest, progress, missed and blocked waypoints."""

import math

import numpy as np
import pytest

from planners import GlobalPath, WaypointTracker, find_closest


def test_find_closest_matches_dense_sampling():
    rng = np.random.default_rng(0)
    path = np.array([[0, 0, 0], [100, 0, 0], [100, 100, 20], [0, 150, 20.0]])
    dense = np.concatenate([a + (b - a) * np.linspace(0, 1, 20001)[:, None] for a, b in zip(path[:-1], path[1:])])
    for _ in range(50):
        p = rng.uniform(-50, 200, 3)
        q = find_closest(p, path)
        best = dense[np.argmin(np.linalg.norm(dense - p, axis=1))]
        assert np.linalg.norm(q - p) <= np.linalg.norm(best - p) + 1e-12
        assert np.linalg.norm(q - best) < 0.05


def test_find_closest_edge_cases():
    np.testing.assert_array_equal(find_closest([1, 2, 3], [[5, 5, 5]]), [5, 5, 5])
    np.testing.assert_allclose(find_closest([50, 10, 0], [[0, 0, 0], [0, 0, 0], [100, 0, 0]]), [50, 0, 0])
    with pytest.raises(ValueError, match="find_closest.path_m"):
        find_closest([0, 0, 0], np.zeros((0, 3)))


def test_global_path_validation():
    with pytest.raises(ValueError, match="GlobalPath.waypoints_m .*finite"):
        GlobalPath(np.array([[0, math.nan, 0]]))
    with pytest.raises(ValueError, match="GlobalPath.acceptance_radius_m"):
        GlobalPath(np.array([[0, 1.0, 0]]), acceptance_radius_m=-1.0)


def test_tracker_advances_and_targets_the_leg():
    wp = np.array([[0, 100.0, 0], [100, 100.0, 0]])
    tr = WaypointTracker(GlobalPath(wp, acceptance_radius_m=5.0), [0, 0, 0])
    p_close, p_next = tr.targets(np.array([10.0, 50.0, 0]))
    np.testing.assert_allclose(p_close, [0, 50, 0])
    np.testing.assert_array_equal(p_next, wp[0])
    tr.update(np.array([3.0, 97.0, 0]))
    assert tr.index == 1 and tr.reached == [0]
    p_close, p_next = tr.targets(np.array([50.0, 90.0, 0]))
    np.testing.assert_allclose(p_close, [50, 100, 0])
    tr.update(np.array([100.0, 100.0, 0]))
    assert tr.done
    p_close, p_next = tr.targets(np.array([100.0, 100.0, 0]))
    np.testing.assert_allclose((p_next - p_close) / np.linalg.norm(p_next - p_close), [1, 0, 0])  # straight on


def test_missed_waypoint_stays_the_target():
    wp = np.array([[0, 100.0, 0], [0, 200.0, 0]])
    tr = WaypointTracker(GlobalPath(wp, acceptance_radius_m=5.0), [0, 0, 0])
    p = np.array([20.0, 110.0, 0])  # avoidance carried the aircraft past it, 20 m to the side
    tr.update(p)
    assert tr.index == 0
    p_close, p_next = tr.targets(p)
    np.testing.assert_array_equal(p_close, wp[0])  # clamps at the missed waypoint: go back to it
    np.testing.assert_array_equal(p_next, wp[0])


def test_waypoint_blocked_by_static_obstacle_is_skipped():
    wp = np.array([[0, 100.0, 0], [0, 200.0, 0]])
    tr = WaypointTracker(GlobalPath(wp), [0, 0, 0])
    p = np.array([0, 40.0, 0])
    tr.update(p, np.array([[1.0, 101.0, 0]]), np.array([4.0]))
    assert tr.index == 1 and tr.skipped == [0]
    np.testing.assert_array_equal(tr.leg_start_m, p)  # the new leg starts where the aircraft is
    # a static obstacle far from the waypoint does not skip it
    tr2 = WaypointTracker(GlobalPath(wp), [0, 0, 0])
    tr2.update(p, np.array([[30.0, 100.0, 0]]), np.array([4.0]))
    assert tr2.index == 0
    tr.reset()
    assert tr.index == 0 and tr.skipped == []
