"""Headless Chromium renders the exported HTML and the live meshcat page.

A real flight (the viewer demo: aerosonde4 on the runner, a moving red
balloon ahead) is recorded, exported to a self-contained HTML file and
screenshotted with all network access blocked; the live viewer is
screenshotted through its 127.0.0.1 server. Each screenshot must differ
from an empty scene's and contain the airframe's and the obstacle's colours.

Chromium: Debian's ``chromium`` package (``.ci/run`` installs it). Missing,
the tests fail under CI (CI=true) and are skipped elsewhere.
``UAVSIM_SCREENSHOT_DIR=docs/img python -m pytest tests/test_browser_viewer.py``
also writes the README screenshot (``viewer_replay.png``) there.
"""

from __future__ import annotations

import colorsys
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-default-apps", "--mute-audio", "--hide-scrollbars",
    # WebGL without a GPU: Chromium's software rasteriser (SwiftShader).
    "--enable-unsafe-swiftshader",
)
# For offline pages: every request that is not loopback goes to a dead proxy.
NO_NETWORK = ("--proxy-server=http://127.0.0.1:9", "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1")
WINDOW = (800, 600)


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.fixture(scope="module")
def chromium():
    path = find_chromium()
    if path is None:
        msg = ("headless Chromium not found (looked for chromium, chromium-browser, google-chrome): "
               "install Debian's package with `apt-get install -y chromium` (.ci/run does this)")
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    return path


def screenshot(chromium: str, url: str, png: Path, tmp: Path, offline: bool = False,
               budget_ms: int = 4000) -> np.ndarray:
    """Load ``url`` in headless Chromium, save ``png``, return the image as floats (H, W, 3) in [0, 1]."""
    from PIL import Image

    profile = tmp / f"profile_{png.stem}"
    args = [chromium, *CHROMIUM_FLAGS, *(NO_NETWORK if offline else ()), f"--user-data-dir={profile}",
            f"--screenshot={png}", f"--window-size={WINDOW[0]},{WINDOW[1]}",
            f"--virtual-time-budget={budget_ms}", url]
    r = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert png.exists(), f"chromium wrote no screenshot (rc {r.returncode}):\n{r.stderr[-3000:]}"
    return np.asarray(Image.open(png).convert("RGB"), dtype=float) / 255.0


def colour_mask(img: np.ndarray, rgba) -> np.ndarray:
    """Pixels showing a lit surface of colour ``rgba``: same hue and saturation class.

    Shading scales brightness, so only hue/saturation are compared: a
    saturated colour matches within 12 deg of hue and at least 3/4 of its
    saturation (a transparent zone blended over the ground is paler, so it does
    not count); a near-white/grey one matches low-saturation pixels brighter
    than 0.5.
    """
    h0, s0, _ = colorsys.rgb_to_hsv(*[float(c) for c in rgba[:3]])
    mx, mn = img.max(axis=-1), img.min(axis=-1)
    sat = np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0.0)
    if s0 < 0.15:
        return (sat < 0.12) & (mx > 0.5)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    d = np.maximum(mx - mn, 1e-9)
    hue = np.where(mx == r, ((g - b) / d) % 6, np.where(mx == g, (b - r) / d + 2, (r - g) / d + 4)) / 6.0
    dh = np.abs(hue - h0)
    dh = np.minimum(dh, 1 - dh)
    return (dh < 12 / 360) & (sat > 0.75 * s0) & (mx > 0.15)


@pytest.fixture(scope="module")
def demo_run():
    from uavsim.viewer.demo import fly_demo

    return fly_demo(duration_s=15.0)


def _aircraft_colours(model):
    from uavsim.viewer.drawing import default_aircraft_body
    from uavsim.viewer.scene import model_scene

    scene = model_scene(model)
    air = default_aircraft_body(model, scene)
    return [g.rgba for g in scene.geoms if g.body_id == air]


def check_colours(img: np.ndarray, empty: np.ndarray, model) -> dict:
    from uavsim.viewer.demo import OBSTACLE_RGBA

    changed = np.abs(img - empty).max(axis=-1) > 0.08
    frac = float(changed.mean())
    assert frac > 0.05, f"only {frac:.1%} of the pixels differ from the empty scene"
    white = _aircraft_colours(model)[0]                   # the airframe's main (white) material
    n_air = int((colour_mask(img, white) & changed).sum())
    n_obs = int((colour_mask(img, OBSTACLE_RGBA) & changed).sum())
    assert n_air >= 50, f"aircraft colour {white} found on {n_air} changed pixels"
    assert n_obs >= 500, f"obstacle colour {OBSTACLE_RGBA} found on {n_obs} changed pixels"
    return {"changed": frac, "aircraft_px": n_air, "obstacle_px": n_obs}


REPLAY_T_S = 14.5
CAMERA_OFFSET_M = (-8.0, -12.0, 4.0)


def replay_options():
    from uavsim.viewer.replay import ReplayOptions

    return ReplayOptions(play=False, start_time_s=REPLAY_T_S, camera_offset_m=CAMERA_OFFSET_M)


def test_exported_html_renders_offline(chromium, demo_run, tmp_path):
    from uavsim.viewer.replay import export_html
    from uavsim.viewer.static import StaticWindow

    rec, zones, _ = demo_run
    model = rec.model()
    page = export_html(tmp_path / "run.html", model, rec, replay_options(), zones=zones, legend=False)
    empty = tmp_path / "empty.html"
    empty.write_text(StaticWindow().html(), encoding="utf-8")
    img = screenshot(chromium, page.as_uri(), tmp_path / "run.png", tmp_path, offline=True)
    ref = screenshot(chromium, empty.as_uri(), tmp_path / "empty.png", tmp_path, offline=True)
    check_colours(img, ref, model)

    # The README screenshot: the same page with its legend, written where asked.
    out_dir = os.environ.get("UAVSIM_SCREENSHOT_DIR")
    if out_dir:
        with_legend = export_html(tmp_path / "run_legend.html", model, rec, replay_options(), zones=zones)
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        screenshot(chromium, with_legend.as_uri(), Path(out_dir) / "viewer_replay.png", tmp_path, offline=True)


def test_live_page_with_legend_is_served_on_loopback(demo_run):
    """With the legend, the live viewer's URL is the /uavsim/ page: meshcat's bundle plus the legend box."""
    import urllib.request

    from uavsim.viewer.live import LiveOptions, LiveViewer
    from uavsim.viewer.overlays import LEGEND

    rec = demo_run[0]
    viewer = LiveViewer(rec.model(), LiveOptions(realtime=False))
    try:
        assert viewer.url.startswith("http://127.0.0.1:") and viewer.url.endswith("/uavsim/")
        with urllib.request.urlopen(viewer.url, timeout=10) as r:   # noqa: S310 (loopback only)
            page = r.read().decode("utf-8")
        with urllib.request.urlopen(viewer.url.replace("/uavsim/", "/static/main.min.js"), timeout=10) as r:
            assert b"MeshCat" in r.read(200_000)
    finally:
        viewer.close()
    assert 'src="/static/main.min.js"' in page and "viewer.connect()" in page
    for label, _ in LEGEND.values():
        assert label in page
    assert "balloon" in page and "aerosonde4/airframe" in page


def test_live_page_renders(chromium, demo_run, tmp_path):
    import meshcat
    import mujoco

    from uavsim.viewer.demo import demo_world
    from uavsim.viewer.live import LiveOptions, LiveViewer
    from uavsim.viewer.server import start_server

    rec, zones, planned = demo_run
    world, _ = demo_world()
    model, data = world.model, world.data
    # Put the bodies where the recording has them at REPLAY_T_S and draw one live frame.
    k = int(np.searchsorted(rec.t_s, REPLAY_T_S))
    world.set_time(float(rec.t_s[k]), data)
    mujoco.mj_forward(model, data)
    air = rec.body_names.index(world.airframe_prefix + "airframe")
    viewer = LiveViewer(model, LiveOptions(realtime=False, camera_offset_m=CAMERA_OFFSET_M, legend=False),
                        zones=zones)
    empty_server = start_server()
    try:
        assert viewer.url.startswith("http://127.0.0.1:")
        viewer(float(rec.t_s[k]), data, planned_path_m=planned,
               aircraft_pose=(rec.body_pos_m[k, air], rec.body_quat_wxyz[k, air]))
        meshcat.Visualizer(zmq_url=empty_server.zmq_url)["/Grid"].set_property("visible", False)
        img = screenshot(chromium, viewer.url, tmp_path / "live.png", tmp_path)
        ref = screenshot(chromium, empty_server.web_url, tmp_path / "live_empty.png", tmp_path)
    finally:
        viewer.close()
        empty_server.stop()
    check_colours(img, ref, model)
