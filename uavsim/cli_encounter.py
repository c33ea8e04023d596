"""``uavsim run`` and ``uavsim sweep``: closed-loop encounters from the command line.

``configure_run`` / ``configure_sweep`` follow uavsim.cli's registry
(``configure(parser) -> run``); ``python -m uavsim.cli_encounter run|sweep``
works too.

    uavsim run uavsim/scenarios/head_on.toml [--out DIR]
    uavsim sweep uavsim/scenarios/angled_30.toml --set aircraft.airspeed_mps=10,15 \\
        --repeat 5 --out sweep.jsonl [--workers 2] [--backend process|serial|ray --address ...]
    uavsim sweep uavsim/scenarios/standard.toml --random 50 --out random50.jsonl
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable

from uavsim.info import jsonable
from uavsim.encounter.scenario import ScenarioError, load_scenario, scenario_to_dict


def _fmt(v: Any, unit: str = "", nd: int = 2) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    if isinstance(v, float):
        if math.isinf(v):
            return "never"
        return f"{v:.{nd}f}{(' ' + unit) if unit else ''}"
    return f"{v}{(' ' + unit) if unit else ''}"


def format_report(result: Any, path: str = "") -> str:
    """The text ``uavsim run`` prints: verdict first, then the metrics."""
    m = result.metrics
    s = result.scenario
    rtf = result.sim_time_s / result.wall_time_s if result.wall_time_s > 0 else math.inf
    names = [o.name or f"obstacle {i}" for i, o in enumerate(s.obstacles)]
    closest = names[m.closest_obstacle] if 0 <= m.closest_obstacle < len(names) else "-"
    z = s.zones
    rows = [
        ("min separation to a true surface",
         f"{_fmt(m.min_separation_m, 'm')}  ({closest}, t = {_fmt(m.t_min_separation_s, 's', 1)})"),
        (f"time in collision zone (surface + {z.collision_margin_m:g} m)", _fmt(m.time_in_collision_zone_s, "s")),
        (f"time in safety zone (surface + {z.safety_margin_m:g} m)", _fmt(m.time_in_safety_zone_s, "s")),
        (f"time in action zone (surface + {z.action_margin_m:g} m)", _fmt(m.time_in_action_zone_s, "s")),
        ("fitness, thesis eq. 8.1", f"{m.fitness}  (instants of {m.instant_s * 1000:g} ms)"),
        ("max bank used", f"{_fmt(m.max_bank_deg, 'deg', 1)}  (limit {s.aircraft.bank_max_deg:g} deg)"),
        ("path deviation max / mean", f"{_fmt(m.max_path_deviation_m, 'm', 1)} / {_fmt(m.mean_path_deviation_m, 'm', 1)}"),
        ("returned to path (within 5 m)",
         f"{'yes' if m.returned_to_path else 'NO'}  (time to return {_fmt(m.time_to_return_s, 's', 1)})"),
        ("first detection (true range)", _fmt(m.first_detection_range_m, "m", 1)),
        ("detections / tracks", f"{result.n_detections} / {result.n_tracks}"),
    ]
    if m.collision:
        rows.insert(1, ("first collision", f"t = {_fmt(m.t_first_collision_s, 's', 2)}  (max bank counted up to it)"))
    width = max(len(k) for k, _ in rows) + 3
    lines = [
        f"scenario   {s.name}{f' ({path})' if path else ''}  seed {s.seed}",
        f"simulated  {result.sim_time_s:.1f} s in {result.wall_time_s:.2f} s wall ({rtf:.0f}x real time)",
        "",
        f"VERDICT    {m.verdict()}",
        "",
    ] + [f"  {k:<{width}}{v}" for k, v in rows]
    if result.terminated:
        lines.append(f"  run stopped early: {result.terminated}")
    return "\n".join(lines)


def shipped_scenarios_dir() -> Path:
    """``uavsim/scenarios`` of this checkout or installed copy."""
    from uavsim.paths import scenarios_dir

    return scenarios_dir()


def resolve_scenario(arg: str) -> Path:
    """A scenario file path, or the bare name of a shipped one (``head_on`` -> .../head_on.toml)."""
    p = Path(arg)
    if p.exists() or p.suffix:
        return p
    shipped = shipped_scenarios_dir() / f"{arg}.toml"
    if shipped.exists():
        return shipped
    names = sorted(x.stem for x in shipped_scenarios_dir().glob("*.toml"))
    raise FileNotFoundError(f"scenario {arg!r}: no such file, and not a shipped scenario ({', '.join(names)})")


def writable_dir(path: str, option: str) -> Path:
    """``path`` as an output folder, created if needed and checked writable now (before any flying)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{option} {path}: exists and is not a folder (give a folder for the output files)")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(f"{option} {path}: cannot create the folder ({exc.strerror})") from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise PermissionError(f"{option} {path}: folder is not writable")
    return p


def writable_file(path: str, option: str) -> Path:
    """``path`` as an output file: not a folder, its folder writable (checked now, before any flying)."""
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{option} {path}: is a folder; give a file name")
    parent = p.parent if str(p.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(f"{option} {path}: cannot create its folder {parent} ({exc.strerror})") from None
    if not os.access(parent, os.W_OK | os.X_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise PermissionError(f"{option} {path}: not writable")
    return p


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a whole number >= 1") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{v}: must be >= 1")
    return v


def _count(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a whole number >= 0") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"{v}: must be >= 0")
    return v


def cmd_run(args: argparse.Namespace) -> int:
    from uavsim.encounter.closed_loop import run_encounter, write_outputs

    try:
        scenario = load_scenario(resolve_scenario(args.scenario))
        if args.set:
            from uavsim.encounter.scenario import scenario_from_dict, set_path
            from uavsim.sweep import parse_set_option

            data = scenario_to_dict(scenario)
            for text in args.set:
                path, values = parse_set_option(text)
                if len(values) != 1:
                    raise ScenarioError(f"--set {text!r}: uavsim run takes one value per field (sweep takes lists)")
                data = set_path(data, path, values[0])
            scenario = scenario_from_dict(data)
        if args.out:
            writable_dir(args.out, "--out")
    except (ScenarioError, OSError, ValueError, RecursionError) as exc:
        print(f"uavsim run: {exc if not isinstance(exc, RecursionError) else 'scenario nested too deeply'}",
              file=sys.stderr)
        return 2
    result = run_encounter(scenario)
    print(format_report(result, args.scenario))
    if args.out:
        out = write_outputs(result, args.out)
        print(f"\nwrote {', '.join(p.name for p in out)} to {args.out}")
    if args.json:
        print(json.dumps(jsonable(result.metrics.as_dict()), indent=2, allow_nan=False))
    return 1 if (args.fail_on_collision and result.metrics.collision) else 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from uavsim.encounter.generators import RandomEncounterParams, random_encounters
    from uavsim.encounter.metrics import aggregate
    from uavsim.sweep import (BackendUnavailable, ResultsFileError, ResultsFileLocked, grid_runs, ordered_results,
                              parse_set_option, run_sweep)

    try:
        if args.random and len(args.scenarios) > 1:
            raise ValueError(f"--random {args.random} builds random encounters on one scenario; "
                             f"{len(args.scenarios)} given ({', '.join(args.scenarios)})")
        if args.backend == "serial" and args.workers is not None:
            raise ValueError("--workers goes with --backend process or ray, not serial")
        if args.address is not None and args.backend != "ray":
            raise ValueError(f"--address goes with --backend ray, not {args.backend}")
        writable_file(args.out, "--out")
        from uavsim.sweep import read_results

        read_results(args.out)   # an existing --out must be a results file (nothing is overwritten)
        bases = [scenario_to_dict(load_scenario(resolve_scenario(p))) for p in args.scenarios]
        if args.random:
            params = RandomEncounterParams(n_obstacles_min=args.random_min, n_obstacles_max=args.random_max)
            bases = random_encounters(bases[0], args.random, args.random_seed, params)
        grid = dict(parse_set_option(s) for s in (args.set or []))
        from uavsim.encounter.scenario import scenario_from_dict
        from uavsim.sweep import RunSpec

        # Validate every run before starting (a bad --set value fails now, naming the key) and
        # key it by its full resolved config (defaults filled in, numbers as floats).
        # (mount sites included, as uavsim run does); an airspeed the airframe cannot fly is refused per
        # run when the run comes up, and recorded as that run's result.
        runs = [RunSpec(scenario_to_dict(scenario_from_dict(r.config, check_airframe=True)), r.label)
                for r in grid_runs(bases, grid, repeat=args.repeat)]
    except (ScenarioError, ValueError, OSError, RecursionError) as exc:
        print(f"uavsim sweep: {exc if not isinstance(exc, RecursionError) else 'scenario nested too deeply'}",
              file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    try:
        summary = run_sweep(runs, "uavsim.encounter.closed_loop:run_config", args.out, backend=args.backend,
                            workers=args.workers, address=args.address, progress=not args.no_progress)
    except (BackendUnavailable, ResultsFileLocked, ResultsFileError) as exc:  # e.g. --backend ray without Ray
        print(f"uavsim sweep: {exc}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - t0
    records = ordered_results(runs, args.out)
    metrics = [r["result"]["metrics"] for r in records if "metrics" in r.get("result", {})]
    agg = aggregate(metrics) if metrics else {"runs": len(records)}
    refused = [r for r in records if r.get("result", {}).get("status") == "refused"]
    print(f"sweep: {summary.total} runs ({summary.already_done} already in {args.out}, "
          f"{summary.executed} run now in {wall:.1f} s, backend {args.backend}); "
          f"{len(refused)} refused as infeasible")
    for r in refused[:5]:
        print(f"  refused {r['label']}: {r['result']['message']}")
    print(json.dumps(jsonable(agg), indent=2, allow_nan=False))
    return 0


RUN_HELP = "fly one closed-loop encounter headless and print its verdict and metrics"
SWEEP_HELP = "run many encounters (field grid, seeds, random encounters); resumable JSONL results"


def configure_run(p: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    """Arguments of ``uavsim run``; returns the function that runs it (uavsim.cli registry)."""
    p.add_argument("scenario", help="scenario TOML file, e.g. uavsim/scenarios/head_on.toml, or the name "
                   "of a shipped one (head_on, angled_30, standard, random_5)")
    p.add_argument("--set", action="append", metavar="PATH=VALUE",
                   help="override one field by its dotted path (TOML value), e.g. aircraft.airspeed_mps=12; repeatable")
    p.add_argument("--out", metavar="DIR", help="write trajectory.csv, detections.csv, tracks.csv, metrics.json")
    p.add_argument("--json", action="store_true", help="also print the metrics as JSON")
    p.add_argument("--fail-on-collision", action="store_true", help="exit status 1 on a collision")
    return cmd_run


def configure_sweep(p: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    """Arguments of ``uavsim sweep``; returns the function that runs it."""
    p.add_argument("scenarios", nargs="+", help="scenario TOML file(s) or shipped scenario names")
    p.add_argument("--set", action="append", metavar="PATH=V1,V2",
                   help="vary a field (dotted path, TOML values; ';' separates list values); repeatable: grid")
    p.add_argument("--repeat", type=_positive_int, default=1, help="runs per point with seed = seed + 0..N-1")
    p.add_argument("--random", type=_count, default=0, metavar="N",
                   help="replace the scenarios by N random collision courses (thesis 8.1) built on the first")
    p.add_argument("--random-seed", type=int, default=0)
    p.add_argument("--random-min", type=_positive_int, default=1, help="fewest obstacles per random encounter")
    p.add_argument("--random-max", type=_positive_int, default=5, help="most obstacles per random encounter")
    p.add_argument("--out", required=True, metavar="FILE.jsonl", help="results file (appended; resumable)")
    p.add_argument("--backend", choices=("process", "serial", "ray"), default="process")
    p.add_argument("--workers", type=_positive_int, default=None, help="processes (default: all cores)")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--no-progress", action="store_true")
    return cmd_sweep


def main(argv: list[str] | None = None) -> int:
    """``python -m uavsim.cli_encounter run|sweep ...`` (the same as ``uavsim run|sweep``)."""
    parser = argparse.ArgumentParser(prog="uavsim")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, help_text, configure in (("run", RUN_HELP, configure_run), ("sweep", SWEEP_HELP, configure_sweep)):
        sp = sub.add_parser(name, help=help_text, description=help_text)
        sp.set_defaults(_run=configure(sp))
    args = parser.parse_args(argv)
    return int(args._run(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
