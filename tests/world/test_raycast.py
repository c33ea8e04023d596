"""Ray casts: exact distances to primitives, mesh superellipsoids within the chord error,
the own airframe never seen, movers seen where they are at the ray's own time."""

import math

import numpy as np
import pytest
from world_support import make_world

from uavsim.world.obstacles import Linear, Obstacle, Shape, Static


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def box_hit(o, d, c, half, yaw):
    """Slab-method oracle for a yawed box."""
    c_, s_ = math.cos(yaw), math.sin(yaw)
    R = np.array([[c_, -s_, 0], [s_, c_, 0], [0, 0, 1]])
    ol, dl = R.T @ (o - c), R.T @ d
    with np.errstate(divide="ignore"):
        t0, t1 = (-half - ol) / dl, (half - ol) / dl
    return float(np.max(np.minimum(t0, t1)))


def sphere_hit(o, d, c, r):
    oc = o - c
    b = oc @ d
    return float(-b - math.sqrt(b * b - (oc @ oc - r * r)))


@pytest.fixture(scope="module")
def world():
    obs = [Obstacle("box", Shape.BOX, (1.0, 2.0, 3.0), Static((20.0, 0.0, 50.0)), yaw_rad=0.3),
           Obstacle("ball", Shape.SPHERE, (1.5,), Static((0.0, 25.0, 50.0))),
           Obstacle("pole", Shape.CYLINDER, (0.7, 4.0), Static((-15.0, -10.0, 50.0))),
           Obstacle("egg", Shape.ELLIPSOID, (1.0, 2.0, 1.5), Static((0.0, -30.0, 50.0))),
           Obstacle("blob", Shape.SUPERELLIPSOID, (2.0, 1.5, 2.5), Static((-30.0, 10.0, 50.0)),
                    exponents=(2.0, 3.0, 4.0), yaw_rad=0.4, max_chord_error_m=0.01),
           Obstacle("bird", Shape.SPHERE, (0.5,), Linear((30.0, 30.0, 50.0), (-2.0, 0.0, 0.0)))]
    return make_world(obs)


def test_box_faces_exact(world):
    rc = world.raycaster
    o = np.array([0.0, 0.3, 50.5])
    for d in ([1, 0, 0], [1, 0.05, 0.02], [1, -0.08, -0.05]):
        d = _unit(d)
        dist, gid = rc.ray(o, d, 0.0)
        assert gid == world.obstacle_geom_ids[0]
        assert abs(dist - box_hit(o, d, np.array([20.0, 0, 50]), np.array([1.0, 2, 3]), 0.3)) < 1e-9
    # top face from above
    o2 = np.array([20.2, 0.1, 60.0])
    dist, _ = rc.ray(o2, [0, 0, -1], 0.0)
    assert abs(dist - 7.0) < 1e-9


def test_sphere_cylinder_ellipsoid_exact(world):
    rc = world.raycaster
    o = np.array([0.0, 0.0, 50.0])
    for d in ([0, 1, 0], [0.03, 1, 0.02]):
        d = _unit(d)
        dist, gid = rc.ray(o, d, 0.0)
        assert gid == world.obstacle_geom_ids[1]
        assert abs(dist - sphere_hit(o, d, np.array([0.0, 25.0, 50.0]), 1.5)) < 1e-9
    # cylinder side: horizontal ray through the axis, and the cap from above
    o = np.array([-15.0, 0.0, 51.0])
    dist, _ = rc.ray(o, [0, -1, 0], 0.0)
    assert abs(dist - (10.0 - 0.7)) < 1e-9
    dist, _ = rc.ray(np.array([-15.2, -10.1, 70.0]), [0, 0, -1], 0.0)
    assert abs(dist - (70.0 - 54.0)) < 1e-9
    # ellipsoid along its y semi-axis
    dist, gid = rc.ray(np.array([0.0, 0.0, 50.0]), [0, -1, 0], 0.0)
    assert gid == world.obstacle_geom_ids[3] and abs(dist - 28.0) < 1e-9


def test_superellipsoid_mesh_within_chord_error(world):
    rc = world.raycaster
    o_idx = 4
    se = world.obstacles[o_idx].superellipsoid(0.0)
    err = world.chord_error_m[o_idx]
    assert 0 < err <= 0.01
    rng = np.random.default_rng(0)
    origin = np.array([-30.0, 10.0, 50.0])
    worst = 0.0
    for _ in range(100):
        target = origin + rng.uniform(-1, 1, 3) * [1.5, 1.0, 2.0]
        src = target + _unit(rng.normal(size=3)) * 12.0
        d = _unit(target - src)
        dist, gid = rc.ray(src, d, 0.0)
        assert gid == world.obstacle_geom_ids[o_idx]
        lo, hi = 0.0, 12.0   # bisection on gamma = 1 along the ray: the exact surface
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if se.gamma(src + mid * d)[()] > 1 else (lo, mid)
        # the mesh lies inside the convex solid, within err of the surface (Hausdorff):
        # along a ray meeting the surface at incidence theta that is at most err / cos(theta)
        exact = lo
        p = src + exact * d
        h = 1e-6
        grad = np.array([(se.gamma(p + h * e)[()] - se.gamma(p - h * e)[()]) / (2 * h) for e in np.eye(3)])
        cos_inc = abs(grad @ d) / np.linalg.norm(grad)
        assert -1e-9 <= dist - exact <= err / cos_inc + 1e-9
        worst = max(worst, (dist - exact) * cos_inc / err)
    assert worst <= 1.0


def test_own_airframe_never_seen(world):
    rc = world.raycaster
    p, _ = world.aircraft_pose()
    # from behind the aircraft, straight through the fuselage: the ray hits the box, not the airframe
    dist, gid = rc.ray(p - [5.0, 0.3, -0.5], [1, 0, 0], 0.0)
    assert world.geom_obstacle[gid] == 0
    d, g = rc.fan(p - [5.0, 0.0, 0.0], np.array([[1.0, 0, 0], [0, 0, -1.0]]), 0.0)
    assert set(g.tolist()) <= set(world.obstacle_geom_ids.tolist()) | {world.model.geom("ground").id}


def test_mover_seen_where_it_is_at_the_ray_time(world):
    rc = world.raycaster
    bird = world.obstacles[5]
    o = np.array([0.0, 0.0, 50.0])
    for t in (0.0, 3.0, 7.5):
        c = bird.position_at(t)
        d = _unit(c - o)
        dist, gid = rc.ray(o, d, t)
        assert gid == world.obstacle_geom_ids[5] and abs(dist - (np.linalg.norm(c - o) - 0.5)) < 1e-9
    # per-ray times in one call: each ray aimed at the bird's position at its own time
    times = np.array([0.0, 2.0, 4.0, 6.0])
    C = bird.position_at(times)
    D = (C - o) / np.linalg.norm(C - o, axis=1, keepdims=True)
    dist, gid = rc.rays(np.tile(o, (4, 1)), D, times)
    assert np.all(gid == world.obstacle_geom_ids[5])
    assert np.allclose(dist, np.linalg.norm(C - o, axis=1) - 0.5, atol=1e-9)
    # the same through mj_multiRay (which also culls by the body's bounding sphere)
    for t, dvec in zip(times, D):
        fd, fg = rc.fan(o, dvec[None], t)
        assert fg[0] == world.obstacle_geom_ids[5]
        assert abs(fd[0] - (np.linalg.norm(bird.position_at(t) - o) - 0.5)) < 1e-9
    # aimed at where it was at t=0 but cast at t=6: it has moved away (12 m)
    d, g = rc.rays(o[None], D[:1], np.array([6.0]))
    assert g[0] != world.obstacle_geom_ids[5]
    # the physics data is left as it was
    before = world.data.geom_xpos.copy()
    with rc.at_time(5.0):
        rc.fan(o, D, 5.0)
    assert np.array_equal(before, world.data.geom_xpos)


def test_fan_matches_single_rays(world):
    rc = world.raycaster
    o = np.array([0.0, 0.0, 50.0])
    rng = np.random.default_rng(1)
    D = rng.normal(size=(50, 3))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    d1, g1 = rc.fan(o, D, 2.0)
    d2, g2 = rc.rays(np.tile(o, (50, 1)), D, np.full(50, 2.0))
    assert np.array_equal(g1, g2) and np.allclose(d1, d2, atol=1e-12, equal_nan=True)
    d3, _ = rc.fan(o, D, 2.0, cutoff_m=20.0)
    assert np.all((d3 <= 20.0) | np.isinf(d3))


@pytest.mark.parametrize("n_movers", [3, 12])
def test_shifted_single_rays_agree_with_placed_movers(n_movers):
    """rc.ray (static cast + shifted per-mover tests, no MjData writes) equals rc.rays
    (movers written into the data at the ray's time) for primitive and mesh movers."""
    rng = np.random.default_rng(n_movers)
    shapes = [(Shape.SPHERE, (1.0,)), (Shape.BOX, (1.0, 0.5, 0.7)), (Shape.CYLINDER, (0.6, 1.5)),
              (Shape.ELLIPSOID, (1.2, 0.6, 0.8))]
    obs = [Obstacle("wall", Shape.BOX, (1.0, 30.0, 10.0), Static((40.0, 0.0, 50.0)))]
    for i in range(n_movers):
        shape, size = shapes[i % 4]
        obs.append(Obstacle(f"m{i}", shape, size, Linear(tuple(rng.uniform([8, -8, 46], [30, 8, 54])),
                                                         tuple(rng.uniform(-3, 3, 3))), yaw_rad=float(i)))
    obs.append(Obstacle("mesh", Shape.SUPERELLIPSOID, (1.0, 1.5, 1.0), Linear((20.0, 0.0, 50.0), (0.0, 1.0, 0.0)),
                        exponents=(2.0, 2.0, 2.0), max_chord_error_m=0.05))
    w = make_world(obs)
    rc = w.raycaster
    o = np.array([0.0, 0.0, 50.0])
    n = 300
    D = np.column_stack([np.ones(n), rng.uniform(-0.4, 0.4, n), rng.uniform(-0.15, 0.15, n)])
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    T = rng.uniform(0.0, 3.0, n)
    d_placed, g_placed = rc.rays(np.tile(o, (n, 1)), D, T)
    before = w.data.geom_xpos.copy()
    for k in range(n):
        dist, gid = rc.ray(o, D[k], T[k], unit=True)
        assert gid == g_placed[k] and abs(dist - d_placed[k]) < 1e-9
    assert np.array_equal(before, w.data.geom_xpos)
    assert len(set(g_placed.tolist())) > 3  # the rays did meet several movers
    # nearest points of movers at a time, without and with the movers placed
    gids = w.obstacle_geom_ids[1:]
    d1, p1 = rc.nearest_points(o, gids, 1.7, 100.0)
    with rc.at_time(1.7):
        d2, p2 = rc.nearest_points(o, gids, 1.7, 100.0)
    assert np.allclose(d1, d2, atol=1e-9) and np.allclose(p1, p2, atol=1e-9)
