"""Viewer speed: HTML export of a recorded 60 s encounter, and the cost of the live hook.

    python -m experiments.benchmark_viewer [--out DIR] [--quick]

Prints (and, with --out, writes results.json):

- the closed-loop head-on encounter (uavsim/scenarios/head_on.toml,
  ``duration_s`` set to 60 s; sensors, tracker, shape fitting and avoidance
  in the loop) recorded at 30 Hz: frames, track rows and fitted-shape
  snapshots; then the time to export it to a self-contained HTML file
  (``uavsim.viewer.replay.export_html``), median of repeats, with the file
  size; the one-off import of meshcat (which pulls in IPython) is timed
  separately;
- the same for the viewer's flight demo (60 s on the runner, no sensing);
- the wall time of the 60 s encounter flown with no viewer, with the
  recorder only, and with the live viewer drawing at 30 Hz into a loopback
  meshcat server (not paced to real time), and the viewer hook's own time
  in each (what watching costs a run; wall times on a shared machine are
  noisy, the hook's own time less so).

Acceptance (issue 9): the 60 s encounter exports in under 2 s; the figure
is printed and recorded as a check, never asserted.
"""

from __future__ import annotations

import dataclasses
import statistics
import time
import warnings
from pathlib import Path

from experiments.report import study_parser


def _timed(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def run(out_dir: str | None = None, quick: bool = False) -> dict:
    import tempfile

    t0 = time.perf_counter()
    import meshcat  # noqa: F401  (one-off import cost, reported separately)

    import_s = time.perf_counter() - t0

    from experiments.results import Check, write_results
    from uavsim.encounter.scenario import load_scenario
    from uavsim.paths import scenario_path as shipped
    from uavsim.viewer.demo import fly_demo
    from uavsim.viewer.encounter_view import fly
    from uavsim.viewer.replay import ReplayOptions, export_html

    duration_s = 20.0 if quick else 60.0
    repeats = 3 if quick else 5
    scenario_path = shipped("head_on")
    scenario = dataclasses.replace(load_scenario(scenario_path), duration_s=duration_s)
    figures: dict = {"meshcat_import_s": import_s}
    tmp = Path(tempfile.mkdtemp(prefix="benchmark_viewer_"))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # the fitter's overflow warnings
        # 1. The closed-loop encounter: no viewer / recorder only / live viewer.
        from uavsim.encounter.closed_loop import build

        def plain():
            _, runner, _, _ = build(scenario, record=True)
            runner.run(scenario.duration_s)

        t_plain, _ = _timed(plain, 1)
        rec_stats, live_stats = {}, {}
        t_rec, (rec, zones, frusta, _) = _timed(lambda: fly(scenario, live=False, stats=rec_stats), 1)
        t_live, (_, _, _, viewer) = _timed(lambda: fly(scenario, live=True, realtime=False,
                                                       stats=live_stats), 1)
        viewer.close()

    export_s, path = _timed(lambda: export_html(tmp / "encounter.html", None, rec, ReplayOptions(),
                                                zones=zones, frusta=frusta), repeats)
    figures.update({
        "encounter_duration_s": rec.duration_s, "encounter_frames": len(rec.t_s),
        "encounter_track_rows": len(rec.track_frame), "encounter_shape_snapshots": len(rec.shape_t_s),
        "encounter_export_s": export_s, "encounter_html_mb": path.stat().st_size / 1e6,
        "encounter_run_no_viewer_s": t_plain, "encounter_run_recorder_s": t_rec,
        "encounter_run_live_viewer_s": t_live,
        "recorder_hook_s": rec_stats["seconds"], "recorder_hook_calls": rec_stats["calls"],
        "live_hook_s": live_stats["seconds"], "live_hook_calls": live_stats["calls"],
    })

    # 2. The flight demo (one body moving, no tracks).
    demo, demo_zones, _ = fly_demo(duration_s=duration_s)
    demo_export_s, demo_path = _timed(lambda: export_html(tmp / "demo.html", None, demo, ReplayOptions(),
                                                          zones=demo_zones), repeats)
    figures.update({"demo_frames": len(demo.t_s), "demo_export_s": demo_export_s,
                    "demo_html_mb": demo_path.stat().st_size / 1e6})

    print(f"meshcat import (once per process): {import_s:.2f} s")
    print(f"closed-loop head_on, {rec.duration_s:.0f} s recorded at 30 Hz: {len(rec.t_s)} frames, "
          f"{len(rec.track_frame)} track rows, {len(rec.shape_t_s)} fitted-shape snapshots")
    print(f"  export to self-contained HTML: {export_s:.3f} s (median of {repeats}), "
          f"{figures['encounter_html_mb']:.2f} MB")
    print(f"  run wall time: no viewer {t_plain:.2f} s, recorder {t_rec:.2f} s, "
          f"live viewer at 30 Hz (not paced) {t_live:.2f} s")
    print(f"  of which the viewer hook itself: recorder {rec_stats['seconds']:.2f} s "
          f"({1e3 * rec_stats['seconds'] / rec_stats['calls']:.2f} ms/frame), live viewer + recorder "
          f"{live_stats['seconds']:.2f} s ({1e3 * live_stats['seconds'] / live_stats['calls']:.2f} ms/frame, "
          "meshcat round trips to the server)")
    print(f"flight demo, {demo.duration_s:.0f} s: export {demo_export_s:.3f} s, "
          f"{figures['demo_html_mb']:.2f} MB")
    checks = [Check("60 s encounter HTML export time", export_s, "< 2 s", "s", export_s < 2.0)]
    if out_dir:
        p = write_results(out_dir, "benchmark_viewer",
                          {"seed": scenario.seed, "scenario": str(scenario_path), "duration_s": duration_s,
                           "repeats": repeats, "quick": quick}, figures, checks)
        print(f"wrote {p}")
    return figures


def main(argv: list[str] | None = None) -> int:
    args = study_parser("python -m experiments.benchmark_viewer", __doc__.splitlines()[0], out="optional",
                        quick="20 s runs, 3 repeats", seed=None).parse_args(argv)
    run(args.out, args.quick)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
