"""What flying the designs of one encounter with their common start once saves (``uavsim.encounter.shared_prefix``).

``python -m experiments.benchmark_shared_start [--encounters 4] [--designs 7,19] [--quick]``

Chapter-8 encounters (``experiments.sensor_orientation``: radar + two lasers), each flown with K laser
angles spread over [0, 90] deg, once as a group (``run_group``: one common start, a fork per design) and
once design by design (``closed_loop.run_config``), alternating per encounter on one process. Prints the
CPU seconds per design both ways (the forks' CPU included: ``os.times`` of the waited-for children), their
ratio, the simulated time shared on average, and whether every record is the same both ways (it must be).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import time

import numpy as np

from experiments import sensor_orientation as so
from uavsim.encounter.closed_loop import run_config
from uavsim.encounter.scenario import seed_sequence_for
from uavsim.encounter.shared_prefix import run_group
from uavsim.provenance import jsonable

_MEASURED = ("cpu_s", "shared_until_s")


def _cpu_s() -> float:
    t = os.times()
    return time.process_time() + t.children_user + t.children_system


def _same(a: dict, b: dict) -> bool:
    def plain(r: dict) -> str:
        return json.dumps(jsonable({k: v for k, v in r.items() if k not in _MEASURED}), sort_keys=True)
    return plain(a) == plain(b)


def measure(n_encounters: int, n_designs: int, duration_s: float = 24.0) -> dict:
    """CPU per design, grouped and alone, over ``n_encounters`` chapter-8 encounters of ``n_designs`` designs."""
    cfg = so.StudyConfig(n_scenarios=max(n_encounters, 1), duration_s=duration_s,
                         time_to_cpa_max_s=min(20.0, duration_s - 4.0))
    angles = np.linspace(0.0, 90.0, n_designs)
    grouped = alone = 0.0
    shared, same = [], True
    for sc in so.scenarios(cfg, 0)[:n_encounters]:
        configs = []
        for a in angles:
            c = copy.deepcopy(sc)
            c["sensors"], c["seed_stream"] = so.pair(so.SensorSet.TWO_LASERS_ONE_RADAR, float(a)), c["name"]
            configs.append(c)
        c0 = _cpu_s()
        got = run_group(configs)
        grouped += _cpu_s() - c0
        c0 = _cpu_s()
        ref = [run_config(c, seed_sequence_for(c)) for c in configs]
        alone += _cpu_s() - c0
        same &= all(_same(a, b) for a, b in zip(got, ref))
        shared += [r["shared_until_s"] / r["sim_time_s"] for r in got]
    n = n_encounters * n_designs
    return {"encounters": n_encounters, "designs": n_designs, "cpu_s_per_design_grouped": grouped / n,
            "cpu_s_per_design_alone": alone / n, "ratio": grouped / alone,
            "mean_share_of_flight_shared": float(np.mean(shared)), "records_identical": bool(same)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.benchmark_shared_start", description=__doc__.splitlines()[0])
    ap.add_argument("--encounters", type=int, default=4)
    ap.add_argument("--designs", default="7,19", help="comma-separated numbers of designs per encounter")
    ap.add_argument("--quick", action="store_true", help="one 10 s encounter, 4 designs")
    args = ap.parse_args(argv)
    sizes = [4] if args.quick else [int(x) for x in args.designs.split(",") if x]
    n_enc, duration = (1, 10.0) if args.quick else (args.encounters, 24.0)
    if n_enc < 1 or any(k < 2 for k in sizes):
        ap.error(f"--encounters {n_enc} / --designs {sizes}: need at least 1 encounter and 2 designs")
    run_config(so.scenarios(so.QUICK, 0)[0], seed_sequence_for(so.scenarios(so.QUICK, 0)[0]))   # warm the kernels
    ok = True
    for k in sizes:
        m = measure(n_enc, k, duration)
        ok &= m["records_identical"]
        print(f"{m['encounters']} encounters x {k} designs: {m['cpu_s_per_design_grouped']:.3f} CPU s per design "
              f"with the common start, {m['cpu_s_per_design_alone']:.3f} alone: {m['ratio']:.2f}x; "
              f"{100 * m['mean_share_of_flight_shared']:.0f} % of each flight shared on average; records "
              f"{'identical' if m['records_identical'] else 'DIFFERENT'}", flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
