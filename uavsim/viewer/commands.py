"""What ``uavsim view`` does (its arguments are declared in ``uavsim.cli``): watch a run in the browser,
live or replayed, or export it to HTML.

    uavsim view RUN.npz                      # replay a recording in the browser (scrub with Open Controls -> Animations)
    uavsim view RUN.npz --export run.html    # self-contained HTML file, no server
    uavsim view SCENARIO.toml                # fly the encounter and show it live
    uavsim view SCENARIO.toml --export run.html --record run.npz
    uavsim view demo                         # the viewer's flight demo (no sensing/avoidance)

``add_view_command(subparsers)`` registers the subcommand (``uavsim.cli``).
The meshcat server listens on 127.0.0.1 only; the URL is printed.

A scenario is flown by ``uavsim.encounter.closed_loop.build`` (the closed loop) with one
more runner hook at ``--rate-hz`` feeding the live viewer and a recorder
(:mod:`uavsim.viewer.encounter_view`); afterwards ``--record`` saves the
run (with its model and overlays) and ``--export`` writes the HTML replay.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def _replay_options(args, recording):
    from .drawing import CameraMode
    from .replay import ReplayOptions

    return ReplayOptions(camera=CameraMode(args.camera), play=not args.paused,
                         start_time_s=args.start_s)


def _serve_forever(url: str, hold_s: float | None) -> None:
    print(f"serving {url} (127.0.0.1 only)", flush=True)
    print("press Ctrl-C to stop" if hold_s is None else f"serving for {hold_s:g} s", flush=True)
    try:
        if hold_s is None:
            while True:
                time.sleep(3600)
        else:
            time.sleep(hold_s)
    except KeyboardInterrupt:
        pass


def view_recording(args) -> int:
    """Replay a recording: export it, or serve it, or both."""
    import mujoco

    from .record import RecordingError, load_recording
    from .replay import export_html, replay_live

    try:
        rec = load_recording(args.target)
        zones, frusta = _overlays_from_meta(rec.meta)
    except (RecordingError, ValueError) as exc:
        print(f"uavsim view: {exc}", file=sys.stderr)
        return 2
    if args.model:
        model = mujoco.MjModel.from_xml_path(str(args.model))
    else:
        try:
            model = rec.model()
        except ValueError as exc:
            print(f"uavsim view: {exc} (use --model PATH)", file=sys.stderr)
            return 2
    options = _replay_options(args, rec)
    if args.export:
        t0 = time.perf_counter()
        path = export_html(args.export, model, rec, options, zones=zones, frusta=frusta)
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, {rec.duration_s:.1f} s of run) "
              f"in {time.perf_counter() - t0:.2f} s")
        if args.no_serve:
            return 0
    if args.no_serve:
        print("uavsim view: nothing to do (--no-serve without --export)", file=sys.stderr)
        return 2
    from .drawing import legend_for
    from .scene import model_scene
    from .server import connect, start_server

    server = start_server(overlay_html=legend_for(model, model_scene(model), "uavsim replay"))
    try:
        vis = connect(server)
        replay_live(vis, model, rec, options, zones=zones, frusta=frusta)
        _serve_forever(server.page_url, args.hold_s)
    finally:
        server.stop()
    return 0


def _overlays_meta(zones, frusta) -> dict:
    import dataclasses

    def plain(x):
        return [[float(v) for v in row] for row in x] if isinstance(x, (tuple, list)) and x and \
            isinstance(x[0], (tuple, list)) else x

    return {"zones": [dataclasses.asdict(z) for z in zones],
            "frusta": [{**dataclasses.asdict(f), "mount": plain(f.mount)} for f in frusta]}


def _overlays_from_meta(meta: dict):
    """Zones and frusta stored in a recording's metadata (ValueError naming the entry if malformed)."""
    from .drawing import Frustum, Zone

    zones, frusta = [], []
    for key, cls, out in (("zones", Zone, zones), ("frusta", Frustum, frusta)):
        items = meta.get(key, [])
        if not isinstance(items, list):
            raise ValueError(f"recording meta.{key} = {type(items).__name__}: must be a list of objects")
        for i, item in enumerate(items):
            try:
                if not isinstance(item, dict):
                    raise TypeError(f"{type(item).__name__}, not an object")
                if key == "zones":
                    c = item.get("center_m")
                    out.append(cls(**{**item, "center_m": tuple(c) if c is not None else None}))
                else:
                    out.append(cls(**{**item, "mount": tuple(map(tuple, item["mount"]))}))
            except (TypeError, ValueError, KeyError) as exc:
                raise ValueError(f"recording meta.{key}[{i}]: {exc}") from None
    return zones, frusta


def view_scenario(args) -> int:
    """Fly a scenario closed-loop (uavsim.encounter.closed_loop) with the live viewer; or the flight demo."""
    from .encounter_view import fly

    if args.target == "demo":
        return view_demo(args)
    from uavsim.encounter.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(args.target)
    except (ScenarioError, FileNotFoundError) as exc:
        print(f"uavsim view: {exc}", file=sys.stderr)
        return 2
    live = not args.no_serve

    def on_url(viewer):
        print(f"meshcat (127.0.0.1 only): {viewer.url}", flush=True)
        if args.wait_browser:
            print("waiting for a browser to connect ...", flush=True)
            viewer.vis.wait()

    rec, zones, frusta, viewer = fly(scenario, live=live, rate_hz=args.rate_hz,
                                     realtime=not args.fast, on_url=on_url)
    return _finish(args, rec, zones, frusta, viewer)


def view_demo(args) -> int:
    """The viewer's flight demo (real flight on the runner, no sensing or avoidance)."""
    from .demo import demo_world, fly_demo
    from .live import LiveOptions, LiveViewer

    viewer = None
    if not args.no_serve:
        world, _ = demo_world()
        from .demo import SAFETY_MARGIN_M
        from .drawing import Zone

        zones = [Zone(o.name, o.bounding_radius_m + SAFETY_MARGIN_M) for o in world.obstacles if o.moving]
        viewer = LiveViewer(world.model, LiveOptions(rate_hz=args.rate_hz, realtime=not args.fast), zones=zones)
        print(f"meshcat (127.0.0.1 only): {viewer.url}", flush=True)
        if args.wait_browser:
            print("waiting for a browser to connect ...", flush=True)
            viewer.vis.wait()
    rec, zones, _ = fly_demo(duration_s=args.duration_s or 60.0, rate_hz=args.rate_hz, viewer=viewer)
    return _finish(args, rec, zones, [], viewer)


def _finish(args, rec, zones, frusta, viewer) -> int:
    """After a live run: save the recording / export HTML, then keep serving."""
    from .replay import export_html

    rec.meta.update(_overlays_meta(zones, frusta))
    try:
        if args.record:
            print(f"wrote {rec.save(args.record)}")
        if args.export:
            t0 = time.perf_counter()
            path = export_html(args.export, None, rec, _replay_options(args, rec), zones=zones, frusta=frusta)
            print(f"wrote {path} in {time.perf_counter() - t0:.2f} s")
        if viewer is not None:
            _serve_forever(viewer.url, args.hold_s)
    finally:
        if viewer is not None:
            viewer.close()
    return 0


MAX_RATE_HZ = 200.0   # the physics rate (dt 0.005 s): nothing new to draw or record faster


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except OSError:
        return False


def check_view_args(args: argparse.Namespace) -> None:
    """Refuse, before any work, an output that would overwrite an input or another output, and rates
    and times out of range (ValueError naming the option, the value and what is allowed)."""
    if not (0.0 < args.rate_hz <= MAX_RATE_HZ):
        raise ValueError(f"--rate-hz {args.rate_hz:g}: must be in (0, {MAX_RATE_HZ:g}] Hz (the physics rate)")
    for name in ("hold_s", "duration_s"):
        v = getattr(args, name)
        if v is not None and not (0.0 < v <= 86400.0):
            raise ValueError(f"--{name.replace('_', '-')} {v:g}: must be in (0, 86400] s")
    if not 0.0 <= args.start_s <= 86400.0:
        raise ValueError(f"--start-s {args.start_s:g}: must be in [0, 86400] s")
    inputs = [("TARGET", Path(args.target))] + ([("--model", Path(args.model))] if args.model else [])
    outputs = [(opt, Path(v)) for opt, v in (("--export", args.export), ("--record", args.record)) if v]
    for opt, out in outputs:
        for iopt, inp in inputs:
            if _same_file(out, inp):
                raise ValueError(f"{opt} {out}: is the input {iopt}; an output never overwrites an input")
        if out.is_dir():
            raise ValueError(f"{opt} {out}: is a folder; give a file name")
    if len(outputs) == 2 and _same_file(outputs[0][1], outputs[1][1]):
        raise ValueError(f"--export and --record name the same file {outputs[0][1]}")
    if args.export and not str(args.export).lower().endswith((".html", ".htm")):
        raise ValueError(f"--export {args.export}: must be an .html file")
    if args.record and not str(args.record).lower().endswith(".npz"):
        raise ValueError(f"--record {args.record}: must be an .npz file")


def cmd_view(args: argparse.Namespace) -> int:
    """Dispatch on the target: a ``.npz`` recording or a scenario file."""
    try:
        check_view_args(args)
        if args.target != "demo" and not Path(args.target).exists():
            from uavsim.paths import resolve_scenario

            args.target = str(resolve_scenario(args.target))   # a shipped scenario's name
    except (ValueError, FileNotFoundError) as exc:
        print(f"uavsim view: {exc}", file=sys.stderr)
        return 2
    target = Path(args.target)
    if args.target == "demo":
        return view_demo(args)
    if not target.exists():
        print(f"uavsim view: {args.target}: no such file", file=sys.stderr)
        return 2
    if target.suffix == ".npz":
        return view_recording(args)
    return view_scenario(args)
