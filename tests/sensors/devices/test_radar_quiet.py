"""The radar's quiet test (``uavsim.flight.body_rays.radar_quiet``, what the compiled physics loop runs
instead of a radar tick that sees nothing) against the Python tick: at random poses inside a physics
step, in worlds with static and straight-line obstacles, it says "quiet" exactly when the radar's own
cull (``radar_kernels.cull`` at the pose ``SensorHook.pose_from_runner`` gives) leaves no candidate,
and then ``tick`` returns no detection and draws no normal."""

import math
import types

import numpy as np
from world_support import make_world

from sensors.devices import radar as radar_module
from sensors.devices import radar_kernels as rk
from sensors.devices.base import SensorHook
from sensors.devices.presets import make_sensor, preset
from uavsim.flight.body_rays import radar_quiet
from uavsim.flight.runner import Runner
from uavsim.info import check_fast_paths
from uavsim.world.random_obstacles import ALT_M, random_obstacles


def _runner_at(qa, qb, t0, t1):
    """A runner-like object whose last physics step went from qa at t0 to qb at t1 (Runner's interpolation)."""
    r = types.SimpleNamespace(_prev_qpos=qa, _qpos_view=qb, _prev_t=t0, time_s=t1, velocity=None)
    r._keep_start = lambda: None
    r.pose_floats_at = lambda t: Runner._interpolate(r, t, "pose_floats_at")
    return r


def _quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _radar_fast_path_on():
    check_fast_paths()
    assert radar_module._FAST.state == "on"   # else the quiet test is never offered (tested below)


def test_quiet_test_is_the_radar_cull_and_a_quiet_tick_sees_nothing():
    _radar_fast_path_on()
    rng = np.random.default_rng(21)
    seen = {0: 0, 1: 0}
    for n_obs, name in ((12, "usharp_patch"), (40, "usharp_360"), (12, "srd_d1")):
        world = make_world(random_obstacles(n_obs, np.random.default_rng(n_obs)), airframe="real", position=(0.0, 0.0, ALT_M))
        radar = make_sensor(preset(name), np.random.default_rng(3))
        hook = SensorHook(radar, world)
        q = hook.quiet_test()
        assert q is not None and q["radar"]() is None   # no buffers yet: the test may not be used
        for trial in range(400):
            t1 = float(rng.uniform(0.005, 8.0))
            t0 = t1 - 0.005
            # poses around the obstacles' region (some facing away), a small rotation within the step
            qa = np.concatenate([[rng.uniform(-150, 200), rng.uniform(-150, 150), ALT_M + rng.uniform(-30, 30)],
                                 _quat(rng)])
            qb = qa.copy()
            qb[:3] += rng.normal(size=3) * 0.1
            qb[3:] += rng.normal(size=4) * 0.01
            qb[3:] /= np.linalg.norm(qb[3:])
            runner = _runner_at(qa, qb, t0, t1)
            t = float(rng.uniform(t0, t1))
            pose = hook.pose_from_runner(t, runner)
            rest = radar._pool[radar._pool_i:].copy()   # the normals not used yet
            dets = hook.tick(t, runner)
            g = q["radar"]()
            assert g is not None   # built on the first update
            obs, par = g
            O, I = obs.copy(), np.zeros((5, max(len(obs), 1)), np.int64)
            nc = rk.cull(t, O, I, par, pose.position_m, pose.rotation, np.zeros(3), np.zeros(3), False,
                         *([np.zeros((0, 3))] * 2 + [np.zeros((2, 0, 3)), np.zeros((3, 0, 3))]))
            rot, rays = np.zeros(9), np.zeros((1, 6))
            quiet = radar_quiet(t, t0, t1, qa, qb, q["mount"].reshape(1, 8), par, obs, rot, rays)
            assert quiet == (1 if nc == 0 else 0), (name, trial)
            np.testing.assert_array_equal(rays[0, :3], pose.position_m)
            np.testing.assert_array_equal(rays[0, 3:], pose.rotation[:, 0])
            if quiet:
                assert dets == []   # and no normal used (the pool may have been topped up behind them)
                np.testing.assert_array_equal(radar._pool[radar._pool_i:radar._pool_i + len(rest)], rest)
            seen[quiet] += 1
        assert radar_quiet(t1 + 1.0, t0, t1, qa, qb, q["mount"].reshape(1, 8), par, obs, rot, rays) == -1
    assert min(seen.values()) > 100, seen   # both outcomes exercised


def test_no_quiet_test_for_a_hook_with_waiting_detections_or_another_sensor():
    _radar_fast_path_on()
    world = make_world(random_obstacles(5, np.random.default_rng(1)), airframe="real", position=(0.0, 0.0, ALT_M))
    radar = make_sensor(preset("usharp_patch", latency_s=0.05), np.random.default_rng(3))
    hook = SensorHook(radar, world)
    q = hook.quiet_test()
    runner = _runner_at(np.array([0.0, 0.0, ALT_M, 1, 0, 0, 0.0]), np.array([0.1, 0.0, ALT_M, 1, 0, 0, 0.0]),
                        0.0, 0.005)
    hook.tick(0.004, runner)   # builds the radar's buffers (its detections wait for the latency)
    assert (q["radar"]() is None) == bool(hook.pending)
    hook.pending.clear()
    assert q["radar"]() is not None
    hook.pending.append(object())   # a detection waiting for its latency: a tick may deliver it
    assert q["radar"]() is None
    laser = SensorHook(make_sensor(preset("lw20c"), np.random.default_rng(3)), world)
    assert laser.quiet_test() is None
    assert math.isfinite(float(q["mount"][7]))
    state = radar_module._FAST.state
    try:   # the compiled update off: the cull is not the update's first step any more
        radar_module._FAST.state = "off: test"
        hook.pending.clear()
        assert q["radar"]() is None
    finally:
        radar_module._FAST.state = state
    assert q["radar"]() is not None


def test_compiled_sensor_pose_is_the_plain_float_pose_bit_for_bit():
    """``SensorHook.pose_from_runner`` through ``body_rays.sensor_pose`` (runners with ``step_endpoints``)
    equals its plain-float path (``pose_floats_at`` composed with the mount) to the last bit, for mounts
    turned every way and orientations that take either interpolation branch (slerp or the linear one);
    outside the step both raise."""
    import pytest

    from sensors.devices.mount import Mount

    rng = np.random.default_rng(8)
    world = make_world([], airframe="real", position=(0.0, 0.0, ALT_M))
    hooks = [SensorHook(make_sensor(preset("usharp_patch", mount=Mount(site="radar_nose", azimuth_deg=az,
                                                                        elevation_deg=el)),
                                    np.random.default_rng(1)), world)
             for az, el in ((0.0, 0.0), (69.2, -10.0), (-150.0, 35.0))]
    for trial in range(600):
        t1 = float(rng.uniform(0.005, 50.0))
        t0 = t1 - 0.005
        qa = np.concatenate([rng.uniform(-500, 500, 3), _quat(rng)])
        qb = qa.copy()
        qb[:3] += rng.normal(size=3)
        qb[3:] = _quat(rng) if trial % 3 == 0 else qa[3:] + rng.normal(size=4) * 0.01   # far apart: slerp
        qb[3:] /= np.linalg.norm(qb[3:])
        runner = _runner_at(qa, qb, t0, t1)
        runner.step_endpoints = lambda ends=(t0, t1, qa, qb): ends
        t = float(rng.uniform(t0, t1)) if trial % 7 else (t0, t1)[trial % 2]
        for h in hooks:
            a, b = h.pose_from_runner(t, runner), h._pose_from_floats_at(t, runner)
            assert a.position_m.tobytes() == b.position_m.tobytes()
            assert a.rotation.tobytes() == b.rotation.tobytes()
            assert a.velocity_mps.tobytes() == b.velocity_mps.tobytes()
    with pytest.raises(ValueError, match="must lie within the last physics step"):
        hooks[0].pose_from_runner(t1 + 0.01, runner)
