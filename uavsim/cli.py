"""The ``uavsim`` command.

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
import math
import os
import sys
import time
from typing import Callable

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

        from planners.command import Command
        from uavsim.flight.runner import Runner
        from uavsim.flight.flight_scenario import FlightScenario

        sc = FlightScenario(
            initial_position_m=(0.0, 0.0, 100.0), initial_airspeed_mps=12.0, initial_course_deg=0.0,
            bank_limit_deg=30.0, roll_rate_limit_dps=30.0, duration_s=args.duration,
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


from uavsim.cli_encounter import RUN_HELP, SWEEP_HELP, configure_run, configure_sweep  # noqa: E402

subcommand("run", RUN_HELP)(configure_run)
subcommand("sweep", SWEEP_HELP)(configure_sweep)

from uavsim.viewer.cli import VIEW_HELP, configure_view  # noqa: E402

subcommand("view", VIEW_HELP)(configure_view)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="uavsim", description="Sense-and-avoid testbed for small fixed-wing UAVs")
    parser.add_argument("--debug", action="store_true", help="show the traceback of a refused input or a failure")
    sub = parser.add_subparsers(dest="command", required=True)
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
        print(f"uavsim {args.command}: {msg or type(exc).__name__} (--debug for the traceback)", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
