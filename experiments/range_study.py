"""Thesis 7.4 in 3-D: how much radar range the head-on avoidance needs (Figs 7.4-7.5).

``python -m experiments.range_study --out DIR [--quick]``

Set-up (7.4): head-on, obstacle a 2 m sphere at 10 m/s, R_s = 4 m about
its centre (safety margin 2 m about the surface), radar with a 50 deg FOV
and a range varied from 10 m to the device's 120 m, aircraft at 8 and
15 m/s. The thesis's findings: at 8 m/s a 10 m range detects the obstacle
inside the action radius and R_s is breached, ranges above 15 m give
identical trajectories; at 15 m/s the stronger potential avoids R_s even
with 10 m. Columns: the thesis's verdicts
(``experiments.thesis_tables.SECTION_7_4``), the bank-limited point mass
(``experiments.benchmark_planner.fly_encounter``, exact state once inside
range and FOV) and the 3-D MuJoCo airframe (``uavsim.encounter.closed_loop``, the
``usharp_patch`` radar with its range overridden through the scenario's
``sensors[].max_range_m``).

3-D differences: the aircraft banks within its limit (the template's
45 deg) instead of turning at up to 168 deg/s; the radar's vertical FOV
(30 deg) and noise are modelled; the planner's action radius is derived
from the bank limit (``planners.zones``), not fixed.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path
from typing import Any

import numpy as np

from experiments import thesis_tables as tt
from experiments.benchmark_planner import EncounterSpec, fly_encounter
from experiments.condition_cells import (
    baseline_report,
    baseline_rows,
    baseline_runs,
    condition_findings,
    condition_report,
    condition_rows,
    condition_runs,
    flat,
    plot_rates,
)
from experiments.intervals import wilson
from experiments.report import Report, plot_series, plot_trajectories, study_main, write_csv
from experiments.results import Check, Finding, verdicts, write_results
from uavsim.encounter.generators import head_on
from uavsim.encounter.scenario import load_scenario, scenario_to_dict
from uavsim.paths import scenarios_dir
from uavsim.sweep import RunSpec, ordered_results, run_sweep

SCENARIOS_DIR = scenarios_dir()
RUN_FN = "experiments.range_study:run_with_trajectory"
OBSTACLE_RADIUS_M = 2.0
SAFETY_MARGIN_M = 2.0
COLLISION_MARGIN_M = 1.9
OBSTACLE_SPEED_MPS = 10.0
START_RANGE_M = 150.0
FULL_RANGES_M = (10.0, 15.0, 20.0, 30.0, 60.0, 120.0)
QUICK_RANGES_M = (10.0, 120.0)
SPEEDS_MPS = (8.0, 15.0)
TRAJECTORY_STEP_S = 0.1


def run_with_trajectory(config: dict[str, Any], seeds: np.random.SeedSequence) -> dict[str, Any]:
    """``uavsim.encounter.closed_loop`` run function that also returns the top view every 0.1 s (for the figures)."""
    from uavsim.encounter.closed_loop import run_encounter
    from uavsim.encounter.scenario import scenario_from_dict

    s = scenario_from_dict(config, check_airframe=False)
    r = run_encounter(s, seeds, record=False)
    t = np.asarray(r.trajectory["t_s"])
    keep = np.unique(np.searchsorted(t, np.arange(0.0, t[-1] + 1e-9, TRAJECTORY_STEP_S)).clip(0, len(t) - 1))
    return {"metrics": r.metrics.as_dict(), "terminated": r.terminated,
            "t_s": t[keep].tolist(), "x_m": np.asarray(r.trajectory["x_m"])[keep].tolist(),
            "y_m": np.asarray(r.trajectory["y_m"])[keep].tolist()}


def head_on_config(speed_mps: float, range_m: float, seed: int = 0) -> dict[str, Any]:
    """The 7.4 head-on with a radar of ``range_m`` as plain scenario data."""
    base = copy.deepcopy(scenario_to_dict(load_scenario(SCENARIOS_DIR / "head_on.toml", check_airframe=False)))
    base["seed"] = int(seed)
    base["shape_fitting"]["fitter"] = "points"   # the thesis's point fits: this study reproduces its method
    base["aircraft"]["airspeed_mps"] = float(speed_mps)
    base["zones"] = {"collision_margin_m": COLLISION_MARGIN_M, "safety_margin_m": SAFETY_MARGIN_M,
                     "action_margin_m": 20.0}
    base["sensors"][0]["max_range_m"] = float(range_m)
    t_c = START_RANGE_M / (speed_mps + OBSTACLE_SPEED_MPS)
    base["duration_s"] = round(t_c + 8.0, 3)
    return head_on(base, range_m=START_RANGE_M, obstacle_speed_mps=OBSTACLE_SPEED_MPS,
                   shape={"kind": "sphere", "radius_m": OBSTACLE_RADIUS_M}, name=f"range_{speed_mps:g}_{range_m:g}")


def point_mass(speed_mps: float, range_m: float, bank_deg: float) -> dict[str, float]:
    t_c = START_RANGE_M / (speed_mps + OBSTACLE_SPEED_MPS)
    res = fly_encounter(EncounterSpec(own_speed_mps=speed_mps, obstacle_speed_mps=OBSTACLE_SPEED_MPS,
                                      initial_range_m=START_RANGE_M, collision_radius_m=OBSTACLE_RADIUS_M,
                                      safety_radius_m=OBSTACLE_RADIUS_M + SAFETY_MARGIN_M, radar_range_m=range_m,
                                      radar_half_fov_deg=25.0, bank_max_deg=bank_deg, roll_rate_limit_degps=60.0,
                                      duration_s=t_c + 8.0))
    return {"min_separation_m": res.min_separation_m, "detected_at_range_m": res.detected_at_range_m}


def metrics_per_cell(specs: list, recs: list, extra: list, extra_recs: list) -> dict[tuple, list]:
    """Per cell (the spec tuple): the metrics of its seeded runs (the first is ``recs``' record, the
    others ``extra``'s)."""
    return {tuple(spec): [rec["result"]["metrics"]] + [e["result"]["metrics"] for x, e in zip(extra, extra_recs)
                                                       if tuple(v for k, v in x.label.items() if k != "k") == tuple(spec)]
            for spec, rec in zip(specs, recs)}


def rates_per_cell(specs: list, recs: list, extra: list, extra_recs: list, encounters: int) -> dict:
    """Per cell (the spec tuple): collisions and R_s breaches over its ``encounters`` seeded runs, with
    95 % Wilson intervals (the first run is ``recs``' record, the others ``extra``'s)."""
    out = {}
    for spec, ms in metrics_per_cell(specs, recs, extra, extra_recs).items():
        col = sum(bool(m["collision"]) for m in ms)
        rs = sum(bool(m["collision"] or m["close_call"]) for m in ms)
        out[spec] = {"encounters": len(ms), "collision_rate": col / len(ms),
                     "collision_ci": list(wilson(col, len(ms))), "rs_breach_rate": rs / len(ms),
                     "rs_breach_ci": list(wilson(rs, len(ms)))}
    return out


def run(out_dir: str | Path, quick: bool = False, seed: int = 0, workers: int = 2,
        encounters: int = 1, conditions: tuple[str, ...] = ("perfect",)) -> dict[str, Any]:
    """Run the study; write results.json, range_study.csv, trajectory PNGs and report.md.

    ``encounters``: seeded encounters per (speed, range) cell (seeds seed .. seed + encounters - 1, the
    noise draws differing); the rows give the first one's details and the cell's collision and R_s
    breach rates with 95 % Wilson intervals. ``conditions`` (``experiments.conditions``): every cell is
    also flown ``encounters`` times under each other condition (imperfect sensors, turbulence), written
    to range_conditions.csv and range_conditions.png; the thesis's checks use the perfect runs."""
    if not (isinstance(encounters, int) and encounters >= 1):
        raise ValueError(f"range_study.encounters = {encounters!r}: must be an integer >= 1")
    conditions = tuple(conditions)
    if "perfect" not in conditions:
        conditions = ("perfect",) + conditions
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ranges = QUICK_RANGES_M if quick else FULL_RANGES_M
    t0 = time.perf_counter()
    specs = [(v, r) for v in SPEEDS_MPS for r in ranges]
    runs = [RunSpec(head_on_config(v, r, seed), {"speed_mps": v, "range_m": r}) for v, r in specs]
    extra = [RunSpec(head_on_config(v, r, seed + k), {"speed_mps": v, "range_m": r, "k": k})
             for v, r in specs for k in range(1, encounters)]
    cond = condition_runs(specs, head_on_config, ("speed_mps", "range_m"), conditions, encounters, seed)
    base = baseline_runs(SPEEDS_MPS, lambda v, sd: head_on_config(v, max(ranges), sd), conditions, encounters, seed) \
        if len(conditions) > 1 else []
    summary = run_sweep(runs + extra + cond + base, RUN_FN, out / "encounters.jsonl",
                        backend="process" if workers > 1 else "serial", workers=workers, progress=len(cond) > 0)
    recs = ordered_results(runs, out / "encounters.jsonl")
    extra_recs = ordered_results(extra, out / "encounters.jsonl")
    cell_rates = rates_per_cell(specs, recs, extra, extra_recs, encounters)
    cond_rows = condition_rows(specs, ("speed_mps", "range_m"), metrics_per_cell(specs, recs, extra, extra_recs),
                               cond, ordered_results(cond, out / "encounters.jsonl"), conditions)
    bank = float(runs[0].config["aircraft"]["bank_max_deg"])
    rs = OBSTACLE_RADIUS_M + SAFETY_MARGIN_M
    rows = []
    for (v, r), rec in zip(specs, recs):
        m = rec["result"]["metrics"]
        pm = point_mass(v, r, bank)
        thesis_breach = tt.SECTION_7_4["rs_breached_at_10m"].get(v) if r == 10.0 else None
        rows.append({
            "speed_m_s": v, "range_m": r,
            "thesis_rs_breached": thesis_breach,
            "pointmass_min_centre_distance_m": pm["min_separation_m"],
            "pointmass_rs_breached": pm["min_separation_m"] <= rs,
            "airframe_min_separation_m": m["min_separation_m"],
            "airframe_rs_breached": bool(m["collision"] or m["close_call"]),
            "airframe_collision": bool(m["collision"]),
            "airframe_first_detection_m": float(m["first_detection_range_m"]),
            "airframe_max_bank_deg": m["max_bank_deg"],
            **cell_rates[(v, r)],
        })
    write_csv(out / "range_study.csv", rows)
    for v in SPEEDS_MPS:
        trajs = {f"range {r:g} m": list(zip(rec["result"]["x_m"], rec["result"]["y_m"]))
                 for (vv, r), rec in zip(specs, recs) if vv == v}
        cfg = runs[[s[0] for s in specs].index(v)].config
        ob = cfg["obstacles"][0]
        t_c = START_RANGE_M / (v + OBSTACLE_SPEED_MPS)
        meet = np.asarray(ob["position_m"]) + t_c * np.asarray(ob["velocity_mps"])
        plot_trajectories(out / f"trajectories_{v:g}mps.png", trajs,
                          [(meet[0], meet[1], rs, "R_s at the nominal meeting point")],
                          title=f"Fig. 7.{4 if v == 8.0 else 5} in 3-D: {v:g} m/s, radar range varied")
    seps = {f"3-D {v:g} m/s": ([r["range_m"] for r in rows if r["speed_m_s"] == v],
                               [r["airframe_min_separation_m"] for r in rows if r["speed_m_s"] == v]) for v in SPEEDS_MPS}
    plot_series(out / "separation_vs_range.png", seps, "radar range (m)", "least separation to surface (m)",
                "Least separation against radar range")
    base_rows = baseline_rows(base, ordered_results(base, out / "encounters.jsonl"))
    write_csv(out / "range_conditions.csv", flat(cond_rows))
    if len(conditions) > 1:
        plot_rates(out / "range_conditions.png", cond_rows, "range_m", "speed_mps", "radar range (m)",
                   f"R_s breaches against radar range by condition ({encounters} encounters per point)")
    wall = time.perf_counter() - t0
    r10 = {r["speed_m_s"]: r for r in rows if r["range_m"] == 10.0}
    r120 = {r["speed_m_s"]: r for r in rows if r["range_m"] == 120.0}
    checks = [
        Finding("3-D: the 120 m radar (uSharp Patch) avoids R_s at 8 and 15 m/s (thesis 7.4 conclusion)",
              sum(not r120[v]["airframe_rs_breached"] for v in SPEEDS_MPS), "== 2", "speeds",
              all(not r120[v]["airframe_rs_breached"] for v in SPEEDS_MPS)),
        Check("3-D: first detection of the 120 m radar within one scan of 120 m",
              min(r120[v]["airframe_first_detection_m"] for v in SPEEDS_MPS), ">= 110", "m",
              all(r120[v]["airframe_first_detection_m"] >= 110.0 for v in SPEEDS_MPS)),
        Finding("3-D agrees with the thesis at 10 m range (8 m/s breach, 15 m/s no breach)",
              sum(r10[v]["airframe_rs_breached"] == tt.SECTION_7_4["rs_breached_at_10m"][v] for v in SPEEDS_MPS),
              "== 2", "speeds",
              all(r10[v]["airframe_rs_breached"] == tt.SECTION_7_4["rs_breached_at_10m"][v] for v in SPEEDS_MPS)),
    ]
    checks += condition_findings(cond_rows, "range_m", max(ranges), "the 120 m radar")
    figures = {"rows": rows, "condition_rows": cond_rows, "baseline_rows": base_rows, "encounters_flown": summary.executed, "wall_s": wall}
    inputs = {"seed": seed, "quick": quick, "encounters": encounters, "conditions": list(conditions),
              "ranges_m": list(ranges), "speeds_m_s": list(SPEEDS_MPS),
              "obstacle_speed_m_s": OBSTACLE_SPEED_MPS, "safety_margin_m": SAFETY_MARGIN_M, "run_fn": RUN_FN}
    write_results(out, "range_study", inputs, figures, checks)
    rep = Report("Radar range (thesis 7.4, Figs 7.4-7.5) in 3-D")
    rep.paragraph("Head-on, 2 m sphere at 10 m/s, radar 50 deg FOV with its range varied, R_s = 4 m about the "
                  f"centre; aircraft bank limit {bank:g} deg. Thesis column: the verdicts of its text (only the 10 m "
                  "range is stated).")
    rep.table(rows, ["speed_m_s", "range_m", "thesis_rs_breached", "pointmass_rs_breached", "airframe_rs_breached",
                     "airframe_min_separation_m", "airframe_first_detection_m", "airframe_max_bank_deg"],
              ["V (m/s)", "range (m)", "R_s breached (thesis)", "R_s breached (point mass)", "R_s breached (3-D)",
               "3-D least separation (m)", "3-D first detection (m)", "3-D max bank (deg)"],
              caption="Thesis 7.4 verdicts beside the point-mass and 3-D results", digits=2)
    for v in SPEEDS_MPS:
        rep.image(f"trajectories_{v:g}mps.png", f"trajectories at {v:g} m/s")
    rep.image("separation_vs_range.png", "separation against range")
    if len(conditions) > 1:
        condition_report(rep, cond_rows, "range_m", "range (m)", "range_conditions.png")
        baseline_report(rep, base_rows)
    rep.checks(checks)
    rep.write(out)
    return {"inputs": inputs, "figures": figures, **verdicts(checks)}


def main(argv: list[str] | None = None) -> int:
    return study_main(run, "python -m experiments.range_study", __doc__.splitlines()[0], argv, encounters=True,
                      conditions=True)


if __name__ == "__main__":
    raise SystemExit(main())
