"""Threat test and threat list sorted by t_CPA (thesis 6.3.2, pseudo-code 1)."""

import math

import numpy as np
import pytest

from planners import ObstacleSet, find_threats, is_threat, threat_order


def _set(pos, vel, rs=4.0, rd=120.0):
    n = len(pos)
    return ObstacleSet(np.arange(10, 10 + n), np.array(pos, float), np.array(vel, float), np.full(n, 2.0),
                       np.full(n, rs), np.full(n, rs + 30.0), np.full(n, rd))


def test_is_threat_truth_table():
    t = np.array([5.0, 5.0, -5.0, 0.0, 5.0])
    d = np.array([1.0, 4.0, 1.0, 1.0, 3.999])
    assert is_threat(t, d, 4.0).tolist() == [True, False, False, False, True]


def test_threat_order_sorted_and_stable():
    t = np.array([3.0, 1.0, 2.0, 1.0, 9.0])
    mask = np.array([True, True, True, True, False])
    assert threat_order(t, mask).tolist() == [1, 3, 2, 0]


def test_find_threats():
    own_p, own_v = np.zeros(3), np.array([0.0, 10.0, 0.0])
    obs = _set(
        pos=[[0, 100, 0],    # head-on, t = 5 s, d = 0: threat
             [3, 40, 0],     # t = 4 s, d = 3: threat, first
             [10, 100, 0],   # d = 10: no
             [0, -50, 0],    # behind, diverging: no
             [0, 200, 0],    # head-on but beyond R_d: unknown
             [30, 60, 0]],   # crossing: meets at (0, 60) at t = 6 s: threat, last
        vel=[[0, -10, 0], [0, 0, 0], [0, -10, 0], [0, -10, 0], [0, -10, 0], [-5, 0, 0]])
    threats = find_threats(own_p, own_v, obs)
    assert [th.track_id for th in threats] == [11, 10, 15]
    first = threats[0]
    assert first.t_cpa_s == pytest.approx(4.0) and first.d_cpa_m == pytest.approx(3.0)
    np.testing.assert_allclose(first.obstacle_at_cpa_m, [3, 40, 0])
    np.testing.assert_allclose(first.own_at_cpa_m, [0, 40, 0])
    np.testing.assert_allclose(threats[2].obstacle_at_cpa_m, [0, 60, 0], atol=1e-12)
    assert find_threats(own_p, own_v, ObstacleSet.empty()) == []


def test_find_threats_rejects_nan_own_state():
    with pytest.raises(ValueError, match="find_threats.p_own_m .*finite"):
        find_threats([0, math.nan, 0], [0, 1, 0], ObstacleSet.empty())
