"""Potential field (thesis eqs 6.3-6.6) in 3-D: each term, the cut-off and the hysteresis."""

import math

import numpy as np
import pytest

from planners import (
    AvoiderConfig,
    FieldConfig,
    GlobalPath,
    Manoeuvre,
    ObstacleSet,
    OwnState,
    PotentialFieldAvoider,
    attraction,
    obstacle_angle,
    repulsion_gain,
    swirl,
)
from planners.potential_field import K_HAT


def test_attraction_far_from_path_is_the_thesis_formula():
    p, p_close, p_next = np.array([100.0, 0, 0]), np.zeros(3), np.array([0, 50.0, 0])
    f = attraction(p, p_close, p_next, 0.7, capture_distance_m=20.0)
    np.testing.assert_allclose(f, 0.7 * np.array([-1.0, 0, 0]) + 0.3 * np.array([0, 1.0, 0]))


def test_attraction_on_path_and_continuous_across_it():
    p_next = np.array([0, 50.0, 0])
    on = attraction(np.zeros(3), np.zeros(3), p_next, 0.7, 20.0)
    np.testing.assert_allclose(on, [0, 0.3, 0])
    eps = 1e-3
    left = attraction(np.array([-eps, 0, 0]), np.zeros(3), p_next, 0.7, 20.0)
    right = attraction(np.array([eps, 0, 0]), np.zeros(3), p_next, 0.7, 20.0)
    assert np.linalg.norm(left - right) == pytest.approx(0.7 * 2 * eps / 20.0)  # no flip of the unit vector
    # 3-D: an altitude error pulls vertically
    low = attraction(np.array([0, 0, -5.0]), np.zeros(3), p_next, 0.7, 20.0)
    assert low[2] == pytest.approx(0.7 * 5.0 / 20.0)


def test_swirl_turns_right_counter_clockwise_and_fades_vertically():
    # own at origin flying north, obstacle 50 m ahead: d0 = P - P_obs points south
    d0 = np.array([[0.0, -50.0, 0.0], [0.0, -50.0, 50.0], [0.0, 0.0, 30.0]])
    s = swirl(d0, np.tile(K_HAT, (3, 1)), np.ones(3))
    np.testing.assert_allclose(s[0], [1.0, 0, 0])             # east: a right turn
    np.testing.assert_allclose(np.linalg.norm(s[1]), 1 / math.sqrt(2))  # |d0_h| / |d0|
    np.testing.assert_allclose(s[2], 0.0)                      # directly above: no horizontal swirl
    assert np.allclose(np.einsum("ij,ij->i", s, d0), 0.0)      # tangential
    left = swirl(d0[:1], K_HAT[None, :], -np.ones(1))
    np.testing.assert_allclose(left[0], [-1.0, 0, 0])
    # counter-clockwise: at the obstacle's east side the swirl points north
    np.testing.assert_allclose(swirl(np.array([[10.0, 0, 0]]), K_HAT[None, :], np.ones(1))[0], [0, 1.0, 0])
    # vertical manoeuvre: axis = left of the course, sign -1 goes under
    wing_left = np.array([[-1.0, 0, 0]])
    np.testing.assert_allclose(swirl(d0[:1], wing_left, -np.ones(1))[0], [0, 0, -1.0])


def test_repulsion_gain_piecewise_eq_6_6():
    rc, rs, ra, smax = np.array([2.0]), np.array([4.0]), np.array([10.0]), 3.0
    g = lambda d: float(repulsion_gain(np.array([d]), rc, rs, ra, smax)[0])
    assert g(3.0) == smax and g(4.0) == smax
    assert g(7.0) == pytest.approx(smax / 2)
    assert g(10.0) == 0.0 and g(50.0) == 0.0
    assert g(4.0 + 1e-9) == pytest.approx(smax)


def test_obstacle_angle():
    m = np.array([0, 1.0, 0])
    d0 = np.array([[0, -10.0, 0], [0, 10.0, 0], [-10.0, 0, 0], [0, 0, 0]])
    np.testing.assert_allclose(obstacle_angle(m, d0), [0.0, math.pi, math.pi / 2, 0.0], atol=1e-12)


def test_field_config_validation():
    with pytest.raises(ValueError, match="FieldConfig.alpha_pf"):
        FieldConfig(alpha_pf=1.5)
    with pytest.raises(ValueError, match="FieldConfig.theta_cut_deg"):
        FieldConfig(theta_cut_deg=0.0)
    with pytest.raises(ValueError, match="FieldConfig.s_max_s_per_m"):
        FieldConfig(s_max_s_per_m=math.nan)


def _one(pos, vel, ra=30.0, rs=4.0, static=False):
    return ObstacleSet(np.array([5]), np.array([pos], float), np.array([vel], float), [2.0], [rs], [ra], [120.0],
                       static=[static])


def _avoider(**field):
    path = GlobalPath(np.array([[0.0, 1000.0, 50.0]]))
    return PotentialFieldAvoider(path, AvoiderConfig(airspeed_mps=10.0, field=FieldConfig(**field)))


def test_field_engages_inside_action_radius_and_turns_right_head_on():
    av = _avoider()
    own = OwnState([0, 0, 50.0], [0, 10.0, 0])
    far = av.plan(own, _one([0, 100, 50.0], [0, -10, 0]))  # B_CPA 50 m ahead > R_a = 30
    assert far.threats.tolist() == [0] and far.engaged == {} and far.avoided
    near = av.plan(own, _one([0, 40, 50.0], [0, -10, 0]))  # B_CPA 20 m ahead
    assert near.engaged == {5: Manoeuvre.TURN_RIGHT} and not near.avoided
    assert near.desired_velocity_mps[0] > 0.0  # to the east: right
    # S_max scales with speed: field magnitude = s_max_s_per_m * V * ramp
    expected = 0.4 * 10.0 * (30.0 - 20.0) / (30.0 - 4.0)
    assert np.linalg.norm(near.repulsion) == pytest.approx(expected)


def test_hysteresis_on_the_action_zone_edge():
    av = _avoider(hysteresis_frac=0.25)
    own = OwnState([0, 0, 50.0], [0, 10.0, 0])
    seq = []
    # B_CPA distance (head-on, equal speeds) = half the range: oscillate across R_a = 30 within the band
    for rng in [58.0, 62.0, 58.0, 66.0, 70.0, 74.0, 76.0, 58.0]:
        seq.append(bool(av.plan(own, _one([0, rng, 50.0], [0, -10, 0])).engaged))
    # B_CPA at 29, 31, 29, 33, 35, 37 m: engaged, kept inside the band (to 37.5 m); 38 m: released; 29 m: again
    assert seq == [True, True, True, True, True, True, False, True]


def test_theta_cut_off_releases_and_latches():
    av = _avoider(theta_cut_deg=90.0)
    own = OwnState([0, 0, 50.0], [0, 10.0, 0])
    assert av.plan(own, _one([0, 40, 50.0], [0, -10, 0])).engaged
    # the obstacle's CPA point now lies behind the desired motion (still converging from behind): overcome
    plan = av.plan(own, _one([0, -20, 50.0], [0, 15, 0]))
    assert plan.engaged == {} and plan.avoided
    # not re-engaged while it stays a threat
    assert av.plan(own, _one([0, -20, 50.0], [0, 15, 0])).engaged == {}


def test_inside_collision_radius_escapes_along_d0():
    av = _avoider()
    own = OwnState([0, 0, 50.0], [0, 10.0, 0])
    av.plan(own, _one([0, 40, 50.0], [0, -10, 0]))
    plan = av.plan(own, _one([1.0, 1.5, 50.0], [0, -10, 0]))
    # t_CPA = 0.075 s, B_CPA = (1, 0.75): |d0| = 1.25 m < R_c = 2 m; the "infinite" field points along d0
    d = plan.desired_velocity_mps / np.linalg.norm(plan.desired_velocity_mps)
    np.testing.assert_allclose(d, [-0.8, -0.6, 0.0], atol=1e-12)


def test_descend_steeper_swirls_under_and_level_off_levels():
    av = _avoider()
    own = OwnState([0, 0, 50.0], [0, 9.8, -2.0])
    plan = av.plan(own, _one([0, 40, 42.0], [0, -10, 2.0]))
    assert plan.engaged == {5: Manoeuvre.DESCEND_STEEPER}
    assert plan.repulsion[2] < 0.0
    av = _avoider()
    own = OwnState([0, 0, 50.0], [0, 9.8, 2.0])
    plan = av.plan(own, _one([0, 40, 58.0], [0, -10, -2.0]))
    assert plan.engaged == {5: Manoeuvre.LEVEL_OFF}
    assert plan.desired_velocity_mps[2] == 0.0


def test_sum_in_t_cpa_order_is_order_independent_of_input_rows():
    own = OwnState([0, 0, 50.0], [0, 10.0, 0])
    pos = np.array([[0, 40, 50.0], [2.0, 30, 50.0], [-1.0, 45, 51.0]])
    vel = np.array([[0, -10, 0], [0, -8, 0], [0, -9, 0.0]])
    def run(order):
        av = _avoider()
        s = ObstacleSet(np.array([1, 2, 3])[order], pos[order], vel[order], [2.0] * 3, [4.0] * 3, [30.0] * 3, [120.0] * 3)
        return av.plan(own, s)
    a, b = run([0, 1, 2]), run([2, 0, 1])
    np.testing.assert_array_equal(a.desired_velocity_mps, b.desired_velocity_mps)  # bit-identical
    assert len(a.engaged) == 3
