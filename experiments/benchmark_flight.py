"""Speed of the flight core alone (no sensors): real-time factor and physics steps per second.

    python -m experiments.benchmark_flight [--duration 300] [--repeats 3] [--turbulence moderate]

Flies aerosonde4 at 12 m/s for ``--duration`` simulated seconds with a
90-deg course change every 30 s (so the autopilot's loops all work), single
process, single thread, and prints the real-time factor (simulated / wall
time) and the physics steps per second for each repeat, the best and the
median, with the physics step and control rate used, and the same figure per
CPU second of this process.  On a shared machine the best of the repeats is
the least disturbed wall-clock figure.  ``--turbulence`` flies the same in Dryden turbulence of that
intensity (``uavsim.flight.turbulence``, rotational terms on); the default, none, is still air. Then
JSBSim's C172 flying alone in the same process (``experiments.jsbsim_reference``, when JSBSim is
installed) and the ratio of the two, the figure that does not depend on the machine. The runner flies in its
compiled loop (``uavsim.flight.compiled_loop``, the default, where the flight allows: not in turbulence);
the same flight by its Python loop (the reference) follows, with its ratio.
"""

from __future__ import annotations

import math
import statistics
import time

from experiments import jsbsim_reference
from experiments.report import study_parser
from uavsim.flight.command import Command
from uavsim.flight.flight_scenario import FlightScenario
from uavsim.flight.runner import Runner
from uavsim.flight.wind import Intensity, MovingAir, Turbulence


def scenario(duration_s: float, physics_dt_s: float = 0.005, control_rate_hz: float = 50.0,
             turbulence: str = "none") -> FlightScenario:
    air = None if turbulence == "none" else MovingAir(turbulence=Turbulence(Intensity[turbulence.upper()]))
    cmds = tuple((t, Command(airspeed_mps=12.0, course_rad=math.radians(90.0 * (i + 1) % 360.0), altitude_m=100.0))
                 for i, t in enumerate(range(5, int(duration_s), 30)))
    return FlightScenario(initial_airspeed_mps=12.0, duration_s=duration_s, physics_dt_s=physics_dt_s,
                          control_rate_hz=control_rate_hz, log_rate_hz=control_rate_hz, commands=cmds, moving_air=air)


def measure(duration_s: float = 300.0, physics_dt_s: float = 0.005, control_rate_hz: float = 50.0,
            turbulence: str = "none", compiled_loop: bool | None = None) -> dict:
    sc = scenario(duration_s, physics_dt_s, control_rate_hz, turbulence)
    runner = Runner(sc, compiled_loop=compiled_loop)
    c0, t0 = time.process_time(), time.perf_counter()
    runner.run()
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    return {"wall_s": wall, "cpu_s": cpu, "rtf": duration_s / wall, "rtf_cpu": duration_s / cpu,
            "steps_per_s": runner.n / wall, "steps": runner.n}


def main(argv: list[str] | None = None) -> int:
    ap = study_parser("python -m experiments.benchmark_flight", __doc__.splitlines()[0], out="none", quick=None,
                      seed=None)
    ap.add_argument("--duration", type=float, default=300.0, help="simulated seconds per repeat")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--physics-dt", type=float, default=0.005)
    ap.add_argument("--control-rate", type=float, default=50.0)
    ap.add_argument("--turbulence", choices=("none", "light", "moderate", "severe"), default="none",
                    help="Dryden turbulence intensity (default none: still air)")
    args = ap.parse_args(argv)
    print(f"flight core benchmark: aerosonde4, physics dt {args.physics_dt} s (Euler), control {args.control_rate:g} Hz, "
          f"log {args.control_rate:g} Hz, {args.duration:g} s simulated per repeat, 1 process, turbulence "
          f"{args.turbulence}")
    t0 = time.process_time()
    measure(5.0, args.physics_dt, args.control_rate, args.turbulence)   # untimed: loads (or compiles) the kernels
    print(f"  warm-up flight (loads the numba kernels and the compiled loop's self-check; compiles them once per "
          f"install): {time.process_time() - t0:.2f} s CPU")
    res = []
    for i in range(args.repeats):
        r = measure(args.duration, args.physics_dt, args.control_rate, args.turbulence)
        res.append(r)
        print(f"  repeat {i + 1}: {r['wall_s']:.3f} s wall ({r['cpu_s']:.3f} s CPU), {r['rtf']:.0f}x real time "
              f"({r['rtf_cpu']:.0f}x per CPU second), {r['steps_per_s']:.0f} physics steps/s")
    best = max(res, key=lambda r: r["rtf"])
    med = statistics.median(r["rtf"] for r in res)
    print(f"best: {best['rtf']:.0f}x real time ({best['steps_per_s']:.0f} physics steps/s); median {med:.0f}x; "
          f"per CPU second (less sensitive to other load): {max(r['rtf_cpu'] for r in res):.0f}x")
    ref = jsbsim_reference.c172_flight(repeats=args.repeats)
    print(jsbsim_reference.describe(ref))
    line = jsbsim_reference.ratio_line("flight core", best["rtf"], max(r["rtf_cpu"] for r in res), ref)
    if line:
        print(line + " (target >= 3 x)")
    py = [measure(args.duration, args.physics_dt, args.control_rate, args.turbulence, compiled_loop=False)
          for _ in range(args.repeats)]
    print(f"same flight by the runner's Python loop (the reference, bit-identical log): best "
          f"{max(r['rtf'] for r in py):.0f}x real time, {max(r['rtf_cpu'] for r in py):.0f}x per CPU second")
    line = jsbsim_reference.ratio_line("Python loop", max(r["rtf"] for r in py), max(r["rtf_cpu"] for r in py), ref)
    if line:
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
