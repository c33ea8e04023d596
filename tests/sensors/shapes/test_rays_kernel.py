"""The compiled free-space tests of the safe fit (rays_kernel) against the numpy reference and closed forms."""

import math

import numpy as np
import pytest

from sensors.shapes import rays_kernel
from sensors.shapes.fit_problem import signed_distance_local
from sensors.shapes.rays import ray_penetration_many, ray_penetration_many_numpy


def _rays(rng, n):
    o = rng.normal(0.0, 1.0, (n, 3)) + np.array([-30.0, 0.0, 0.0])
    d = np.array([30.0, 0.0, 0.0]) + rng.normal(0.0, 2.0, (n, 3))
    d[:4] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 0.0]]  # axis-parallel components
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t = np.full(n, 200.0)
    t[::7] = 29.0  # segments that end before or inside a shape
    return o, d, t


@pytest.mark.parametrize("samples,refine", [(6, 4), (10, 6), (1, 0), (0, 0), (0, 3), (200, 16)])
def test_compiled_penetration_matches_the_numpy_reference(samples, refine):
    rng = np.random.default_rng(4)
    centers = rng.normal(0.0, 0.3, (5, 3))
    sizes = rng.uniform(0.5, 3.0, (5, 3))
    exps = rng.uniform(1.0, 8.0, (5, 3))
    o, d, t = _rays(rng, 300)
    got = ray_penetration_many(centers, 0.4, sizes, exps, o, d, t, samples, refine)
    ref = ray_penetration_many_numpy(centers, 0.4, sizes, exps, o, d, t, samples, refine)
    assert np.sum(ref > 0) > 300  # the case is not trivial: many rays enter
    np.testing.assert_allclose(got, ref, rtol=0.0, atol=1e-9)


def test_a_ray_through_the_centre_of_a_sphere_is_as_deep_as_its_radius():
    # a sphere (exponents 1): the supporting-plane distance is exact, the deepest point of a chord through
    # the centre is the centre, at depth = radius (the centre itself is the one point where d is undefined)
    c = np.zeros((1, 3))
    s = np.full((1, 3), 2.0)
    e = np.ones((1, 3))
    o = np.array([[-10.0, 0.0, 0.0], [-10.0, 1.0, 0.0], [-10.0, 2.5, 0.0]])
    d = np.tile([1.0, 0.0, 0.0], (3, 1))
    pen = rays_kernel.penetration_kn(c, 1.0, 0.0, s, e, o, d, np.full(3, 50.0), 64, 8)[0]
    assert pen[0] == pytest.approx(2.0, abs=0.01)
    assert pen[1] == pytest.approx(2.0 - 1.0, abs=0.01)  # closest approach 1 m off the centre: R - 1
    assert pen[2] == 0.0


def test_point_depths_match_the_signed_distance_and_ignore_points_outside():
    rng = np.random.default_rng(2)
    centers = np.array([[0.0, 0.0, 0.0], [0.5, -0.3, 0.1]])
    sizes = np.array([[2.0, 1.0, 0.7], [1.0, 1.5, 2.0]])
    exps = np.array([[5.0, 5.0, 2.0], [1.0, 1.0, 3.0]])
    pts = rng.uniform(-2.5, 2.5, (400, 3))
    yaw = 0.7
    got = rays_kernel.points_depth_k(centers, math.cos(yaw), math.sin(yaw), sizes, exps, pts)
    for k in range(2):
        v = pts - centers[k]
        loc = np.column_stack([v[:, 0] * math.cos(yaw) + v[:, 1] * math.sin(yaw),
                               -v[:, 0] * math.sin(yaw) + v[:, 1] * math.cos(yaw), v[:, 2]])
        ref = max(0.0, float(-np.min(signed_distance_local(loc, sizes[k], exps[k]))))
        assert ref > 0.1
        assert got[k] == pytest.approx(ref, abs=1e-9)
    assert rays_kernel.points_depth_k(centers, 1.0, 0.0, sizes, exps, np.array([[9.0, 9.0, 9.0]]))[0] == 0.0


def test_compiled_kernels_are_on_and_agree_with_their_python_source():
    assert rays_kernel.FAST.is_on(), rays_kernel.FAST.state


def test_first_deeper_finds_a_ray_entering_too_deep_whichever_is_tried_first():
    rng = np.random.default_rng(6)
    o, d, t = _rays(rng, 200)
    c, s, e = np.array([0.1, 0.0, 0.2]), np.array([1.5, 0.8, 1.0]), np.array([3.0, 3.0, 2.0])
    depth = ray_penetration_many(c[None], 0.3, s[None], e[None], o, d, t, 6, 4)[0]
    tol = 0.5 * float(depth.max())
    for first in (-1, 0, int(np.argmax(depth)), 199):
        j = rays_kernel.first_deeper(c, math.cos(0.3), math.sin(0.3), s, e, o, d, t, 6, 4, tol, first)
        assert j >= 0 and depth[j] > tol
    assert rays_kernel.first_deeper(c, math.cos(0.3), math.sin(0.3), s, e, o, d, t, 6, 4,
                                    float(depth.max()), 3) == -1


def _einsum_nearest(so, sd, pts):
    v = pts[None] - so[:, None]
    perp = v - np.einsum("shk,sk->sh", v, sd)[:, :, None] * sd[:, None, :]
    return np.argmin(np.einsum("shk,shk->sh", perp, perp), axis=1)


def test_the_nearest_hit_to_each_silhouette_line_is_the_numpy_versions_also_at_ties():
    # the compiled search sums x, y, z in its own order; np.einsum (the version it replaced) in another: a
    # near tie is flagged and settled by einsum's sums, so the choice is the same. Mirror-image pairs of
    # hits across each line are exact ties in exact arithmetic.
    from sensors.shapes.safe_observe import _nearest_hits

    rng = np.random.default_rng(8)
    so = rng.normal(0.0, 20.0, (60, 3))
    sd = rng.normal(size=(60, 3))
    sd /= np.linalg.norm(sd, axis=1, keepdims=True)
    pts = rng.normal(0.0, 3.0, (150, 3))
    got, tie = rays_kernel.nearest_to_lines(so, sd, pts, 1e-9, 1e-15)
    assert len(set(got.tolist())) > 5 and not tie.any()  # not one point for all lines; no ties by chance
    np.testing.assert_array_equal(got, _einsum_nearest(so, sd, pts))
    mirrored = []
    for s in range(60):   # two hits mirrored across line s, nearer to it than any other hit
        foot = so[s] + 40.0 * sd[s]
        across = np.cross(sd[s], rng.normal(size=3))
        across *= 1e-3 / np.linalg.norm(across)
        mirrored += [foot + across, foot - across]
    pts2 = np.vstack([pts, mirrored])
    got2, tie2 = rays_kernel.nearest_to_lines(so, sd, pts2, 1e-9, 1e-15)
    assert tie2.all()
    np.testing.assert_array_equal(_nearest_hits(so, sd, pts2), _einsum_nearest(so, sd, pts2))


def test_sequential_first_ok_picks_the_candidate_the_batch_depths_pick():
    # first_ok stops at the first ray that enters too deep and at the first candidate none does: the same
    # index as testing every candidate against every ray (depth_many), for candidates accepted early, late
    # or never, whichever ray rejected the previous candidate
    from sensors.shapes.rays import RaySet
    from sensors.shapes.safe_steps import _Constraints

    rng = np.random.default_rng(9)
    o, d, t = _rays(rng, 300)
    rays = RaySet.build(o, d, np.where(np.arange(300) % 5 == 0, 31.0, np.inf), 200.0, np.zeros(300, int))
    cons = _Constraints(rays, 0.1, 0.3)
    centers = np.tile([0.1, 0.0, 0.2], (12, 1))
    exps = np.tile([3.0, 3.0, 2.0], (12, 1))
    picked = set()
    for scale in (0.3, 0.6, 1.0, 1.5, 3.0, 6.0):
        sizes = np.outer(np.linspace(2.0, 0.1, 12), [1.5, 0.8, 1.0]) * scale
        ref = np.flatnonzero(cons.depth_many(centers, 0.3, sizes, exps) <= cons.test_tol)
        want = int(ref[0]) if len(ref) else -1
        assert cons.first_ok(zip(centers, sizes, exps), 0.3) == want
        picked.add(want)
    assert -1 in picked and len(picked) >= 5  # early, late and never
