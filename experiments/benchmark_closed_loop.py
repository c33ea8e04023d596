"""Closed-loop speed: real-time factor of the standard encounter and the cost of each stage.

    python -m experiments.benchmark_closed_loop [--out DIR] [--quick] [--repeats N]

The standard encounter is ``uavsim/scenarios/standard.toml``: one
uSharp Patch radar (90 Hz) and two LW20/C lasers (388 Hz), five obstacles,
the track manager (line-of-sight EKF), superellipsoid fitting (0.5 Hz per
track budget) and the potential-field planner (20 Hz), 60 s of flight at a
5 ms physics step. It is flown in this process (one core) ``--repeats``
times without stage timers; the real-time factor is simulated time / wall
time of ``Runner.run`` (world building and scoring excluded, they are
reported apart) and simulated time / process CPU time, best and median over
the repeats (on a shared machine wall time includes time the process waited
for a core; CPU time does not). The machine's load average is printed with
each figure.

Then once more with stage timers. Cost per stage comes from ``time.perf_counter`` accumulators around each
runner hook (every sensor, tracking = TrackManager.update, fitting,
planning), around ``AeroModel.forces_moments`` (aerodynamics + propulsion
force evaluation), the autopilot (``Runner._control``), the trajectory log
and the obstacle-motion pre-step; "physics" is the rest of ``Runner.run``:
``mj_step`` and the runner's own loop. The timers add about 0.3 us per
call.

An untimed 30 s warm-up flight first loads the compiled (numba) kernels
(on a fresh machine it compiles them, once per install).

The same encounter is flown with the fitter at 1 Hz, without it (what the
shape fitting costs) and with the rays fitter (``[shape_fitting] fitter =
"rays"``, the default; the standard file pins the point fitter, the
workload its figures were first measured with), then with 10, 50 and 200
obstacles: the five
standard ones plus obstacles drawn (fixed seed) in a 600 m x 1200 m x 100 m
box about the route, spheres of 1-3 m radius, half static and half moving
at up to 15 m/s, none within 40 m of the start.

The runner flies its steps in the compiled loop (``uavsim.flight.compiled_loop``, the default); the
standard encounter is also flown by the runner's Python loop, the reference (``UAVSIM_LOOP=python``), and
the ratio printed. The stage-timer run always uses the Python loop (timers need Python around each stage).

After the standard encounter, JSBSim's C172 flies alone in the same process
(``experiments.jsbsim_reference``, when JSBSim is installed: ``pip install
".[bench]"``) and the ratio of the two real-time factors is printed: the
figure that does not depend on the machine. It is also measured in paired rounds (a JSBSim flight, then
the encounter, 5 times): a machine whose speed drifts within a run moves both figures of a round alike,
so the median of the rounds' ratios is the figure the check uses.

Writes ``results.json`` (experiments.results) with checks against the
acceptance targets (>= 100 x real time, aim 200 x; >= 1 x JSBSim).
"""

from __future__ import annotations

import os
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from experiments import jsbsim_reference
from experiments.report import study_parser
from experiments.results import Check, write_results
from uavsim.encounter.closed_loop import run_encounter
from uavsim.encounter.scenario import Scenario, load_scenario, scenario_from_dict, scenario_to_dict, set_path
from uavsim.paths import scenario_path

STANDARD = scenario_path("standard")
TARGET_RTF = 100.0
AIM_RTF = 200.0


def with_obstacles(base: Scenario, total: int, seed: int = 2021) -> Scenario:
    """The standard encounter with extra random obstacles up to ``total``."""
    d = scenario_to_dict(base)
    obs = list(d["obstacles"])
    rng = np.random.default_rng(seed)
    start = np.asarray(base.aircraft.start_position_m)
    while len(obs) < total:
        p = np.array([rng.uniform(-300, 300), rng.uniform(0, 1200), rng.uniform(50, 150)])
        if np.linalg.norm(p - start) < 40.0:
            continue
        k = len(obs)
        moving = k % 2 == 1
        v = rng.normal(size=3) * [1, 1, 0.1]
        v = v / np.linalg.norm(v) * rng.uniform(0, 15) if moving else np.zeros(3)
        obs.append({"name": f"extra_{k}", "position_m": p.tolist(), "velocity_mps": v.tolist(),
                    "shape": {"kind": "sphere", "radius_m": float(rng.uniform(1, 3))}})
    d["obstacles"] = obs[:total]
    d["name"] = f"{base.name}_{total}"
    return scenario_from_dict(d, check_airframe=False)


def measure(s: Scenario, repeats: int) -> dict[str, Any]:
    """Fly ``s`` ``repeats`` times without stage timers (the real-time factors: best and median,
    wall and CPU) and once more with them (the per-stage costs)."""
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = run_encounter(s, record=False, profile=False)
        runs.append((r, time.perf_counter() - t0))
    best, best_total = min(runs, key=lambda x: x[0].wall_time_s)
    sim = best.sim_time_s
    rtf_wall = [r.sim_time_s / r.wall_time_s for r, _ in runs]
    rtf_cpu = [r.sim_time_s / r.cpu_time_s for r, _ in runs]
    prof = run_encounter(s, record=False, profile=True)
    stages = {k: {"seconds": v, "calls": prof.calls.get(k, 0),
                  "us_per_call": 1e6 * v / max(prof.calls.get(k, 1), 1),
                  "ms_per_sim_s": 1e3 * v / prof.sim_time_s, "share": v / prof.wall_time_s}
              for k, v in sorted(prof.timing_s.items(), key=lambda kv: -kv[1])}
    return {
        "scenario": s.name, "obstacles": len(s.obstacles), "sim_time_s": sim, "repeats": repeats,
        "wall_time_s": best.wall_time_s, "setup_and_scoring_s": best_total - best.wall_time_s,
        "rtf_best": max(rtf_wall), "rtf_median": statistics.median(rtf_wall), "rtf_all": rtf_wall,
        "cpu_time_s": min(r.cpu_time_s for r, _ in runs), "rtf_cpu": max(rtf_cpu),
        "rtf_cpu_median": statistics.median(rtf_cpu), "rtf_cpu_all": rtf_cpu,
        "profiled_rtf": prof.sim_time_s / prof.wall_time_s, "profiled_rtf_cpu": prof.sim_time_s / prof.cpu_time_s,
        "physics_steps": int(round(sim / s.simulation.physics_dt_s)), "detections": best.n_detections,
        "tracks_created": best.n_tracks, "verdict": best.metrics.verdict(),
        "min_separation_m": best.metrics.min_separation_m, "stages": stages,
        "load_average": os.getloadavg(),
    }


def reference_loop(s: Scenario, repeats: int) -> dict[str, Any]:
    """Real-time factors (best of ``repeats``, wall and CPU) of ``s`` flown by the runner's Python loop
    (``UAVSIM_LOOP=python``: ``uavsim.flight.compiled_loop``'s reference), no stage timers."""
    old = os.environ.get("UAVSIM_LOOP")
    os.environ["UAVSIM_LOOP"] = "python"
    try:
        runs = [run_encounter(s, record=False, profile=False) for _ in range(repeats)]
    finally:
        if old is None:
            del os.environ["UAVSIM_LOOP"]
        else:
            os.environ["UAVSIM_LOOP"] = old
    return {"rtf_best": max(r.sim_time_s / r.wall_time_s for r in runs),
            "rtf_cpu": max(r.sim_time_s / r.cpu_time_s for r in runs)}


def paired_ratio(s: Scenario, rounds: int = 5) -> dict[str, Any] | None:
    """The encounter's CPU real-time factor over JSBSim's C172 (``jsbsim_reference``), in ``rounds`` rounds of
    one JSBSim flight then one encounter -> {"ratios", "median", "jsbsim_rtf_cpu", "encounter_rtf_cpu"}; None
    without JSBSim."""
    ratios, refs, enc = [], [], []
    for _ in range(rounds):
        ref = jsbsim_reference.c172_flight(repeats=1)
        if not ref.get("available"):
            return None
        r = run_encounter(s, record=False, profile=False)
        refs.append(ref["rtf_cpu"])
        enc.append(r.sim_time_s / r.cpu_time_s)
        ratios.append(enc[-1] / refs[-1])
    return {"ratios": ratios, "median": statistics.median(ratios), "jsbsim_rtf_cpu": refs, "encounter_rtf_cpu": enc}


def print_measurement(m: dict[str, Any]) -> None:
    print(f"\n{m['scenario']}: {m['obstacles']} obstacles, {m['sim_time_s']:.0f} s simulated, "
          f"{m['physics_steps']} physics steps, {m['detections']} detections, {m['tracks_created']} tracks "
          f"(load average {m['load_average'][0]:.2f})")
    print(f"  real-time factor, wall  best {m['rtf_best']:.1f} x   median {m['rtf_median']:.1f} x   of {m['repeats']} "
          f"(wall {m['wall_time_s']:.2f} s; world build + scoring {m['setup_and_scoring_s']:.2f} s extra)")
    print(f"  real-time factor, CPU   best {m['rtf_cpu']:.1f} x   median {m['rtf_cpu_median']:.1f} x   (process CPU "
          f"{m['cpu_time_s']:.2f} s: the figure to trust when other jobs share the cores)")
    print(f"  verdict {m['verdict']}, min separation {m['min_separation_m']:.2f} m")
    print(f"  stage costs (one more run with timers: {m['profiled_rtf']:.1f} x wall, {m['profiled_rtf_cpu']:.1f} x CPU)")
    print(f"  {'stage':38s} {'s':>8s} {'calls':>8s} {'us/call':>9s} {'ms/sim s':>9s} {'share':>6s}")
    for k, v in m["stages"].items():
        print(f"  {k:38s} {v['seconds']:8.3f} {v['calls']:8d} {v['us_per_call']:9.1f} "
              f"{v['ms_per_sim_s']:9.2f} {100 * v['share']:5.1f}%")
    total = sum(v["ms_per_sim_s"] for v in m["stages"].values())
    print(f"  {'total':38s} {'':8s} {'':8s} {'':9s} {total:9.2f}   (100 x real time = 10 ms per simulated s)")


def run(out_dir: str | Path | None = None, quick: bool = False, repeats: int = 3) -> dict[str, Any]:
    base = load_scenario(STANDARD)
    if quick:
        base = scenario_from_dict(set_path(scenario_to_dict(base), "duration_s", 10.0), check_airframe=False)
        repeats = 1
    # one untimed warm-up flight: loads the compiled kernels (compiles them, on a fresh machine)
    t0 = time.process_time()
    run_encounter(scenario_from_dict(set_path(scenario_to_dict(base), "duration_s", 30.0), check_airframe=False),
                  record=False)
    print(f"warm-up flight (loads the numba kernels; compiles them once per install): {time.process_time() - t0:.1f} s CPU")
    results: dict[str, Any] = {"standard": measure(base, repeats)}
    print_measurement(results["standard"])
    ref = jsbsim_reference.c172_flight(repeats=max(repeats, 1))
    results["jsbsim_c172"] = ref
    print(jsbsim_reference.describe(ref))
    std = results["standard"]
    line = jsbsim_reference.ratio_line("standard encounter", std["rtf_best"], std["rtf_cpu"], ref)
    if line:
        print(line + " (target >= 1 x)")
    results["paired_jsbsim"] = pair = paired_ratio(base, 2 if quick else 5)
    if pair is not None:
        print(f"paired rounds (JSBSim flight, then the encounter; CPU): ratio median {pair['median']:.2f} x "
              f"(rounds {min(pair['ratios']):.2f}-{max(pair['ratios']):.2f}; JSBSim {min(pair['jsbsim_rtf_cpu']):.0f}-"
              f"{max(pair['jsbsim_rtf_cpu']):.0f} x, encounter {min(pair['encounter_rtf_cpu']):.0f}-"
              f"{max(pair['encounter_rtf_cpu']):.0f} x) (target >= 1 x)")
    results["standard_python_loop"] = ref_loop = reference_loop(base, repeats)
    print(f"same encounter by the runner's Python loop (UAVSIM_LOOP=python, the reference; bit-identical results): "
          f"best {ref_loop['rtf_best']:.1f} x wall, {ref_loop['rtf_cpu']:.1f} x CPU; the compiled loop is "
          f"{std['rtf_cpu'] / ref_loop['rtf_cpu']:.2f} x faster (CPU)")
    # what the shape fitting costs: the same encounter with the fitter at 1 Hz, without it, and with the safe
    # rays fitter (the default fitter; the standard file pins the point fitter its figures were measured with)
    for label, path, value in (("fitting_1hz", "shape_fitting.rate_hz", 1.0),
                               ("no_fitting", "shape_fitting.enabled", False),
                               ("rays_fitter", "shape_fitting.fitter", "rays")):
        v = scenario_from_dict(set_path(scenario_to_dict(base), path, value), check_airframe=False)
        v = scenario_from_dict(set_path(scenario_to_dict(v), "name", f"standard_{label}"), check_airframe=False)
        results[label] = measure(v, 1)
        print_measurement(results[label])
    for n in ((10,) if quick else (10, 50, 200)):
        m = measure(with_obstacles(base, n), 1 if quick else max(1, repeats - 1))
        results[f"obstacles_{n}"] = m
        print_measurement(m)
    rtf = results["standard"]["rtf_best"]
    checks = [Check("standard encounter real-time factor (one core)", rtf, f">= {TARGET_RTF:g} x (aim {AIM_RTF:g} x)",
                    "x", rtf >= TARGET_RTF)]
    if pair is not None:
        ratio = pair["median"]
        checks.append(Check("standard encounter / JSBSim C172 flight only (CPU real-time factors, median of "
                            "paired rounds)", ratio, ">= 1", "x", ratio >= 1.0))
    print(f"\nacceptance: standard encounter {rtf:.1f} x real time: "
          f"{'PASS' if rtf >= TARGET_RTF else 'FAIL'} (target >= {TARGET_RTF:g} x)")
    if out_dir is not None:
        write_results(out_dir, "benchmark_closed_loop",
                      {"seed": base.seed, "scenario": str(STANDARD), "quick": quick, "repeats": repeats},
                      results, checks)
        print(f"wrote {Path(out_dir) / 'results.json'}")
    return results


def main(argv: list[str] | None = None) -> int:
    p = study_parser("python -m experiments.benchmark_closed_loop", __doc__.splitlines()[0], out="optional",
                     quick="10 s of flight, one repeat, 10 obstacles only", seed=None)
    p.add_argument("--repeats", type=int, default=3)
    a = p.parse_args(argv)
    run(a.out, a.quick, a.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
