"""The radar's compiled update (``Radar.measure``, with MuJoCo's C functions called from the kernel
or through the bindings) gives the same detections as the plain-float reference
(``Radar.measure_reference``): same obstacles, same order, values to 1e-12 (the same random
draws), range rates too, in worlds with straight-line and waypoint movers, meshes, and obstacles
partly hidden or partly outside the FOV (the fan fallback)."""

import os

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from sensors.devices import mjc  # noqa: E402
from sensors.devices.presets import make_sensor, preset  # noqa: E402
from sensors.frames import SensorPose, rot_z  # noqa: E402
from uavsim.world.assembly import build_world  # noqa: E402
from uavsim.world.obstacles import Obstacle, Shape, Static, Waypoints  # noqa: E402
from uavsim.world.random_obstacles import ALT_M, random_obstacles  # noqa: E402


def _agree(name, world, poses, times, **over):
    n_det = [0, 0]
    for c, compiled in enumerate((True, False)):   # MuJoCo's C functions called by the kernel / the bindings
        n_det[c], n_fan = _agree_one(compiled, name, world, poses, times, **over)
    assert n_det[0] == n_det[1]
    return n_det[0], n_fan


def _agree_one(compiled, name, world, poses, times, **over):
    new = make_sensor(preset(name, **over), np.random.default_rng(5))
    new.compiled_calls = compiled and mjc.available()
    ref = make_sensor(preset(name, **over), np.random.default_rng(5))
    n_det = 0
    for pose in poses:
        for t in times:
            a, b = new.measure(t, pose, world), ref.measure_reference(t, pose, world)
            assert [d.truth_id for d in a] == [d.truth_id for d in b]
            for x, y in zip(a, b):
                np.testing.assert_allclose(x.value, y.value, rtol=0, atol=1e-12)
                assert x.t_s == y.t_s and x.sensor_id == y.sensor_id and x.frame is y.frame
                np.testing.assert_array_equal(x.covariance, y.covariance)
                np.testing.assert_array_equal(x.sensor_position_m, y.sensor_position_m)
                if y.range_rate_mps is None:
                    assert x.range_rate_mps is None
                else:
                    assert abs(x.range_rate_mps - y.range_rate_mps) <= 1e-12
            n_det += len(a)
    assert new.n_fallback == ref.n_fallback
    return n_det, new.n_fallback


def _poses():
    p = np.array([0.76, 0.0, ALT_M])
    return [SensorPose(p, np.eye(3), np.array([15.0, 0.0, 0.0])),
            SensorPose(p + [5.0, 2.0, 1.0], rot_z(0.4), np.array([12.0, 3.0, 0.5]))]


def test_compiled_update_equals_the_reference_with_linear_movers():
    counts = {}
    for n in (10, 50):
        world = build_world(random_obstacles(n, np.random.default_rng(n)), initial_position_m=(0.0, 0.0, ALT_M))
        for name, over in (("usharp_patch", {}), ("usharp_patch", {"noise": False}), ("usharp_360", {}),
                           ("srd_d1", {"max_range_m": 150.0})):
            n_det, n_fan = _agree(name, world, _poses(), np.linspace(0.0, 4.0, 5), **over)
            c = counts.setdefault(name, [0, 0])
            c[0] += n_det
            c[1] += n_fan
    assert all(c[0] > 0 for c in counts.values()), counts
    assert counts["usharp_patch"][1] > 0, counts   # the fan fallback is exercised


def test_compiled_update_equals_the_reference_with_waypoints_and_meshes():
    obs = [Obstacle("w0", Shape.SPHERE, (2.0,), Waypoints(((30.0, -10.0, ALT_M), (40.0, 10.0, ALT_M + 3.0)), 6.0)),
           Obstacle("s0", Shape.SUPERELLIPSOID, (3.0, 2.0, 2.5), Static((50.0, 4.0, ALT_M)), exponents=(2.5, 3.0, 4.0)),
           Obstacle("b0", Shape.BOX, (1.0, 1.0, 6.0), Static((25.0, 0.0, ALT_M))),
           Obstacle("c0", Shape.CYLINDER, (1.0, 10.0), Static((60.0, -20.0, ALT_M)))]
    world = build_world(obs, initial_position_m=(0.0, 0.0, ALT_M))
    n_det, _ = _agree("usharp_patch", world, _poses(), np.linspace(0.0, 3.0, 7))
    assert n_det > 0
    n_det, _ = _agree("srd_d1", world, _poses(), np.linspace(0.0, 3.0, 4), max_range_m=100.0)
    assert n_det > 0


_HEADER = """
MJAPI mjtNum mj_geomDistance(const mjModel* m, mjData* d, int geom1, int geom2, mjtNum distmax,
                             mjtNum fromto[6]);
MJAPI void mj_multiRay(const mjModel* m, mjData* d, const mjtNum pnt[3], const mjtNum* vec,
                       const mjtByte* geomgroup, mjtBool flg_static, int bodyexclude,
                       int* geomid, mjtNum* dist, mjtNum* normal, int nray, mjtNum cutoff);
"""


def test_the_c_calls_are_decided_by_their_self_check_not_the_version():
    """On whatever MuJoCo is installed: the fast path is on exactly when its self-check passes, and
    when it is on, a probe through the C functions equals the bindings."""
    reason = mjc._check()
    assert mjc.available() == (reason is None) or mjc.FAST.state == "off: turned off by UAVSIM_NO_FASTPATH"
    if mjc.available():
        assert mjc._self_check()
    else:
        assert mjc.FAST.state.startswith("off: ")


def test_the_header_check_reads_the_declared_signatures(tmp_path, monkeypatch):
    for name, want in mjc.SIGNATURES.items():
        assert mjc.declared_signature(_HEADER, name) == want
    assert mjc.declared_signature(_HEADER, "mj_ray") is None
    changed = _HEADER.replace("int nray, mjtNum cutoff", "int nray, mjtNum cutoff, int flags")
    assert mjc.declared_signature(changed, "mj_multiRay") != mjc.SIGNATURES["mj_multiRay"]
    header = tmp_path / "mujoco.h"
    header.write_text(changed)
    monkeypatch.setattr(mjc, "header_path", lambda: str(header))
    reason = mjc._check()
    assert reason is not None and "mj_multiRay" in reason and "declares" in reason
    monkeypatch.setattr(mjc, "header_path", lambda: str(tmp_path / "missing.h"))
    assert "cannot be confirmed" in mjc._check()


def test_compiled_update_restores_the_movers_and_the_probe():
    world = build_world(random_obstacles(50, np.random.default_rng(1)), initial_position_m=(0.0, 0.0, ALT_M))
    d = world.data
    before = d.geom_xpos.copy(), d.xipos.copy()
    for compiled in (True, False):
        radar = make_sensor(preset("usharp_patch"), np.random.default_rng(0))
        radar.compiled_calls = compiled
        for t in (0.0, 1.3, 2.6):
            for pose in _poses():
                radar.measure(t, pose, world)
    np.testing.assert_array_equal(d.geom_xpos, before[0])
    np.testing.assert_array_equal(d.xipos, before[1])
    assert not world.raycaster._held


def test_a_copied_radar_with_a_copied_world_rebuilds_its_caches():
    import copy
    world = build_world(random_obstacles(10, np.random.default_rng(2)), initial_position_m=(0.0, 0.0, ALT_M))
    radar = make_sensor(preset("usharp_patch"), np.random.default_rng(0))
    pose = _poses()[0]
    radar.measure(1.0, pose, world)
    r2 = copy.deepcopy(radar)
    assert r2._fused is None and r2._bufs is None
    a, b = radar.measure(1.5, pose, world), r2.measure(1.5, pose, world)
    assert [d.truth_id for d in a] == [d.truth_id for d in b]
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.value, y.value)


def test_packed_update_call_is_the_26_argument_call_bit_for_bit():
    """``Radar.measure`` calls ``update_packed`` (one address vector) where it can: the same detections, values
    and draws to the last bit as the 26-argument ``update`` call, with straight-line movers held and released."""
    if not mjc.available():
        return
    world = build_world(random_obstacles(30, np.random.default_rng(4)), initial_position_m=(0.0, 0.0, ALT_M))
    radars = [make_sensor(preset("usharp_patch"), np.random.default_rng(9)) for _ in range(2)]
    n_det = 0
    for pose in _poses():
        for t in np.linspace(0.0, 6.0, 13):
            out = []
            for k, radar in enumerate(radars):
                radar.measure(t, pose, world)   # builds the buffers
                if k == 1:
                    radar._pack = None           # the 26-argument call
                out.append(radar.measure(t, pose, world))
            a, b = out
            assert radars[0]._pack is not None
            assert [(d.truth_id, d.value.tobytes()) for d in a] == [(d.truth_id, d.value.tobytes()) for d in b]
            n_det += len(a)
    assert n_det > 10 and radars[0]._pool_i == radars[1]._pool_i
