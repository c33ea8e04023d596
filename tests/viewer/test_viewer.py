"""uavsim.viewer without a browser: geometry, attitude, ellipsoids, recordings, HTML export, server."""

from __future__ import annotations

import math
import re
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from uavsim.viewer import overlays
from uavsim.viewer.drawing import CameraMode, Frustum, Zone
from uavsim.viewer.record import (
    Recorder,
    Recording,
    attitude_to_quat_wxyz,
    load_recording,
    recording_from_trajectory_csv,
)
from uavsim.viewer.replay import ReplayOptions, scene_html
from uavsim.viewer.scene import model_scene, pose_matrix, quat_wxyz_to_matrix

SCENE_XML = """
<mujoco>
  <asset>
    <material name="mat_green" rgba="0 1 0 1"/>
    <mesh name="tet" vertex="0 0 0  1 0 0  0 1 0  0 0 1"/>
  </asset>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1" rgba="0.3 0.4 0.3 1"/>
    <geom name="tower" type="box" pos="10 0 5" size="1 2 5" rgba="0.5 0.5 0.5 1" material="mat_green"/>
    <body name="plane" pos="0 0 50">
      <freejoint/>
      <geom name="fuselage" type="capsule" fromto="-0.6 0 0 0.6 0 0" size="0.1" rgba="0.1 0.3 0.9 1"/>
      <geom name="wing" type="box" size="0.2 1.5 0.02" rgba="0.1 0.3 0.9 1"/>
      <geom name="prop" type="cylinder" pos="0.65 0 0" size="0.2 0.01" euler="0 90 0" rgba="0 0 0 1"/>
      <geom name="canopy" type="ellipsoid" size="0.2 0.05 0.05" material="mat_green"/>
      <geom name="hull_collision" type="capsule" fromto="-0.6 0 0 0.6 0 0" size="0.1" group="3"/>
      <geom name="hidden" type="sphere" size="0.1" rgba="1 1 1 0"/>
    </body>
    <body name="intruder" mocap="true" pos="60 0 50">
      <geom name="intruder_hull" type="sphere" size="3" rgba="0.9 0.1 0.1 1"/>
      <body name="intruder_tail" pos="-3 0 0"><geom name="tail_mesh" type="mesh" mesh="tet" rgba="0.9 0.1 0.1 1"/></body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_string(SCENE_XML)


def test_quaternion_matrix_matches_mujoco():
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        ref = np.zeros(9)
        mujoco.mju_quat2Mat(ref, q)
        assert np.allclose(quat_wxyz_to_matrix(q), ref.reshape(3, 3), atol=1e-12)
    t = pose_matrix([1.0, 2.0, 3.0], [1.0, 0.0, 0.0, 0.0])
    assert np.allclose(t, [[1, 0, 0, 1], [0, 1, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]])


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_attitude_conventions():
    """Heading clockwise from north, nose-up pitch, right-wing-down roll (README Conventions)."""
    r = quat_wxyz_to_matrix(attitude_to_quat_wxyz(0.0, 0.0, math.radians(90)))
    assert np.allclose(r[:, 0], [1, 0, 0], atol=1e-12)          # heading 90: nose east
    r = quat_wxyz_to_matrix(attitude_to_quat_wxyz(0.0, 0.0, 0.0))
    assert np.allclose(r[:, 0], [0, 1, 0], atol=1e-12)          # heading 0: nose north
    r = quat_wxyz_to_matrix(attitude_to_quat_wxyz(0.0, math.radians(10), 0.0))
    assert r[2, 0] > 0                                          # nose up
    r = quat_wxyz_to_matrix(attitude_to_quat_wxyz(math.radians(30), 0.0, 0.0))
    assert r[2, 1] > 0 and np.isclose(r[2, 1], math.sin(math.radians(30)))  # left wing up
    rng = np.random.default_rng(2)
    for roll, pitch, hdg in rng.uniform(-3, 3, size=(20, 3)):
        ref = _rz(math.pi / 2 - hdg) @ _ry(-pitch) @ _rx(roll)
        assert np.allclose(quat_wxyz_to_matrix(attitude_to_quat_wxyz(roll, pitch, hdg)), ref, atol=1e-12)


def test_covariance_ellipsoid_reproduces_covariance():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(3, 3))
    cov = a @ a.T + 0.1 * np.eye(3)
    t = overlays.ellipsoid_transform([1.0, 2.0, 3.0], cov, n_sigma=3.0)
    m = t[:3, :3]
    # The unit sphere mapped by M is {x: x^T (M M^T)^-1 x <= 1}, so M M^T = 9 P.
    assert np.allclose(m @ m.T, 9.0 * cov, rtol=1e-9)
    assert np.allclose(t[:3, 3], [1, 2, 3])
    _, rot, axes = overlays.covariance_ellipsoid([0, 0, 0], cov, 3.0)
    assert np.isclose(np.linalg.det(rot), 1.0)
    assert np.allclose(np.sort(axes), np.sort(3.0 * np.sqrt(np.linalg.eigvalsh(cov))))
    with pytest.raises(ValueError, match="covariance_ellipsoid.n_sigma"):
        overlays.covariance_ellipsoid([0, 0, 0], cov, 0.0)
    with pytest.raises(ValueError, match="covariance_ellipsoid.cov_m2"):
        overlays.covariance_ellipsoid([0, 0, 0], np.eye(2), 3.0)


def test_frustum_corners_at_range_and_angles():
    s, e = overlays.frustum_segments(60.0, 30.0, 100.0)
    corners = e[:4]
    assert np.allclose(np.linalg.norm(corners, axis=1), 100.0)
    az = np.degrees(np.arctan2(corners[:, 1], corners[:, 0]))
    el = np.degrees(np.arctan2(corners[:, 2], corners[:, 0]))
    assert np.allclose(np.abs(az), 30.0) and np.allclose(np.abs(el), 15.0)
    assert np.allclose(s[:4], 0.0)
    with pytest.raises(ValueError, match="frustum_segments.range_m"):
        overlays.frustum_segments(60.0, 30.0, -1.0)


def test_model_scene_geoms_colours_and_moving_bodies(model):
    scene = model_scene(model)
    names = {g.name for g in scene.geoms}
    assert names == {"ground", "tower", "fuselage", "wing", "prop", "canopy", "intruder_hull", "tail_mesh"}
    by = {g.name: g for g in scene.geoms}
    # material colour only when the geom's rgba is MuJoCo's default
    assert np.allclose(by["canopy"].rgba, [0, 1, 0, 1])
    assert np.allclose(by["tower"].rgba, [0, 1, 0, 1])
    assert np.allclose(by["wing"].rgba, [0.1, 0.3, 0.9, 1])
    ids = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in scene.moving_body_ids}
    assert ids == {"plane", "intruder", "intruder_tail"}
    # capsule drawn along the geom's z axis, which MuJoCo turned onto body x (fromto)
    fus = by["fuselage"]
    verts = fus.geometry.vertices @ fus.pose_in_body[:3, :3].T + fus.pose_in_body[:3, 3]
    assert np.isclose(verts[:, 0].max(), 0.7, atol=1e-3) and np.isclose(verts[:, 1].max(), 0.1, atol=1e-3)
    # mesh: MuJoCo's compiled vertices, placed by geom_pos / geom_quat, give back the tetrahedron
    tet = by["tail_mesh"]
    world = tet.geometry.vertices @ tet.pose_in_body[:3, :3].T + tet.pose_in_body[:3, 3]
    assert np.allclose(np.sort(world, axis=0), np.sort(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0],
                                                                 [0, 0, 1.0]]), axis=0), atol=1e-5)
    with pytest.raises(ValueError, match="model_scene.max_group"):
        model_scene(model, max_group=7)


def _recording(model, n=61, with_tracks=True):
    t = np.linspace(0.0, 6.0, n)
    pos = np.zeros((n, 2, 3))
    pos[:, 0] = np.c_[15.0 * t, np.zeros(n), np.full(n, 50.0)]
    pos[:, 1] = np.c_[60.0 - 2.0 * t, np.zeros(n), np.full(n, 50.0)]
    quat = np.zeros((n, 2, 4))
    quat[:, 0] = attitude_to_quat_wxyz(np.zeros(n), np.zeros(n), np.full(n, math.pi / 2))
    quat[:, 1, 0] = 1.0
    kw = {}
    if with_tracks:
        frames = np.arange(10, n)
        kw = dict(track_frame=frames, track_id=np.full(len(frames), 7), track_pos_m=pos[frames, 1],
                  track_cov_m2=np.repeat(np.diag([4.0, 1.0, 0.25])[None], len(frames), 0))
    return Recording(t, ("plane", "intruder"), pos, quat, planned_path_m=[[0, 0, 50], [200, 0, 50]],
                     meta={"scenario": "unit"}, model_xml=SCENE_XML, **kw)


def test_recording_validation_and_roundtrip(model, tmp_path):
    rec = _recording(model)
    path = rec.save(tmp_path / "run.npz")
    back = load_recording(path)
    assert back.body_names == rec.body_names
    for f in ("t_s", "body_pos_m", "body_quat_wxyz", "track_frame", "track_id", "track_pos_m",
              "track_cov_m2", "planned_path_m"):
        assert np.array_equal(getattr(back, f), getattr(rec, f)), f
    assert back.meta == {"scenario": "unit"} and back.model().ngeom == model.ngeom
    with pytest.raises(ValueError, match="Recording.t_s"):
        Recording([0.0, 0.0], ("a",), np.zeros((2, 1, 3)), np.ones((2, 1, 4)))
    with pytest.raises(ValueError, match="Recording.body_pos_m"):
        Recording([0.0, 1.0], ("a",), np.zeros((2, 2, 3)), np.ones((2, 1, 4)))
    with pytest.raises(ValueError, match="Recording.track_frame"):
        Recording([0.0], ("a",), np.zeros((1, 1, 3)), np.ones((1, 1, 4)), track_frame=[3], track_id=[1],
                  track_pos_m=np.zeros((1, 3)), track_cov_m2=np.eye(3)[None])


def test_recording_from_trajectory_csv(tmp_path):
    cols = ["t_s", "x_m", "y_m", "z_m", "roll_deg", "pitch_deg", "yaw_deg", "airspeed_mps"]
    rows = [[0.01 * i, i, 2 * i, 100, 10, 2, 90] + [15] for i in range(101)]
    p = tmp_path / "trajectory.csv"
    p.write_text(",".join(cols) + "\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n")
    rec = recording_from_trajectory_csv(p, rate_hz=30.0)
    assert rec.t_s[0] == 0.0 and np.isclose(rec.t_s[-1], 1.0)
    assert np.all(np.diff(rec.t_s) >= 1 / 30 - 1e-9)
    r = quat_wxyz_to_matrix(rec.body_quat_wxyz[0, 0])
    assert np.allclose(r, _rz(0.0) @ _ry(-math.radians(2)) @ _rx(math.radians(10)), atol=1e-12)
    with pytest.raises(ValueError, match="missing columns"):
        (tmp_path / "bad.csv").write_text("t_s,x_m\n0,0\n")
        recording_from_trajectory_csv(tmp_path / "bad.csv")


class _Track:
    def __init__(self, tid, x):
        self.track_id = tid
        self.state = np.array([x, 0.0, 50.0, 0.0, 0.0, 0.0])
        self.covariance = np.diag([4.0, 1.0, 0.25, 1.0, 1.0, 1.0])


def test_recorder_samples_at_rate(model):
    data = mujoco.MjData(model)
    rec = Recorder(model, rate_hz=30.0)
    n_stored = 0
    for k in range(1001):                      # 1 s of a 1 kHz loop
        data.qpos[0] = 0.015 * k
        mujoco.mj_kinematics(model, data)
        n_stored += rec(k * 1e-3, data, tracks=[_Track(3, 40.0)])
    assert n_stored == 31                      # t = 0, 1/30, ..., 1 s
    out = rec.recording()
    assert out.body_names == ("plane", "intruder", "intruder_tail")
    assert np.allclose(np.diff(out.t_s), 1 / 30, atol=1.5e-3)
    assert len(out.track_frame) == 31 and np.all(out.track_id == 3)
    with pytest.raises(ValueError, match="Recorder.rate_hz"):
        Recorder(model, rate_hz=0.0)


EXTERNAL = re.compile(r"""(?:src|href)\s*=\s*["'](?!data:|#)|https?://(?!www\.w3\.org/)""", re.I)


def test_export_html_is_self_contained(model, tmp_path):
    rec = _recording(model)
    html = scene_html(model, rec, ReplayOptions(play=False, start_time_s=3.0),
                      zones=[Zone("intruder", 8.0)], frusta=[Frustum("radar", "plane", 60.0, 30.0, 40.0)])
    assert "<script src" not in html
    assert not EXTERNAL.search(html), EXTERNAL.search(html)
    assert "MeshCat.Viewer" in html and "uavsimCmd(" in html and "viewer.animator.seek(3.0)" in html
    for label, _ in overlays.LEGEND.values():
        assert label in html
    with pytest.raises(ValueError, match="ReplayOptions.camera"):
        ReplayOptions(camera="sideways")
    assert ReplayOptions(camera="overview").camera is CameraMode.OVERVIEW


def test_animation_keyframes_decode(model):
    """The animation command holds one clip per moving body and per track, times in seconds."""
    import meshcat
    import umsgpack

    from uavsim.viewer.replay import build_scene
    from uavsim.viewer.static import StaticWindow

    window = StaticWindow()
    vis = meshcat.Visualizer(window=window)
    rec = _recording(model)
    build_scene(vis, model, rec, ReplayOptions())
    cmd = umsgpack.unpackb(window.tree.animation)
    clips = {a["path"]: a["clip"] for a in cmd["animations"]}
    assert set(clips) == {"/meshcat/world/plane", "/meshcat/world/intruder", "/meshcat/tracks/track_7",
                          "/meshcat"}
    plane = {t["name"]: t for t in clips["/meshcat/world/plane"]["tracks"]}
    times = np.frombuffer(plane[".position"]["times"].data, dtype="<f4")
    pos = np.frombuffer(plane[".position"]["values"].data, dtype="<f4").reshape(-1, 3)
    assert clips["/meshcat/world/plane"]["fps"] == 1 and np.allclose(times, rec.t_s, atol=1e-6)
    assert np.allclose(pos, rec.body_pos_m[:, 0], atol=1e-4)
    q = np.frombuffer(plane[".quaternion"]["values"].data, dtype="<f4").reshape(-1, 4)
    assert np.allclose(np.abs(q), np.abs(rec.body_quat_wxyz[:, 0][:, [1, 2, 3, 0]]), atol=1e-6)
    tr = {t["name"]: t for t in clips["/meshcat/tracks/track_7"]["tracks"]}
    vis_keys = tr[".visible"]["values"]
    assert vis_keys[:10] == [False] * 10 and all(vis_keys[10:])
    scale = np.frombuffer(tr[".scale"]["values"].data, dtype="<f4").reshape(-1, 3)
    assert np.allclose(np.sort(scale[20]), [1.5, 3.0, 6.0], atol=1e-5)


def test_live_viewer_draws_at_rate_without_server(model):
    import meshcat

    from uavsim.viewer.live import LiveOptions, LiveViewer
    from uavsim.viewer.static import StaticWindow

    window = StaticWindow()
    viewer = LiveViewer(model, LiveOptions(rate_hz=30.0, realtime=False),
                        vis=meshcat.Visualizer(window=window), zones=[Zone("intruder", 8.0)])
    data = mujoco.MjData(model)
    drawn = 0
    for k in range(501):                       # 0.5 s at 1 kHz
        data.qpos[0] = 0.015 * k
        mujoco.mj_kinematics(model, data)
        tracks = [_Track(1, 40.0)] if k < 250 else []
        drawn += viewer(k * 1e-3, data, tracks=tracks, planned_path_m=[[0, 0, 50], [100, 0, 50]])
    assert drawn == 16                         # t = 0, 1/30, ..., 0.5 s
    node = window.tree["meshcat"]["world"]["plane"]
    t = np.array(umsgpack_unpack(node.transform)["matrix"]).reshape(4, 4).T
    assert np.isclose(t[0, 3], data.xpos[model.body("plane").id][0])
    assert "track_1" not in window.tree["meshcat"]["tracks"]      # deleted once the track is gone
    assert window.tree["meshcat"]["world"]["intruder"]["zone_safety"].object is not None
    assert window.tree["meshcat"]["paths"]["planned"].object is not None


def umsgpack_unpack(b):
    import umsgpack

    return umsgpack.unpackb(b)


def _listening(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp*) listening on ``port``."""
    out = []
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = open(name).read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(":")
            if state == "0A" and int(p, 16) == port:
                out.append(addr)
    return out


def test_server_binds_loopback_only():
    import meshcat
    import meshcat.geometry as mg

    from uavsim.viewer.server import start_server

    server = start_server()
    try:
        zmq_port = int(server.zmq_url.rsplit(":", 1)[1])
        web_port = int(server.web_url.split(":")[2].split("/")[0])
        for port in (zmq_port, web_port):
            addrs = _listening(port)
            assert addrs, f"nothing listens on {port}"
            assert set(addrs) == {"0100007F"}, f"port {port} bound to {addrs}, not 127.0.0.1 only"
        vis = meshcat.Visualizer(zmq_url=server.zmq_url)
        vis["box"].set_object(mg.Box([1, 1, 1]))
        assert "MeshCat.Viewer" in vis.static_html()
    finally:
        server.stop()
    assert server.process.poll() is not None


def test_simulation_path_does_not_import_meshcat():
    mods = ["uavsim.world.assembly", "uavsim.encounter.scenario", "uavsim.flight.trajectory", "uavsim.flight.autopilot", "uavsim.flight.runner",
            "uavsim.cli", "uavsim.encounter.closed_loop", "uavsim.viewer"]
    code = ("import importlib, importlib.util, sys\n"
            f"for m in {mods!r}:\n"
            "    if importlib.util.find_spec(m) is not None:\n"
            "        importlib.import_module(m)\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('meshcat', 'zmq', 'tornado')]\n"
            "assert not bad, bad\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={"MUJOCO_GL": "egl", "PATH": "/usr/bin:/bin"}, cwd=str(_repo_root()))
    assert r.returncode == 0, r.stderr


def _repo_root():
    from pathlib import Path

    return Path(__file__).resolve().parents[2]


def test_cli_exports_recording(model, tmp_path):
    from uavsim.cli import main

    rec = _recording(model).save(tmp_path / "run.npz")
    out = tmp_path / "run.html"
    assert main(["view", str(rec), "--export", str(out), "--no-serve", "--paused", "--start-s", "2"]) == 0
    assert out.stat().st_size > 100_000 and "viewer.animator.seek(2.0)" in out.read_text()
    assert main(["view", str(tmp_path / "missing.npz"), "--no-serve"]) == 2


def test_matrix_to_quaternion_roundtrip_and_meshes():
    from uavsim.viewer.replay import matrix_to_quat_xyzw
    from uavsim.viewer.scene import capsule_mesh, cylinder_mesh

    rng = np.random.default_rng(4)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    r = quat_wxyz_to_matrix(q)
    back = matrix_to_quat_xyzw(r)[:, [3, 0, 1, 2]]
    assert np.allclose(quat_wxyz_to_matrix(back), r, atol=1e-12)
    for diag in ([1, -1, -1], [-1, 1, -1], [-1, -1, 1]):          # 180 deg turns: w = 0
        assert np.allclose(quat_wxyz_to_matrix(matrix_to_quat_xyzw(np.diag(diag))[[3, 0, 1, 2]]),
                           np.diag(diag), atol=1e-12)
    v, f = capsule_mesh(0.5, 1.0)
    # every vertex lies at the radius from the capsule's segment z in [-1, 1]
    z = np.clip(v[:, 2], -1.0, 1.0)
    assert np.allclose(np.hypot(np.hypot(v[:, 0], v[:, 1]), v[:, 2] - z), 0.5, atol=1e-6)
    assert np.isclose(v[:, 2].max(), 1.5) and f.max() < len(v)
    v, f = cylinder_mesh(0.5, 2.0)
    assert np.isclose(np.abs(v[:, 2]).max(), 2.0) and np.isclose(np.hypot(v[:, 0], v[:, 1]).max(), 0.5)
    # outward winding: face normals point away from the axis on the side wall
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    c = tri.mean(axis=1)
    side = np.abs(c[:, 2]) < 1.9
    assert np.all(np.einsum("ij,ij->i", n[side, :2], c[side, :2]) > 0)


def test_cli_demo_export_and_recording_roundtrip(tmp_path):
    """`uavsim view demo` flies the runner, records and exports; the recording replays with its overlays."""
    from uavsim.cli import main as uavsim_main

    html, npz = tmp_path / "demo.html", tmp_path / "demo.npz"
    assert uavsim_main(["view", "demo", "--no-serve", "--duration-s", "2", "--export", str(html),
                        "--record", str(npz)]) == 0
    rec = load_recording(npz)
    assert np.isclose(rec.duration_s, 2.0) and len(rec.t_s) == 61
    assert rec.meta["zones"] and rec.meta["zones"][0]["body"] == "balloon"
    i = rec.body_index("aerosonde4/airframe")
    # flying north at about 15 m/s from (0, -150, 100)
    v = (rec.body_pos_m[-1, i] - rec.body_pos_m[0, i]) / rec.duration_s
    assert 13.0 < v[1] < 17.0 and abs(v[0]) < 0.5
    out = tmp_path / "again.html"
    assert uavsim_main(["view", str(npz), "--no-serve", "--export", str(out)]) == 0
    assert "zone_safety" in "".join(_decoded_paths(out.read_text()))


def _decoded_paths(html: str) -> list[str]:
    import base64

    import umsgpack

    paths = []
    for b64 in re.findall(r'uavsimCmd\("([^"]+)"\)', html):
        cmd = umsgpack.unpackb(base64.b64decode(b64))
        paths.append(cmd.get("path", ""))
    return paths


@pytest.mark.slow
def test_encounter_recording_has_tracks_shapes_and_overlays(tmp_path):
    """The closed-loop head-on encounter seen by the viewer: tracks, fits, zones, the radar FOV."""
    import warnings

    from uavsim.encounter.scenario import load_scenario
    from uavsim.viewer.encounter_view import fly
    from uavsim.viewer.replay import export_html

    scenario = load_scenario(_repo_root() / "uavsim" / "scenarios" / "head_on.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        rec, zones, frusta, viewer = fly(scenario, live=False)
    assert viewer is None
    assert len(rec.t_s) == int(round(scenario.duration_s * 30)) + 1
    assert len(rec.track_frame) > 0 and len(rec.shape_t_s) > 0 and len(rec.shape_offset_frame) > 0
    assert [z.body for z in zones] == [o.name for o in scenario.obstacles]
    assert frusta and frusta[0].range_m > 0
    # track rows belong to the intruder: within 50 m of it (the radar sees nothing else)
    j = rec.body_index(scenario.obstacles[0].name)
    d = np.linalg.norm(rec.body_pos_m[rec.track_frame, j] - rec.track_pos_m, axis=1)
    assert np.median(d) < 50.0
    html = export_html(tmp_path / "enc.html", None, rec, zones=zones, frusta=frusta).read_text()
    paths = "".join(_decoded_paths(html))
    assert "tracks/track_" in html or "track_" in paths
    assert "sensor_radar" in paths and "zone_safety" in paths
    assert len(rec.ray_t_s) > 0 and "sensors/rays_" in paths


def test_rays_are_binned_and_shown_during_their_bin(model):
    import meshcat
    import umsgpack

    from uavsim.viewer.replay import build_scene
    from uavsim.viewer.static import StaticWindow

    rec = _recording(model, with_tracks=False)
    t = np.array([0.2, 0.3, 1.2, 5.9])
    rec = Recording(rec.t_s, rec.body_names, rec.body_pos_m, rec.body_quat_wxyz, ray_t_s=t,
                    ray_origin_m=np.zeros((4, 3)), ray_hit_m=np.ones((4, 3)), model_xml=SCENE_XML)
    window = StaticWindow()
    build_scene(meshcat.Visualizer(window=window), model, rec, ReplayOptions(ray_bin_s=0.5))
    sensors = window.tree["meshcat"]["sensors"]
    assert set(sensors) == {"rays_0", "rays_2", "rays_11"}
    clips = {a["path"]: a["clip"] for a in umsgpack.unpackb(window.tree.animation)["animations"]}
    track = clips["/meshcat/sensors/rays_2"]["tracks"][0]
    times = np.frombuffer(track["times"].data, dtype="<f4")
    assert track["name"] == ".visible" and np.allclose(times, [0.0, 1.0, 1.5, 6.0])
    assert track["values"] == [False, True, False, False]
    with pytest.raises(ValueError, match="ReplayOptions.ray_bin_s"):
        ReplayOptions(ray_bin_s=0.0)


def test_follow_camera_shifts_scene_root_by_followed_body(model):
    import meshcat
    import umsgpack

    from uavsim.viewer.replay import build_scene
    from uavsim.viewer.static import StaticWindow

    rec = _recording(model, with_tracks=False)
    for follow, col in ((None, 0), ("intruder", 1)):
        window = StaticWindow()
        build_scene(meshcat.Visualizer(window=window), model, rec, ReplayOptions(follow_body=follow))
        clips = {a["path"]: a["clip"] for a in umsgpack.unpackb(window.tree.animation)["animations"]}
        root = clips["/meshcat"]["tracks"][0]
        pos = np.frombuffer(root["values"].data, dtype="<f4").reshape(-1, 3)
        assert root["name"] == ".position" and np.allclose(pos, -rec.body_pos_m[:, col], atol=1e-4)


def test_view_refuses_an_output_that_overwrites_its_input(tmp_path, capsys):
    from uavsim.cli import main

    rec = tmp_path / "r.npz"
    rec.write_bytes(b"not really a recording, and must survive")
    assert main(["view", str(rec), "--export", str(rec), "--no-serve"]) == 2
    assert "an output never overwrites an input" in capsys.readouterr().err
    assert rec.read_bytes() == b"not really a recording, and must survive"
    assert main(["view", str(rec), "--export", str(tmp_path / "x.npz"), "--no-serve"]) == 2
    assert "must be an .html file" in capsys.readouterr().err
    assert main(["view", "demo", "--rate-hz", "1e9", "--no-serve"]) == 2
    assert "--rate-hz 1e+09: must be in (0, 200] Hz" in capsys.readouterr().err


_PARENT = """
import sys, time
from uavsim.viewer.server import start_server
s = start_server(overlay_html="<b>legend</b>")
print(s.process.pid, s.web_url, flush=True)
time.sleep(600)
"""


@pytest.mark.parametrize("sig", ["SIGKILL", "SIGTERM"])
def test_the_server_dies_with_its_parent_however_the_parent_dies(sig, tmp_path):
    """A parent that starts the loopback server and is then killed (SIGKILL: no atexit, no cleanup)
    takes the server with it, and leaves no temporary file behind."""
    import glob
    import os
    import signal
    import subprocess
    import sys
    import tempfile
    import time

    before = set(glob.glob(os.path.join(tempfile.gettempdir(), "uavsim_overlay_*")))
    parent = subprocess.Popen([sys.executable, "-c", _PARENT], stdout=subprocess.PIPE, text=True)
    try:
        pid_s, url = parent.stdout.readline().split()
        server_pid = int(pid_s)
        os.kill(server_pid, 0)   # running
        assert set(glob.glob(os.path.join(tempfile.gettempdir(), "uavsim_overlay_*"))) == before
        parent.send_signal(getattr(signal, sig))
        parent.wait(timeout=30)
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            try:
                os.kill(server_pid, 0)
            except ProcessLookupError:
                break
            with open(f"/proc/{server_pid}/stat") as fh:   # a zombie of init counts as gone
                if fh.read().split(")")[-1].split()[0] == "Z":
                    break
            time.sleep(0.1)
        else:
            os.kill(server_pid, signal.SIGKILL)
            pytest.fail(f"the meshcat server {server_pid} outlived its {sig}ed parent")
    finally:
        if parent.poll() is None:
            parent.kill()


def test_a_bad_recording_is_a_clear_error_naming_the_file(model, tmp_path, capsys):
    """Truncated, foreign, pickled and malformed-metadata recordings, and a model that names a local
    file: each refused with the file's name, never a traceback, never reading the local file."""
    from uavsim.cli import main
    from uavsim.viewer.record import RecordingError

    good = _recording(model).save(tmp_path / "good.npz")
    data = good.read_bytes()
    cases = {}
    (tmp_path / "truncated.npz").write_bytes(data[: len(data) // 2])
    cases["truncated.npz"] = "not a uavsim recording"
    np.savez(tmp_path / "foreign.npz", a=np.arange(3))
    cases["foreign.npz"] = "missing t_s"
    arrays = dict(np.load(good))
    np.savez(tmp_path / "pickled.npz", **{**arrays, "t_s": np.array([{"x": 1}], dtype=object)})
    cases["pickled.npz"] = "pickled.npz"
    np.savez(tmp_path / "badmeta.npz", **{**arrays, "meta_json": np.array("[1, 2")})
    cases["badmeta.npz"] = "meta_json is not JSON"
    np.savez(tmp_path / "nokey.npz", **{k: v for k, v in arrays.items() if k != "t_s"})
    cases["nokey.npz"] = "missing t_s"
    for name, msg in cases.items():
        with pytest.raises(RecordingError, match=msg):
            load_recording(tmp_path / name)
        assert main(["view", str(tmp_path / name), "--export", str(tmp_path / "x.html"), "--no-serve"]) == 2
        err = capsys.readouterr().err
        assert name in err and "Traceback" not in err, err
    np.savez(tmp_path / "zones.npz", **{**arrays, "meta_json": np.array('{"zones": [{"radius_m": "x", "bad": 1}]}')})
    assert main(["view", str(tmp_path / "zones.npz"), "--export", str(tmp_path / "x.html"), "--no-serve"]) == 2
    assert "meta.zones[0]" in capsys.readouterr().err
    secret = tmp_path / "secret.obj"
    secret.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    evil = SCENE_XML.replace("<asset>", f'<asset><mesh name="leak" file="{secret}"/>') if "<asset>" in SCENE_XML \
        else SCENE_XML.replace("<worldbody>", f'<asset><mesh name="leak" file="{secret}"/></asset><worldbody>')
    np.savez(tmp_path / "evil.npz", **{**arrays, "model_xml": np.array(evil)})
    assert main(["view", str(tmp_path / "evil.npz"), "--export", str(tmp_path / "evil.html"), "--no-serve"]) == 2
    assert "self-contained" in capsys.readouterr().err and not (tmp_path / "evil.html").exists()
