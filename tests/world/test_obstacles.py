"""Obstacle truth: analytic motion, vectorised table, validation, JSON round trip."""

import math

import numpy as np
import pytest

from uavsim.world.obstacles import Linear, MotionTable, Obstacle, Shape, Static, Waypoints


def test_linear_motion_and_course_convention():
    m = Linear.from_course((0, 0, 100), 10.0, course_deg=90.0, climb_deg=30.0)  # east, climbing
    v = np.asarray(m.velocity_mps)
    assert np.allclose(v, [10 * math.cos(math.radians(30)), 0, 5.0], atol=1e-12)
    assert np.allclose(m.position_at(2.0), [2 * v[0], 0, 110.0])
    d = Linear.from_course((0, 0, 100), 10.0, course_deg=0.0, climb_deg=-10.0)  # north, descending
    assert d.velocity_mps[1] > 0 and d.velocity_mps[2] < 0 and abs(d.velocity_mps[0]) < 1e-12
    ts = np.array([0.0, 1.0, 2.5])
    assert m.position_at(ts).shape == (3, 3) and np.allclose(m.position_at(ts)[2], m.position_at(2.5))


def test_waypoints_constant_speed_and_ends():
    w = Waypoints(((0, 0, 0), (30, 0, 0), (30, 40, 0)), speed_mps=10.0, t0_s=1.0)
    assert np.allclose(w.position_at(0.0), [0, 0, 0])          # waiting before t0
    assert np.allclose(w.position_at(4.0), [30, 0, 0])         # corner after 30 m
    assert np.allclose(w.position_at(6.0), [30, 20, 0])
    assert np.allclose(w.velocity_at(6.0), [0, 10, 0])
    assert np.allclose(w.position_at(100.0), [30, 40, 0]) and np.allclose(w.velocity_at(100.0), 0)
    # constant speed: finite differences of position give speed 10 everywhere except at corners
    t = np.linspace(1.05, 7.95, 200)
    sp = np.linalg.norm(np.diff(w.position_at(t), axis=0), axis=1) / np.diff(t)
    assert np.all(sp <= 10.0 + 1e-9) and np.median(sp) == pytest.approx(10.0)
    loop = Waypoints(((0, 0, 0), (10, 0, 0)), 5.0, loop=True)
    assert np.allclose(loop.position_at(4.0 + 0.5), loop.position_at(0.5))  # period 20 m / 5 m/s


def test_motion_table_matches_each_obstacle():
    obs = [Obstacle("a", Shape.SPHERE, (1,), Static((1, 2, 3))),
           Obstacle("b", Shape.BOX, (1, 1, 1), Linear((0, 0, 0), (1, -2, 0.5), t0_s=2.0)),
           Obstacle("c", Shape.CYLINDER, (1, 2), Waypoints(((0, 0, 0), (0, 10, 10)), 3.0))]
    tab = MotionTable(obs)
    t = np.array([0.0, 1.3, 7.0])
    P, V = tab.positions(t), tab.velocities(t)
    for i, o in enumerate(obs):
        assert np.allclose(P[:, i], o.position_at(t)) and np.allclose(V[:, i], o.velocity_at(t))
    assert tab.positions(1.3).shape == (3, 3)


def test_obstacle_validation_names_field():
    with pytest.raises(ValueError, match=r"Obstacle.size_m"):
        Obstacle("x", Shape.BOX, (1, 2), Static((0, 0, 0)))
    with pytest.raises(ValueError, match=r"Obstacle.exponents"):
        Obstacle("x", Shape.SUPERELLIPSOID, (1, 2, 3), Static((0, 0, 0)), exponents=(0.5, 1, 1))
    with pytest.raises(ValueError, match=r"Waypoints.speed_mps"):
        Waypoints(((0, 0, 0), (1, 0, 0)), 0.0)
    with pytest.raises(ValueError, match=r"Obstacle.rgba.*alpha > 0"):
        Obstacle("x", Shape.SPHERE, (1,), Static((0, 0, 0)), rgba=(1, 0, 0, 0))
    with pytest.raises(ValueError, match=r"Static.position_m"):
        Static((0, 0))


def test_dict_round_trip_and_bounding_radius():
    o = Obstacle("w", Shape.SUPERELLIPSOID, (2, 1, 3), Waypoints(((0, 0, 0), (5, 5, 5)), 2.0, loop=True),
                 exponents=(2, 2, 4), yaw_rad=0.3, cooperative=True)
    assert Obstacle.from_dict(o.to_dict()) == o
    assert Obstacle("b", Shape.BOX, (1, 2, 2), Static((0, 0, 0))).bounding_radius_m == pytest.approx(3.0)
    se = o.superellipsoid(1.0)
    assert o.bounding_radius_m == pytest.approx(se.bounding_radius_m)
    assert np.allclose(se.center_m, o.position_at(1.0))
