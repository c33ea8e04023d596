"""Superellipsoid of thesis eq. 4.40: validation, volume, distance bound, mesh."""

import math

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from uavsim.world.superellipsoid import Superellipsoid, superellipsoid_volume


def _dense_surface_world(s: Superellipsoid, n: int = 60000, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    nn = rng.normal(size=(n, 3))
    nn /= np.linalg.norm(nn, axis=1, keepdims=True)
    # add the face centres / edge points that a random sample of the sphere under-weights
    axes = np.vstack([np.eye(3), -np.eye(3)])
    return s.to_world(s.surface_points_local(np.vstack([nn, axes])))


@pytest.mark.parametrize("field, kwargs", [
    ("a_m", dict(a_m=0.0)), ("b_m", dict(b_m=-1.0)), ("c_m", dict(c_m=float("nan"))),
    ("p", dict(p=0.5)), ("q", dict(q=0.99)), ("r", dict(r=float("inf"))),
    ("center_m", dict(center_m=(0.0, 1.0))), ("velocity_mps", dict(velocity_mps=(0, 0, np.nan))),
    ("yaw_rad", dict(yaw_rad=float("nan"))),
])
def test_bad_parameters_raise_naming_the_field(field, kwargs):
    base = dict(a_m=1.0, b_m=2.0, c_m=3.0, p=1.0, q=1.0, r=1.0)
    base.update(kwargs)
    with pytest.raises(ValueError, match=f"Superellipsoid.{field} ="):
        Superellipsoid(**base)


def test_gamma_is_eq_4_40_in_the_yawed_frame():
    s = Superellipsoid(2.0, 1.0, 0.5, 1.5, 2.0, 3.0, center_m=(10, -5, 2), yaw_rad=math.pi / 2)
    # the obstacle's x axis points north (+y): world (10, -5 + 1, 2) is local x' = 1
    pt = np.array([10.0, -4.0, 2.0])
    assert s.gamma(pt) == pytest.approx((1 / 2) ** 3)
    pt = np.array([11.0, -5.0, 2.25])  # local y' = -1, z' = 0.25
    assert s.gamma(pt) == pytest.approx(1.0 + 0.5 ** 6)
    assert s.contains(np.array([[10, -5, 2], [13, -5, 2]])).tolist() == [True, False]
    # on the surface along each axis
    for loc in ([2, 0, 0], [0, -1, 0], [0, 0, 0.5]):
        assert s.gamma(s.to_world(np.array(loc, float))) == pytest.approx(1.0)


@pytest.mark.parametrize("args", [(1, 1, 1, 1, 1, 1), (2, 1, 0.5, 4, 4, 4), (1.5, 1.5, 4, 1, 1, 12),
                                  (1, 2, 3, 1.3, 2.2, 5.0)])
def test_volume_matches_monte_carlo_and_limits(args):
    s = Superellipsoid(*args, center_m=(3, 4, 5), yaw_rad=0.3)
    rng = np.random.default_rng(1)
    n = 400_000
    box = 8 * s.a_m * s.b_m * s.c_m
    loc = rng.uniform(-1, 1, (n, 3)) * s.sizes_m
    frac = np.mean(s.contains(s.to_world(loc)))
    se = box * math.sqrt(frac * (1 - frac) / n)
    assert abs(box * frac - s.volume_m3) < 4 * se
    assert superellipsoid_volume(1, 1, 1, 1, 1, 1) == pytest.approx(4 * math.pi / 3, rel=1e-12)
    assert superellipsoid_volume(1, 2, 3, 1e6, 1e6, 1e6) == pytest.approx(48.0, rel=1e-5)
    # p = q = 1, r -> inf: cylinder of radius 1, height 2
    assert superellipsoid_volume(1, 1, 1, 1, 1, 1e7) == pytest.approx(2 * math.pi, rel=1e-6)


@pytest.mark.parametrize("args", [(1, 1, 1, 1, 1, 1), (1, 1, 1, 4, 4, 4), (2, 3, 1, 1, 1, 20),
                                  (1, 2, 3, 1.5, 2, 3), (3, 1, 1, 1, 1, 1)])
def test_bounding_radius_is_the_farthest_surface_point(args):
    s = Superellipsoid(*args)
    far = np.max(np.linalg.norm(_dense_surface_world(s, 200_000), axis=1))
    assert far <= s.bounding_radius_m + 1e-12
    assert s.bounding_radius_m <= far * (1 + 1e-4)
    if args[3] == 4:
        assert s.bounding_radius_m == pytest.approx(3 ** 0.375)  # corner: 3 u^8 = 1, r^2 = 3 u^2


shapes = st.builds(
    Superellipsoid,
    a_m=st.floats(0.3, 5.0), b_m=st.floats(0.3, 5.0), c_m=st.floats(0.3, 5.0),
    p=st.floats(1.0, 8.0), q=st.floats(1.0, 8.0), r=st.floats(1.0, 20.0),
    center_m=st.tuples(*[st.floats(-50, 50)] * 3), yaw_rad=st.floats(-4, 4),
)


@settings(max_examples=40, deadline=None)
@given(s=shapes, seed=st.integers(0, 2**31 - 1), scale=st.sampled_from([0.01, 0.3, 2.0, 30.0]))
def test_distance_bound_never_exceeds_true_distance(s, seed, scale):
    surf = _dense_surface_world(s, 40_000, seed=seed % 1000)
    rng = np.random.default_rng(seed)
    # points at a random offset outward from random surface points, and points anywhere
    base = surf[rng.integers(0, len(surf), 200)]
    dirs = rng.normal(size=(200, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    pts = base + dirs * rng.uniform(0, scale * s.bounding_radius_m, (200, 1))
    bound = s.surface_distance_lower_bound(pts)
    sampled, _ = cKDTree(surf).query(pts)  # >= the true distance (a subset of the surface)
    outside = ~s.contains(pts)
    assert np.all(bound >= 0.0)
    assert np.all(bound[~outside] == 0.0)
    assert np.all(bound[outside] <= sampled[outside] + 1e-9)


def test_distance_bound_is_tight_near_faces_and_far_away():
    s = Superellipsoid(4.0, 2.0, 1.0, 4, 4, 4, center_m=(0, 0, 0), yaw_rad=0.0)
    pts = np.array([[4.5, 0, 0], [0, 2.3, 0.1], [0, 0, 1.05], [400, 0, 0]])
    true = np.array([0.5, 0.3, 0.05, 396.0])
    assert np.allclose(s.surface_distance_lower_bound(pts), true, rtol=1e-3, atol=1e-6)


def test_at_time_moves_the_centre_by_the_velocity():
    s = Superellipsoid(1, 1, 1, 1, 1, 1, center_m=(1, 2, 3), velocity_mps=(2, -1, 0.5))
    m = s.at_time(4.0)
    assert m.center_m == (9.0, -2.0, 5.0) and m.velocity_mps == s.velocity_mps
    assert m.gamma(np.array([9.0, -2.0, 5.0])) == 0.0


@pytest.mark.parametrize("args, tol", [((1, 1, 1, 1, 1, 1), 0.01), ((5, 3, 2, 4, 4, 4), 0.02),
                                       ((2, 2, 6, 1, 1, 20), 0.03)])
def test_mesh_is_watertight_and_within_the_stated_error(args, tol):
    s = Superellipsoid(*args, center_m=(10, 20, 5), yaw_rad=0.4)
    m = s.mesh(max_chord_error_m=tol)
    assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    assert m.metadata["chord_error_m"] <= tol
    # all vertices on the surface
    assert np.allclose(s.gamma(m.vertices), 1.0, atol=1e-9)
    # measured mesh-to-surface gap on an independent dense sample of the mesh
    pts, _ = trimesh.sample.sample_surface(m, 100_000, seed=3)
    gap = s.chord_gap_local(s.to_local(pts))
    assert gap.max() <= tol
    # the enclosed volume is inside the true one and close to it
    assert s.volume_m3 * 0.95 < m.volume <= s.volume_m3


def test_mesh_rejects_a_bad_tolerance():
    with pytest.raises(ValueError, match="max_chord_error_m"):
        Superellipsoid(1, 1, 1, 1, 1, 1).mesh(max_chord_error_m=0.0)


def test_bounding_radius_of_exponents_just_above_one_has_no_overflow():
    """e / (e - 1) is ~1e9 for e = 1 + 1e-9 (the fitter's round-section bound): computed in log space."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        near = Superellipsoid(2.0, 2.0, 5.0, 1.0 + 1e-9, 1.0 + 1e-9, 10.0).bounding_radius_m
        tiny_r = Superellipsoid(3.0, 1.0, 0.5, 4.0, 4.0, 1.0 + 1e-12).bounding_radius_m
    exact = Superellipsoid(2.0, 2.0, 5.0, 1.0, 1.0, 10.0).bounding_radius_m
    assert near == pytest.approx(exact, rel=1e-6)
    assert 3.0 <= tiny_r <= math.sqrt(9.0 + 1.0 + 0.25)


def test_default_mesh_of_a_flat_shape_succeeds_and_states_its_error():
    """Default tolerance: 1 % of the smallest semi-axis, at least 0.2 % of the bounding radius, best effort."""
    flat = Superellipsoid(500.0, 300.0, 0.05, 4.0, 4.0, 4.0, center_m=(1.0, 2.0, 3.0))
    m = flat.mesh()
    assert m.is_watertight
    err = m.metadata["chord_error_m"]
    req = m.metadata["chord_error_requested_m"]
    assert req == pytest.approx(0.002 * flat.bounding_radius_m)
    assert 0.0 < err  # the stated (estimated) error of the returned mesh
    pts, _ = trimesh.sample.sample_surface(m, 20_000, seed=1)
    assert np.max(flat.chord_gap_local(flat.to_local(pts))) <= max(err, 0.8 * req) * 1.25
    # a shape that cannot reach even that within the cap still gets its finest mesh, with the error stated
    coarse = Superellipsoid(500.0, 300.0, 0.05, 10.0, 10.0, 10.0).mesh(max_subdivisions=2)
    assert coarse.metadata["subdivisions"] == 2 and coarse.metadata["chord_error_m"] > 0
    with pytest.raises(ValueError, match="not reached"):
        flat.mesh(max_chord_error_m=1e-4, max_subdivisions=3)  # an explicit request still raises
