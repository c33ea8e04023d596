"""planners.cpa (thesis eqs 6.1-6.2): closed cases, shapes, bad input, properties (hypothesis)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planners
from planners import PARALLEL_REL_EPS, cpa


def test_public_name_is_the_function():
    assert callable(planners.cpa)
    assert planners.cpa is cpa


def test_head_on_closed_form():
    # 100 m apart, closing at 20 m/s, 3 m lateral and 4 m vertical miss: t = 5 s, d = 5 m
    t, d = cpa([0, 0, 0], [0, 10, 0], [3, 100, 4], [0, -10, 0])
    assert isinstance(t, float) and isinstance(d, float)
    assert t == pytest.approx(5.0, abs=1e-12)
    assert d == pytest.approx(5.0, abs=1e-12)


def test_crossing_closed_form():
    # own north at 10 m/s from origin, obstacle east-west at 10 m/s from (100, 100): they meet at (0, 100) at t = 10
    t, d = cpa([0, 0, 0], [0, 10, 0], [100, 100, 0], [-10, 0, 0])
    assert t == pytest.approx(10.0, abs=1e-12) and d == pytest.approx(0.0, abs=1e-9)


def test_diverging_gives_negative_time_unclamped():
    t, d = cpa([0, 0, 0], [0, 10, 0], [0, -50, 0], [0, -10, 0])
    assert t == pytest.approx(-2.5)
    assert d == pytest.approx(0.0, abs=1e-12)


def test_zero_relative_velocity():
    t, d = cpa([0, 0, 0], [3, 4, 0], [6, 8, 0], [3, 4, 0])
    assert t == 0.0 and d == pytest.approx(10.0)
    t, d = cpa([1, 2, 3], [0, 0, 0], [1, 2, 5], [0, 0, 0])
    assert t == 0.0 and d == pytest.approx(2.0)


def test_relative_velocity_below_threshold_is_parallel():
    v = np.array([0.0, 10.0, 0.0])
    t, d = cpa([0, 0, 0], v, [0, 30, 40], v + np.array([0, 10.0 * PARALLEL_REL_EPS * 0.5, 0]))
    assert t == 0.0 and d == pytest.approx(50.0)
    t, d = cpa([0, 0, 0], v, [0, 30, 40], v + np.array([0, -1e-6, 0]))  # far above threshold: real CPA
    assert t == pytest.approx(3e7) and d == pytest.approx(40.0, abs=1e-6)


def test_vectorised_matches_rows():
    rng = np.random.default_rng(1)
    p_obs = rng.normal(size=(7, 3)) * 100
    v_obs = rng.normal(size=(7, 3)) * 10
    p, v = np.array([1.0, 2.0, 3.0]), np.array([0.0, 12.0, 1.0])
    t, d = cpa(p, v, p_obs, v_obs)
    assert t.shape == (7,) and d.shape == (7,)
    for i in range(7):
        ti, di = cpa(p, v, p_obs[i], v_obs[i])
        assert ti == t[i] and di == d[i]
    # own also given per row
    t2, d2 = cpa(np.tile(p, (7, 1)), np.tile(v, (7, 1)), p_obs, v_obs)
    np.testing.assert_array_equal(t2, t)


@pytest.mark.parametrize("field", ["p_own", "v_own", "p_obs", "v_obs"])
def test_nan_raises_naming_field(field):
    args = {"p_own": [0, 0, 0], "v_own": [0, 1, 0], "p_obs": [0, 10, 0], "v_obs": [0, -1, 0]}
    args[field] = [0, math.nan, 0]
    with pytest.raises(ValueError, match=f"cpa.{field} .*finite"):
        cpa(**args)


def test_wrong_shape_raises():
    with pytest.raises(ValueError, match=r"cpa.p_obs .*shape"):
        cpa([0, 0, 0], [0, 1, 0], [0, 10], [0, -1, 0])
    with pytest.raises(ValueError, match=r"cpa: shapes .*must broadcast"):
        cpa(np.zeros((2, 3)), [0, 1, 0], np.zeros((3, 3)), [0, -1, 0])


coord = st.floats(-1000.0, 1000.0, allow_nan=False, allow_infinity=False)
speed = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)
vec_p = st.tuples(coord, coord, coord).map(np.array)
vec_v = st.tuples(speed, speed, speed).map(np.array)


def _brute_force(dp: np.ndarray, dv: np.ndarray) -> tuple[float, float]:
    """Minimise |dp + dv t| over t by a dense grid and golden-section refinement (no eq. 6.1)."""
    def dist(t):
        r = dp + dv * t
        return math.sqrt(float(r @ r))

    horizon = 2.0 * math.sqrt(float(dp @ dp)) / math.sqrt(float(dv @ dv)) + 1.0  # |t*| <= |dp| / |dv|
    grid = np.linspace(-horizon, horizon, 4001)
    vals = [dist(t) for t in grid]
    i = int(np.argmin(vals))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = dist(c), dist(d)
    for _ in range(200):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = dist(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = dist(d)
    t_best = 0.5 * (a + b)
    return t_best, dist(t_best)


@settings(max_examples=150, deadline=None)
@given(vec_p, vec_v, vec_p, vec_v)
def test_matches_brute_force(p1, v1, p2, v2):
    dv = v1 - v2
    if float(np.linalg.norm(dv)) < 1e-2:
        return
    t, d = cpa(p1, v1, p2, v2)
    t_bf, d_bf = _brute_force(p1 - p2, dv)
    assert abs(d - d_bf) <= 1e-9
    # the analytic time is at least as good a minimiser as the brute-force one ...
    r = (p1 - p2) + dv * t
    assert math.sqrt(float(r @ r)) <= d_bf + 1e-9
    # ... and the same time, to the resolution with which distances can locate it:
    # |dp + dv t| exceeds its minimum by less than the rounding `res` within `width` of t*
    res = 4e-16 * (float(np.linalg.norm(p1 - p2)) + float(np.linalg.norm(dv)) * abs(t) + 1.0)
    width = (math.sqrt(2.0 * max(d_bf, res) * res) + res) / float(np.linalg.norm(dv))
    assert abs(t - t_bf) <= 10.0 * width + 1e-12 * (1.0 + abs(t))


@settings(max_examples=150, deadline=None)
@given(vec_p, vec_v, vec_p, vec_v, vec_p)
def test_invariant_under_common_translation(p1, v1, p2, v2, c):
    if float(np.linalg.norm(v1 - v2)) < 1e-1:
        return
    t0, d0 = cpa(p1, v1, p2, v2)
    t1, d1 = cpa(p1 + c, v1, p2 + c, v2)
    assert t1 == pytest.approx(t0, rel=1e-9, abs=1e-7)
    assert d1 == pytest.approx(d0, rel=1e-9, abs=1e-7)


@settings(max_examples=150, deadline=None)
@given(vec_p, vec_v, vec_p, vec_v, vec_v)
def test_invariant_under_common_velocity(p1, v1, p2, v2, u):
    if float(np.linalg.norm(v1 - v2)) < 1e-1:
        return
    t0, d0 = cpa(p1, v1, p2, v2)
    t1, d1 = cpa(p1, v1 + u, p2, v2 + u)
    assert t1 == pytest.approx(t0, rel=1e-9, abs=1e-7)
    assert d1 == pytest.approx(d0, rel=1e-9, abs=1e-7)


@settings(max_examples=150, deadline=None)
@given(vec_p, vec_v, vec_p, vec_v)
def test_symmetric_between_own_and_obstacle(p1, v1, p2, v2):
    assert cpa(p1, v1, p2, v2) == cpa(p2, v2, p1, v1)


def test_finite_inputs_that_overflow_are_an_error_not_nan():
    from planners import cpa

    with pytest.raises(ValueError, match="overflow double precision"):
        cpa([1e308, 0.0, 0.0], [1.0, 0.0, 0.0], [-1e308, 0.0, 0.0], [-1.0, 0.0, 0.0])
    t, d = cpa([1e6, 0.0, 0.0], [-10.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert t == pytest.approx(1e5) and d == pytest.approx(0.0, abs=1e-6)
