"""uavsim.encounter.metrics against closed forms."""

import math

import numpy as np
import pytest

from uavsim.encounter.metrics import (
    ObstacleTruth,
    aggregate,
    compute_metrics,
    fitness_eq_8_1,
    path_deviation,
    return_to_path,
    surface_distance,
    time_below,
)
from uavsim.encounter.scenario import ShapeConfig, ZonesConfig


def test_sphere_and_box_distances_closed_form():
    sph = ShapeConfig(kind="sphere", radius_m=2.0)
    pts = np.array([[5.0, 0, 0], [0, 0, 1.0], [3, 4, 0]])
    assert surface_distance(sph, np.zeros(3), pts) == pytest.approx([3.0, 0.0, 3.0])
    box = ShapeConfig(kind="box", a_m=1.0, b_m=2.0, c_m=3.0)
    pts = np.array([[4.0, 0, 0], [4.0, 6.0, 0], [2.0, 3.0, 7.0], [0.5, 0.5, 0.5]])
    expected = [3.0, 5.0, math.sqrt(1 + 1 + 16), 0.0]
    assert surface_distance(box, np.zeros(3), pts) == pytest.approx(expected)


def test_yaw_rotates_the_shape_about_z_from_x():
    # a-axis (4 m) along +x at yaw 0; yaw 90 deg puts it along y.
    box = ShapeConfig(kind="box", a_m=4.0, b_m=1.0, c_m=1.0, yaw_deg=90.0)
    d = surface_distance(box, np.zeros(3), np.array([[0.0, 6.0, 0], [6.0, 0, 0]]))
    assert d == pytest.approx([2.0, 5.0])
    # yaw 45 deg (counter-clockwise from +x): the long axis points north-east
    box45 = ShapeConfig(kind="box", a_m=4.0, b_m=1.0, c_m=1.0, yaw_deg=45.0)
    ne, nw = np.array([[5.0, 5.0, 0]]), np.array([[-5.0, 5.0, 0]])
    assert surface_distance(box45, np.zeros(3), ne)[0] == pytest.approx(math.sqrt(50) - 4)
    assert surface_distance(box45, np.zeros(3), nw)[0] == pytest.approx(math.sqrt(50) - 1)


def test_cylinder_distance_closed_form():
    cyl = ShapeConfig(kind="cylinder", radius_m=2.0, c_m=5.0)
    pts = np.array([[5.0, 0, 0], [0, 0, 8.0], [3.0 * 0.6, 3.0 * 0.8, 9.0], [1.0, 0, 4.0]])
    assert surface_distance(cyl, np.zeros(3), pts) == pytest.approx([3.0, 3.0, math.hypot(1.0, 4.0), 0.0])


def test_ellipsoid_distance_matches_dense_surface_sampling():
    ell = ShapeConfig(kind="ellipsoid", a_m=3.0, b_m=2.0, c_m=1.0)
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 1200), np.linspace(0, np.pi, 600))
    surf = np.stack([3 * np.cos(u) * np.sin(v), 2 * np.sin(u) * np.sin(v), np.cos(v)], -1).reshape(-1, 3)
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(5, 3)) * 4 + 1
    got = surface_distance(ell, np.zeros(3), pts)
    brute = [np.min(np.linalg.norm(surf - p, axis=1)) for p in pts]
    gamma = np.sum((pts / [3, 2, 1]) ** 2, axis=1)
    for g, b, gm in zip(got, brute, gamma):
        if gm > 1:
            assert g == pytest.approx(b, abs=2e-2)  # brute force is itself ~1 cm coarse
            assert g <= b + 1e-9  # and never above a surface point's distance
        else:
            assert g == 0.0


def test_superellipsoid_p1_is_the_sphere_and_large_p_approaches_the_box():
    sph = ShapeConfig(kind="superellipsoid", a_m=2, b_m=2, c_m=2, p=1.0)
    p = np.array([[5.0, 3.0, 1.0]])
    assert surface_distance(sph, np.zeros(3), p)[0] == pytest.approx(np.linalg.norm(p) - 2, abs=1e-9)
    box = ShapeConfig(kind="box", a_m=2, b_m=2, c_m=2)
    near_box = ShapeConfig(kind="superellipsoid", a_m=2, b_m=2, c_m=2, p=20.0)   # the schema bound: beyond ~20 use kind = "box"
    q = np.array([[5.0, 0.5, 0.2]])  # faces the x face: both give 3
    assert surface_distance(near_box, np.zeros(3), q)[0] == pytest.approx(surface_distance(box, np.zeros(3), q)[0], abs=1e-6)


def test_time_below_exact_for_linear_separation_independent_of_step():
    # d(t) = |t - 5| on [0, 10]: time with d <= 2 is exactly 4 s for any grid with a sample at the vertex
    for n in (11, 101, 1001):
        t = np.linspace(0, 10, n)
        assert time_below(t, np.abs(t - 5), 2.0) == pytest.approx(4.0, abs=1e-12)
    # and with crossings between samples
    t = np.array([0.0, 3.0, 7.0, 10.0])
    assert time_below(t, np.abs(t - 5), 2.0) == pytest.approx(4.0)


def test_fitness_counts_instants_and_does_not_depend_on_the_log_step():
    # straight pass by a sphere of radius 2 at 10 m/s, miss distance 3 (from the surface 1 m)
    zones = ZonesConfig(collision_margin_m=0.5, safety_margin_m=4.0, action_margin_m=10.0)
    sph = ShapeConfig(kind="sphere", radius_m=2.0)
    results = []
    for dt in (0.02, 0.01, 0.001):
        t = np.arange(0, 10 + dt / 2, dt)
        pos = np.stack([t * 10 - 50, np.full_like(t, 3.0), np.zeros_like(t)], -1)
        d = surface_distance(sph, np.zeros(3), pos)
        results.append(fitness_eq_8_1(t, [d], zones.collision_margin_m, zones.safety_margin_m))
    # closed form: d <= 4 where |x|^2 + 9 <= 36, |x| <= sqrt(27) -> 2 sqrt(27)/10 s of time;
    # collision zone needs |x|^2 + 9 <= 6.25: never. Instants of 0.02 s inside:
    t_in = 2 * math.sqrt(27) / 10
    assert all(abs(r - t_in / 0.02) <= 1 for r in results)
    assert results[1] == results[2]


def test_fitness_weight_50_inside_the_collision_zone():
    t = np.arange(0, 1.0001, 0.01)
    d = np.zeros_like(t)  # 51 instants, all inside R_c
    assert fitness_eq_8_1(t, [d], 0.1, 1.0) == 50 * 51
    with pytest.raises(ValueError, match="instant_s"):
        fitness_eq_8_1(np.array([0.0, 0.1]), [np.zeros(2)], 0.1, 1.0)


def test_path_deviation_and_return():
    wp = np.array([[0.0, 0, 100], [0, 100, 100]])
    pts = np.array([[3.0, 50, 100], [0, -4, 100], [0, 50, 96]])
    assert path_deviation(pts, wp) == pytest.approx([3.0, 4.0, 4.0])
    t = np.arange(0, 10.01, 0.1)
    dev = np.where((t > 2) & (t < 6), 8.0, 1.0)
    returned, t_leave, ttr = return_to_path(t, dev, 5.0)
    assert returned and t_leave == pytest.approx(2.1) and ttr == pytest.approx(3.9)
    never_left = return_to_path(t, np.ones_like(t), 5.0)
    assert never_left[0] is True and math.isnan(never_left[1]) and never_left[2] == 0.0
    assert return_to_path(t, np.where(t > 5, 9.0, 0.0), 5.0)[0] is False


def test_compute_metrics_head_on_collision_and_aggregate():
    t = np.arange(0, 10.0001, 0.01)
    pos = np.stack([np.zeros_like(t), 15 * t, np.full_like(t, 100.0)], -1)
    # obstacle flying south along the same line at 10 m/s from y = 200: meets at t = 8 s
    cen = np.stack([np.zeros_like(t), 200 - 10 * t, np.full_like(t, 100.0)], -1)
    ob = ObstacleTruth(ShapeConfig(kind="sphere", radius_m=2.0), cen)
    zones = ZonesConfig(collision_margin_m=1.05, safety_margin_m=4.0, action_margin_m=20.0)
    m = compute_metrics(t, pos, np.zeros_like(t), [ob], zones, np.array([[0, 0, 100.0], [0, 500, 100]]),
                        detection_times_s=[4.0])
    assert m.collision and not m.close_call and m.min_separation_m == 0.0
    assert m.t_min_separation_s == pytest.approx(8.0 - 2.0 / 25, abs=0.011)
    assert m.first_detection_range_m == pytest.approx(200 - 25 * 4 - 2)
    # time inside surface+1.05 m: closing at 25 m/s, from d = 1.05 until the end of the overlap
    assert m.time_in_collision_zone_s == pytest.approx((1.05 + 2 * 2 + 1.05) / 25, abs=2e-3)
    agg = aggregate([m.as_dict(), {**m.as_dict(), "collision": False, "close_call": True}])
    assert agg["failure_rate"] == 0.5 and agg["close_call_rate"] == 0.5 and agg["runs"] == 2


def test_max_bank_counts_up_to_the_first_collision():
    t = np.arange(0, 10.0001, 0.01)
    pos = np.stack([np.zeros_like(t), 15 * t, np.full_like(t, 100.0)], -1)
    cen = np.tile([0.0, 120.0, 100.0], (len(t), 1))  # static sphere on the path, reached at ~7.9 s
    roll = np.where(t < 5, np.radians(30.0), np.radians(150.0))  # tumbling after the hit
    zones = ZonesConfig(collision_margin_m=1.0, safety_margin_m=4.0, action_margin_m=20.0)
    m = compute_metrics(t, pos, roll, [ObstacleTruth(ShapeConfig(kind="sphere", radius_m=2.0), cen)], zones,
                        np.array([[0, 0, 100.0], [0, 500, 100]]))
    assert m.collision and m.t_first_collision_s == pytest.approx((120 - 3) / 15, abs=0.011)
    assert m.max_bank_deg == pytest.approx(150.0)  # the tumble started before the hit here
    roll2 = np.where(t < 8.5, np.radians(30.0), np.radians(150.0))
    m2 = compute_metrics(t, pos, roll2, [ObstacleTruth(ShapeConfig(kind="sphere", radius_m=2.0), cen)], zones,
                         np.array([[0, 0, 100.0], [0, 500, 100]]))
    assert m2.max_bank_deg == pytest.approx(30.0)


def _random_outside(rng, axes, m, n):
    """Points outside |x/a|^m + ... = 1 in the first octant: near the surface, far, on the axes and planes."""
    d = np.abs(rng.normal(size=(n, 3)))
    d /= np.sum((d / axes) ** m, axis=1)[:, None] ** (1.0 / m)   # onto the surface
    scale = np.concatenate([1.0 + 10.0 ** rng.uniform(-9, -1, n // 2), rng.uniform(1.1, 300.0, n - n // 2)])
    q = d * scale[:, None]
    q[:5, 1:] = 0.0   # on the x axis
    q[5:10, 2] = 0.0  # in the z = 0 plane
    return q


@pytest.mark.parametrize("m", [2.0, 3.0])
def test_compiled_inner_bisection_is_the_numpy_one_bit_for_bit(m, monkeypatch):
    """uavsim.encounter.metrics_kernels runs the same 48 halvings per point as the numpy loop: every
    distance equal to the last bit (the studies' tables depend on these metrics)."""
    from uavsim.encounter import metrics as M
    from uavsim.encounter import metrics_kernels as mk

    assert mk.FAST.is_on()
    rng = np.random.default_rng(11)
    for axes in (np.array([3.0, 1.5, 1.0]), np.array([2.0, 2.0, 2.0]), np.array([40.0, 0.3, 7.0])):
        q = _random_outside(rng, axes, m, 400)
        fast = M._project_distance(q, axes, m)
        monkeypatch.setattr(mk, "SQUARE_EXPONENTS", ())
        ref = M._project_distance(q, axes, m)
        monkeypatch.undo()
        assert fast.tobytes() == ref.tobytes()


def test_bisection_distance_against_closed_forms():
    """The projection (not the sphere shortcut) on a sphere, |q| - r, and on a spheroid's equator and pole
    (q on an axis: the distance along it), to 1e-9 m."""
    from uavsim.encounter.metrics import _project_distance

    rng = np.random.default_rng(5)
    q = np.abs(rng.normal(size=(200, 3))) * rng.uniform(0.5, 50.0, (200, 1)) + 2.5
    got = _project_distance(q, np.array([2.0, 2.0, 2.0]), 2.0)
    assert np.max(np.abs(got - (np.linalg.norm(q, axis=1) - 2.0))) < 1e-9
    axes = np.array([3.0, 3.0, 1.0])
    on_axes = np.array([[7.0, 0.0, 0.0], [0.0, 4.5, 0.0], [0.0, 0.0, 9.0]])
    assert np.max(np.abs(_project_distance(on_axes, axes, 2.0) - [4.0, 1.5, 8.0])) < 1e-9
