"""The ``uavsim`` command, one parser for all of it: ``uavsim run | sweep | view | demo | info | schema``.

    uavsim run head_on [--out DIR] [--set aircraft.airspeed_mps=12]
    uavsim sweep angled_30 --set aircraft.airspeed_mps=10,15 --repeat 5 --out sweep.jsonl [--workers 2]
    uavsim sweep standard --random 50 --out random50.jsonl
    uavsim view head_on [--export run.html]   |   uavsim info   |   uavsim schema

Subcommands register themselves with the ``@subcommand`` decorator: a small
function that adds its arguments to the parser it is given and returns the
function ``run(args) -> int`` that executes it.  Adding a subcommand is adding
one such function to this module::

    @subcommand("mything", "one-line help")
    def _mything(parser):
        parser.add_argument("--out", default="out")
        def run(args):
            ...
            return 0
        return run
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Callable

from uavsim.encounter.scenario import ScenarioError, load_scenario, scenario_from_dict, scenario_to_dict, set_path
from uavsim.paths import resolve_scenario
from uavsim.provenance import jsonable
from uavsim.sweep import parse_set_option

_SUBCOMMANDS: list[tuple[str, str, Callable[[argparse.ArgumentParser], Callable[[argparse.Namespace], int]]]] = []


def subcommand(name: str, help: str):
    """Register ``configure(parser) -> run`` as ``uavsim <name>``."""
    def deco(configure):
        _SUBCOMMANDS.append((name, help, configure))
        return configure
    return deco


def _duration(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a number of seconds") from None
    if not (0.0 < v <= 3600.0):
        raise argparse.ArgumentTypeError(f"{v:g}: must be in (0, 3600] s")
    return v


@subcommand("demo", "fly a short headless demo (a 90-deg course change and a climb) and print the result")
def _demo(parser: argparse.ArgumentParser):
    parser.add_argument("--duration", type=_duration, default=40.0, help="flight time [s] (default 40, at most 3600)")
    parser.add_argument("--out", default=None, help="folder to write trajectory.csv into (optional)")

    def run(args: argparse.Namespace) -> int:
        import numpy as np

        from uavsim.flight.command import Command
        from uavsim.flight.flight_scenario import FlightScenario
        from uavsim.flight.runner import Runner

        sc = FlightScenario(
            initial_position_m=(0.0, 0.0, 100.0), initial_airspeed_mps=12.0, initial_course_deg=0.0,
            bank_max_deg=30.0, roll_rate_limit_dps=30.0, duration_s=args.duration,
            commands=((5.0, Command(airspeed_mps=14.0, course_rad=math.radians(90.0), altitude_m=110.0)),))
        runner = Runner(sc)
        t0 = time.perf_counter()
        log = runner.run()
        wall = time.perf_counter() - t0
        a = log.as_dict()
        end = -1
        print(f"uavsim demo: airframe {sc.airframe}, {sc.duration_s:.1f} s flown headless in {wall:.2f} s "
              f"({sc.duration_s / wall:.0f}x real time; physics dt {sc.physics_dt_s} s, control {sc.control_rate_hz:g} Hz)")
        print("  start : course 0 deg, altitude 100.0 m, airspeed 12.0 m/s")
        print("  t = 5 s command: course 90 deg, altitude 110 m, airspeed 14 m/s; bank limit 30 deg, roll-rate limit 30 deg/s")
        print(f"  end   : course {a['course_deg'][end]:.1f} deg, altitude {a['z_m'][end]:.1f} m, "
              f"airspeed {a['airspeed_mps'][end]:.1f} m/s, position ({a['x_m'][end]:.0f}, {a['y_m'][end]:.0f}) m")
        print(f"  max bank {np.max(np.abs(a['roll_deg'])):.1f} deg, max roll rate {np.max(np.abs(a['roll_rate_dps'])):.1f} deg/s, "
              f"max |sideslip| {np.max(np.abs(a['beta_deg'])):.2f} deg, max alpha {np.max(a['alpha_deg']):.1f} deg")
        if args.out:
            path = runner.write_csv(args.out)
            print(f"  wrote {path}")
        ok = abs(a["course_deg"][end] - 90.0) < 3.0 and abs(a["z_m"][end] - 110.0) < 1.0
        print("  result: " + ("OK" if ok else "FAILED: did not reach the commanded course/altitude"))
        return 0 if ok else 1

    return run


@subcommand("info", "print the versions, the numba cache and each compiled fast path's state (runs their self-checks)")
def _info(parser: argparse.ArgumentParser):
    def run(args: argparse.Namespace) -> int:
        from uavsim.info import report

        print(report())
        return 0

    return run


@subcommand("schema", "print the JSON Schema of the scenario format (for editors that complete and check TOML files)")
def _schema(parser: argparse.ArgumentParser):
    parser.add_argument("--out", default=None, help="write it to this file instead of printing it")

    def run(args: argparse.Namespace) -> int:
        from uavsim.encounter.schema import scenario_json_schema

        text = json.dumps(scenario_json_schema(), indent=2) + "\n"
        if args.out:
            writable_file(args.out, "--out").write_text(text)
            print(f"wrote {args.out}")
        else:
            print(text, end="")
        return 0

    return run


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


def _int_at_least(minimum: int) -> Callable[[str], int]:
    """An argparse type: a whole number >= ``minimum``."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: must be a whole number >= {minimum}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"{v}: must be >= {minimum}")
        return v

    return parse


_positive_int, _count = _int_at_least(1), _int_at_least(0)


def cmd_run(args: argparse.Namespace) -> int:
    """``uavsim run``: validate (the scenario, every --set, the output folder), fly, print, write."""
    from uavsim.encounter.closed_loop import run_encounter
    from uavsim.encounter.outputs import write_outputs
    from uavsim.encounter.report import format_report

    scenario = load_scenario(resolve_scenario(args.scenario))
    if args.set:
        data = scenario_to_dict(scenario)
        for text in args.set:
            path, values = parse_set_option(text)
            if len(values) != 1:
                raise ScenarioError(f"--set {text!r}: uavsim run takes one value per field (sweep takes lists)")
            data = set_path(data, path, values[0])
        scenario = scenario_from_dict(data)
    if args.out:
        writable_dir(args.out, "--out")
    result = run_encounter(scenario)
    print(format_report(result, args.scenario))
    if args.out:
        out = write_outputs(result, args.out)
        print(f"\nwrote {', '.join(p.name for p in out)} to {args.out}")
    if args.json:
        print(json.dumps(jsonable(result.metrics.as_dict()), indent=2, allow_nan=False))
    return 1 if (args.fail_on_collision and result.metrics.collision) else 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """``uavsim sweep``: refuse conflicting options, validate every run (mount sites included) and the
    results file before flying any; an airspeed the airframe cannot fly is refused per run when the run
    comes up, and recorded as that run's result."""
    from uavsim.encounter.generators import RandomEncounterParams, random_encounters
    from uavsim.encounter.metrics import aggregate
    from uavsim.sweep import RunSpec, grid_runs, ordered_results, read_results, run_sweep, shared_grouping

    if args.random and len(args.scenarios) > 1:
        raise ValueError(f"--random {args.random} builds random encounters on one scenario; "
                         f"{len(args.scenarios)} given ({', '.join(args.scenarios)})")
    if args.backend == "serial" and args.workers is not None:
        raise ValueError("--workers goes with --backend process or ray, not serial")
    if args.address is not None and args.backend != "ray":
        raise ValueError(f"--address goes with --backend ray, not {args.backend}")
    writable_file(args.out, "--out")
    read_results(args.out)   # an existing --out must be a results file (nothing is overwritten)
    bases = [scenario_to_dict(load_scenario(resolve_scenario(p))) for p in args.scenarios]
    if args.random:
        params = RandomEncounterParams(n_obstacles_min=args.random_min, n_obstacles_max=args.random_max)
        bases = random_encounters(bases[0], args.random, args.random_seed, params)
    grid = dict(parse_set_option(s) for s in (args.set or []))
    # each run keyed by its full resolved config (defaults filled in, numbers as floats)
    runs = [RunSpec(scenario_to_dict(scenario_from_dict(r.config, check_airframe=True)), r.label)
            for r in grid_runs(bases, grid, repeat=args.repeat, common_random_numbers=args.common_random_numbers)]
    t0 = time.perf_counter()
    summary = run_sweep(runs, "uavsim.encounter.closed_loop:run_config", args.out, backend=args.backend,
                        workers=args.workers, address=args.address, progress=not args.no_progress,
                        grouping=shared_grouping() if args.common_random_numbers else None)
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
    p.add_argument("--common-random-numbers", action="store_true",
                   help="every grid point of one scenario draws the same random numbers (seed_stream), so points "
                        "differ by their values, not their noise; points differing only in lasers' angles then fly "
                        "their common start once (uavsim.encounter.shared_prefix)")
    return cmd_sweep


subcommand("run", RUN_HELP)(configure_run)
subcommand("sweep", SWEEP_HELP)(configure_sweep)


VIEW_HELP = "watch an encounter in the browser (meshcat), live or replayed; export it to HTML"


def configure_view(p: argparse.ArgumentParser):
    """Add ``uavsim view`` arguments to ``p``; returns the run function (uavsim.cli registry)."""
    p.description = ("Fly a scenario and show it live in meshcat, or replay a recorded run (.npz), "
                     "served on 127.0.0.1 only; --export writes a self-contained HTML file that "
                     "plays offline. TARGET 'demo' flies the viewer's flight demo.")
    p.add_argument("target", help="scenario TOML file, a recording .npz, or 'demo'")
    p.add_argument("--export", metavar="FILE.html", help="write the replay as a self-contained HTML file")
    p.add_argument("--record", metavar="FILE.npz", help="(scenario) save the recording for later replay")
    p.add_argument("--model", metavar="MJCF", help="(recording) MJCF file if the recording has no model")
    p.add_argument("--camera", choices=("follow", "overview"), default="follow")
    p.add_argument("--start-s", type=float, default=0.0, help="replay: time shown first [s]")
    p.add_argument("--paused", action="store_true", help="replay: open paused at --start-s")
    p.add_argument("--rate-hz", type=float, default=30.0, help="live drawing / recording rate [Hz]")
    p.add_argument("--fast", action="store_true", help="live: do not pace the simulation to real time")
    p.add_argument("--wait-browser", action="store_true", help="live: wait for a browser before flying")
    p.add_argument("--no-serve", action="store_true", help="do not start the meshcat server (export only)")
    p.add_argument("--hold-s", type=float, default=None, help="serve for this long, then exit (default: until Ctrl-C)")
    p.add_argument("--duration-s", type=float, default=None, help="demo: flight time [s] (default 60)")
    from uavsim.viewer.commands import cmd_view

    return cmd_view


subcommand("view", VIEW_HELP)(configure_view)


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line refusal (``uavsim run: argument --workers: 0: must be >= 1 (see --help)``)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="uavsim", description="Sense-and-avoid testbed for small fixed-wing UAVs")
    parser.add_argument("--debug", action="store_true", help="show the traceback of a refused input or a failure")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, help_text, configure in _SUBCOMMANDS:
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_run=configure(p))
    return parser


# What a refusal of the user's input raises: one line on stderr and exit status 2 (a traceback only
# with --debug). Anything else is a bug and keeps its traceback.
_REFUSALS = (ValueError, OSError, RecursionError, RuntimeError)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print(f"uavsim {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:   # the reader of stdout went away (uavsim run ... | head)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except _REFUSALS as exc:
        if args.debug:
            raise
        msg = "input nested too deeply" if isinstance(exc, RecursionError) else " ".join(str(exc).split())
        if isinstance(exc, FileNotFoundError) and exc.filename and str(exc.filename) not in msg:
            msg = f"{exc.filename}: {msg}"
        print(f"uavsim {args.command}: {msg or type(exc).__name__} (--debug for the traceback)", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
