"""The radar's fast paths give the same answers as the plain ones: the list/buffer ray casts of
RayCaster against ``fan``/``ray``/``nearest_points``, and the radar's batched line-of-sight update
against the per-obstacle definition (nearest point, then one ray to it) in a cluttered world with
movers."""

import os

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from sensors.devices.presets import make_sensor, preset  # noqa: E402
from sensors.frames import SensorPose, direction_from_angles, rot_z  # noqa: E402
from uavsim.world.assembly import build_world  # noqa: E402
from uavsim.world.random_obstacles import ALT_M, random_obstacles  # noqa: E402


def _world(n, seed):
    return build_world(random_obstacles(n, np.random.default_rng(seed)), initial_position_m=(0.0, 0.0, ALT_M))


def test_list_and_buffer_casts_equal_the_plain_ones():
    for n in (10, 50):   # 2 movers (shifted single rays) and 10 (placed)
        w = _world(n, 3)
        rc = w.raycaster
        rng = np.random.default_rng(4)
        o = np.array([0.5, 0.0, ALT_M])
        for t in (0.0, 1.3):
            dirs = direction_from_angles(rng.uniform(-0.5, 0.5, 200), rng.uniform(-0.25, 0.25, 200))
            d_ref, g_ref = rc.fan(o, dirs, t)
            d_l, g_l = rc.fan_list(o, dirs.reshape(-1).tolist(), t)
            assert g_l == g_ref.tolist() and np.allclose(d_l, d_ref, atol=1e-9, rtol=0.0)
            single = [rc.ray(o, u, t, unit=True) for u in dirs]
            assert [g for _, g in single] == g_l
            assert np.allclose([d for d, _ in single], d_l, atol=1e-9, rtol=0.0)
            rc.direction_buffer(len(dirs))[:] = dirs
            d_b, g_b = rc.fan_buffer(o, len(dirs), t, 120.0)
            hit = (g_b >= 0) & (d_b <= 120.0)
            assert np.array_equal(np.where(hit, g_b, -1), np.where(np.isfinite(rc.fan(o, dirs, t, 120.0)[0]),
                                                                   g_ref, -1))
            gids = w.obstacle_geom_ids.tolist()
            dn, pn = rc.nearest_points(o, gids, t, 300.0)
            dl, pl = rc.nearest_points_list(o, gids, t, 300.0)
            assert np.array_equal(dn, dl) and np.array_equal(pn, np.array(pl))


def test_radar_update_equals_the_per_obstacle_definition():
    """Noise off, 50 random obstacles (10 moving): every detection whose nearest point is in view
    and unblocked equals (to 1e-9 m) the nearest point reached by its own ray; the rest came from
    the fan (counted in n_fallback), and no obstacle with a clear nearest point is missed."""
    w = _world(50, 5)
    rc = w.raycaster
    radar = make_sensor(preset("usharp_patch", noise=False))
    cfg = radar.config
    for k, t in enumerate((0.0, 0.7, 1.9)):
        pose = SensorPose(np.array([0.5 + 4 * k, 2.0 * k, ALT_M]), rot_z(0.15 * k - 0.1))
        radar.n_fallback = 0
        dets = {d.truth_id: d for d in radar.measure(t, pose, w)}
        idx, _, _ = radar.candidates(t, pose, w)
        clear = {}
        for i in idx.tolist():
            dist, q = rc.nearest_point(pose.position_m, int(w.obstacle_geom_ids[i]), t, cfg.max_range_m + 1.0)
            if not cfg.min_range_m <= dist <= cfg.max_range_m:
                continue
            u = (q - pose.position_m) / dist
            lx, ly, lz = pose.rotation.T @ u
            if abs(np.arctan2(ly, lx)) > radar._half_h or abs(np.arcsin(lz)) > radar._half_v:
                continue
            hd, hg = rc.ray(pose.position_m, u, t, unit=True)
            if hg == w.obstacle_geom_ids[i] and abs(hd - dist) <= 1e-6 + 1e-6 * dist:
                clear[i] = (hd, np.arctan2(ly, lx), np.arctan2(lz, np.hypot(lx, ly)))
        assert len(clear) >= 5
        for i, rae in clear.items():
            assert i in dets and np.allclose(dets[i].value, rae, atol=1e-9, rtol=0.0)
        assert radar.n_fallback == len(set(dets) - set(clear))
