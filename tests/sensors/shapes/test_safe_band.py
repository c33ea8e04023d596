"""fit_rays steps 4 and 8: a hidden vertical that a band of hits spans end to end (a scan plane cutting a ball
near its bottom or top): grown on the open side, and the ball through the band (analytic cases)."""

import math

import numpy as np
import pytest

from sensors.shapes.fit_config import FitConfig
from sensors.shapes.rays import RaySet
from sensors.shapes.safe_band import BAND_MAX_HEIGHT, _ball_through, _band_ball
from sensors.shapes.safe_fit import OWN_HITS_MIN, SafetyConfig, fit_rays
from sensors.shapes.safe_steps import _Constraints, _grow_hidden, _own_hits_held, _shape
from sensors.shapes.scoring import score_shapes
from uavsim.world.superellipsoid import Superellipsoid


def _band_scans(truth, seed, sigma, pitches_deg):
    """Level lidar sweeps from (0, 0, 100) (0.25 deg in azimuth over +-9 deg), one scan per pitch: where the
    scan planes cut the ball near its bottom (top), a band of hits with misses beside and below (above) it
    and no ray on the other side."""
    rng = np.random.default_rng(seed)
    D, S = [], []
    for k, pitch in enumerate(np.asarray(pitches_deg) + rng.uniform(-0.05, 0.05)):
        e = math.radians(pitch)
        for a in np.radians(np.arange(-9.0, 9.0, 0.25) + rng.uniform(0.0, 0.25)):
            D.append([math.cos(a) * math.cos(e), math.sin(a) * math.cos(e), math.sin(e)])
            S.append(k)
    D = np.array(D)
    O = np.tile([0.0, 0.0, 100.0], (len(D), 1))
    r = truth.intersect_rays(O, D)
    return O, D, np.where(np.isfinite(r), r + rng.normal(0.0, sigma, len(r)), np.nan), np.array(S)


@pytest.mark.parametrize("above", [True, False])
@pytest.mark.parametrize("sigma", [0.07, 0.2])
@pytest.mark.parametrize("seed", [0, 1])
def test_a_ball_cut_near_its_bottom_or_top_by_scan_planes_is_held(above, sigma, seed):
    """A 2.4 m ball 50 m ahead, its centre 2 m above (below) the sensor: six sweeps pitching -1.2 .. 0.1 deg
    (mirrored) cut a 0.45 m band of ~27 hits near its bottom (top), misses beside and below (above) it, no
    ray on the other side. Main grew the hidden height symmetric (the misses below stop both ends) and kept
    the band's width: 1.4 x 0.3 m of a 2.4 m ball, coverage 0.03-0.06 (0.71 and 0.95 in 2 of 12 cases). Now
    the ball through the band holds it (coverage >= 0.95), no ray enters beyond 3 sigma, and the hits stay
    held."""
    zc = 2.0 if above else -2.0
    truth = Superellipsoid(2.4, 2.4, 2.4, 1.0, 1.0, 1.0, center_m=(50.0, 0.0, 100.0 + zc))
    pitches = np.linspace(-1.2, 0.1, 6) * (1.0 if above else -1.0)
    O, D, r, S = _band_scans(truth, seed, sigma, pitches)
    hits = np.isfinite(r)
    assert 20 <= int(np.sum(hits)) <= 35 and np.ptp((O + D * r[:, None])[hits, 2]) < 0.6  # a band
    fit = fit_rays(O, D, r, 100.0, FitConfig(range_sigma_m=sigma), SafetyConfig(max_semi_axis_m=5.0), scan_ids=S,
                   seed=seed)
    assert score_shapes(truth, fit.shape, 20000, 1).coverage >= 0.95
    assert fit.max_penetration_m <= 3.0 * sigma
    assert _own_hits_held(fit.shape, (O + D * r[:, None])[hits], sigma) >= OWN_HITS_MIN
    assert all(a.status != "observed" for a in fit.axes)  # the band fixes none of the ball's extents


def test_a_hidden_axis_the_hits_span_end_to_end_grows_on_the_side_free_space_leaves_open():
    """Step 4: a flat 2 x 2 x 0.2 m slab of hits (the band), horizontal misses 0.6 m below its centre and none
    above. Grown symmetric, the misses below stop the height at 0.6 m (+ the tolerance); grown on the open side (main had
    no such growth), it reaches the 5 m cap above with its lower end kept, boxy along the axis (exponent
    10: a rounder profile would taper at the kept end and let the band's hits out)."""
    rng = np.random.default_rng(0)
    ang, rad = rng.uniform(0.0, 2.0 * math.pi, 200), 1.8 * np.sqrt(rng.uniform(0.0, 1.0, 200))
    hits = np.column_stack([rad * np.cos(ang), rad * np.sin(ang), rng.uniform(-0.2, 0.2, 200)])
    o = np.array([[-30.0, y, -0.6] for y in np.linspace(-4.0, 4.0, 33)])
    rays = RaySet.build(o, np.tile([1.0, 0.0, 0.0], (len(o), 1)), np.full(len(o), np.nan), 100.0)
    cons = _Constraints(rays, 0.05, 0.15)
    sizes, exps = np.array([2.0, 2.0, 0.2]), np.array([4.0, 4.0, 2.0])
    sym = _grow_hidden(cons, hits, np.zeros(3), 0.0, sizes, exps, 2, 5.0, 16)
    assert sym[1][2] <= 0.6 + cons.tol  # the misses below, entered at most by the tolerance
    got = _grow_hidden(cons, hits, np.zeros(3), 0.0, sizes, exps, 2, 5.0, 16, box_exp=10.0, sigma_m=0.05)
    c, s, e, at_cap = got[0], got[1], got[2], got[3]
    assert at_cap and s[2] == pytest.approx(5.0) and e[2] == 10.0
    assert c[2] - s[2] == pytest.approx(sym[0][2] - sym[1][2], abs=1e-9)  # the lower end kept where it was
    assert _own_hits_held(_shape(c, 0.0, s, e), hits, 0.05) >= OWN_HITS_MIN
    assert cons.depth(c, 0.0, s, e) <= cons.tol


@pytest.mark.parametrize("sensor_z, grows", [((0.0, 0.0), "both"), ((3.0, 3.0), "down")])
def test_a_vertical_end_counts_as_seen_only_from_a_sensor_beyond_it(sensor_z, grows):
    """Step 4: hits from z = -0.85 to 1.75 on a face, an estimate 1.94 m tall about z = 0 (the hits reach its top
    end, not its bottom): the pitching-band plate of ``test_safe_fit`` with extra cold starts. Seen from a
    sensor at z = 0 (between the ends) the hits near the top lie on the face, not on a top: nothing says where
    the plate ends, so the height grows symmetric to the 5 m cap (main kept the top and grew down: coverage
    0.74 of an 8 m plate centred on the band). From a sensor 3 m up the top is seen (hits on it could be a
    top face) and stays where it is."""
    rng = np.random.default_rng(0)
    hits = np.column_stack([np.full(300, -0.4), rng.uniform(-3.0, 3.0, 300), rng.uniform(-0.85, 1.75, 300)])
    sizes, exps = np.array([0.4, 3.0, 1.94]), np.array([8.0, 8.0, 4.0])
    c, s, _e, at_cap, _yaw, _ok = _grow_hidden(None, hits, np.zeros(3), 0.0, sizes, exps, 2, 5.0, 0,
                                              sensor_z=sensor_z)
    assert at_cap and s[2] == pytest.approx(5.0)
    if grows == "both":
        assert c[2] == pytest.approx(0.0)
    else:
        assert c[2] + s[2] == pytest.approx(1.94)  # the top kept
    # without the sensor's height (main's rule): the top kept from either sensor
    c0, s0 = _grow_hidden(None, hits, np.zeros(3), 0.0, sizes, exps, 2, 5.0, 0)[:2]
    assert c0[2] + s0[2] == pytest.approx(1.94)


def test_the_ball_through_a_band_is_found_and_a_larger_one_holds_the_smaller_above_it():
    """Points on the band z in [-2.3, -1.9] of a ball of radius 2.4 at the origin: ``_ball_through`` with the
    true radius recovers the centre; the ball of radius 5 through the same band holds the 2.4 m ball above
    the band (section radius^2 = rho^2 + 2 z h - z^2 grows with the centre's height h) - the claim that
    the largest ball free space accepts holds every smaller plausible one there."""
    rng = np.random.default_rng(0)
    z = rng.uniform(-2.3, -1.9, 400)
    phi = rng.uniform(-1.2, 1.2, 400)
    rr = np.sqrt(2.4 ** 2 - z ** 2)
    pts = np.column_stack([rr * np.cos(phi), rr * np.sin(phi), z])
    c = _ball_through(pts, np.array([0.3, 0.0, 0.5]), 2.4)
    assert np.linalg.norm(c) < 1e-6
    big = _ball_through(pts, np.array([0.0, 0.0, 3.0]), 5.0)
    assert big[2] > 2.0
    inner = rng.uniform(-2.4, 2.4, (40000, 3))
    inner = inner[(np.linalg.norm(inner, axis=1) <= 2.4) & (inner[:, 2] >= -1.9)]
    assert np.all(np.linalg.norm(inner - big, axis=1) <= 5.0 + 1e-6)


def test_hits_up_and_down_an_obstacle_are_not_a_band():
    """``_band_ball`` takes only a band: hits whose height exceeds BAND_MAX_HEIGHT x their section radius
    (a ball seen whole) give no ball (a large ball through them need not hold the obstacle)."""
    rng = np.random.default_rng(0)
    v = rng.normal(size=(300, 3))
    v = 2.0 * v / np.linalg.norm(v, axis=1, keepdims=True)
    v = v[v[:, 0] < 0]  # the seen half of a 2 m ball: 4 m tall, section radius ~2 m
    assert np.ptp(v[:, 2]) > BAND_MAX_HEIGHT * 2.0
    rays = RaySet.build(np.zeros((1, 3)) + [-50.0, 0.0, 0.0], np.tile([1.0, 0.0, 0.0], (1, 1)), np.array([np.nan]),
                        100.0)
    assert _band_ball(_Constraints(rays, 0.05, 0.15), v, True, 16, 5.0, 1.0, 0.1) is None
