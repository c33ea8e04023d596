"""Thesis 7.5 in 3-D: how much lidar field of view an angled approach needs (Figs 7.6-7.7).

``python -m experiments.fov_study --out DIR [--quick]``

Set-up (7.5): a theta = 30 deg angled collision course (the obstacle comes
from 30 deg right of the nose, ``uavsim.encounter.generators.angled``), obstacle a
2 m sphere at 10 m/s, lidar ``lw20c_lidar`` (0.5 deg steps, 100 m) with its
horizontal FOV 30 or 35 deg, and FOV 0 = the fixed ``lw20c`` laser
rangefinder; aircraft at 8 and 15 m/s; R_s = 4 m about the centre. Two lidar
timings:

- ``thesis``: sweeping 50 times a second, as the thesis assumed (a
  measurement rate of 50 x (steps - 1), 2,950 Hz for 30 deg);
- ``real``: the LW20/C's 388 measurements per second, so a 35 deg sweep
  takes 0.18 s (5.5 sweeps per second) -- the device cannot sweep at 50 Hz.

Columns: the thesis's verdicts (``experiments.thesis_tables.SECTION_7_5``:
R_s breached at 8 m/s with FOV 0 and 30, not with 35; no breach at 15 m/s)
and the 3-D MuJoCo airframe (``uavsim.encounter.closed_loop``; the lidar's FOV set
through the scenario's ``sensors[].fov_h_deg``).

3-D differences: banking within 45 deg instead of 168 deg/s turns; the
lidar's scan plane is the wing plane, so it tilts with the bank and can
lose a target it was tracking in the turn; shape and velocity come from
the tracker and the superellipsoid fit instead of the thesis's circle
filter (eqs 4.12-4.14 with gain 0.2057).
"""

from __future__ import annotations

import copy
import time
from pathlib import Path
from typing import Any

import numpy as np

from experiments import thesis_tables as tt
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
from experiments.range_study import (
    metrics_per_cell,
    rates_per_cell,
    run_with_trajectory,  # noqa: F401  (the run function, by name below)
)
from experiments.report import Report, plot_trajectories, study_main, write_csv
from experiments.results import Finding, verdicts, write_results
from sensors.devices.lidar import LidarConfig
from uavsim.encounter.generators import angled
from uavsim.encounter.scenario import load_scenario, scenario_to_dict
from uavsim.paths import scenarios_dir
from uavsim.sweep import RunSpec, ordered_results, run_sweep

SCENARIOS_DIR = scenarios_dir()
RUN_FN = "experiments.range_study:run_with_trajectory"
THETA_DEG = 30.0
OBSTACLE_SPEED_MPS = 10.0
OBSTACLE_RADIUS_M = 2.0
SAFETY_MARGIN_M = 2.0
COLLISION_MARGIN_M = 1.9
TIME_TO_COLLISION_S = 10.0
SPEEDS_MPS = (8.0, 15.0)
FOVS_DEG = (0.0, 30.0, 35.0)
TIMINGS = ("thesis", "real")
LIDAR_STEP_DEG = 0.5
LW20C_RATE_HZ = 388.0


def sensor_for(fov_deg: float, timing: str) -> dict[str, Any]:
    """The forward sensor of one case: the fixed laser for FOV 0, else the lidar with that FOV."""
    if fov_deg == 0.0:
        return {"name": "laser_nose", "preset": "lw20c", "mount": "laser_nose"}
    rate = LidarConfig.rate_for_sweeps(50.0, fov_deg, LIDAR_STEP_DEG) if timing == "thesis" else LW20C_RATE_HZ
    return {"name": "lidar_nose", "preset": "lw20c_lidar", "mount": "lidar_nose", "fov_h_deg": float(fov_deg),
            "rate_hz": float(rate)}


def angled_config(speed_mps: float, fov_deg: float, timing: str, seed: int = 0) -> dict[str, Any]:
    base = copy.deepcopy(scenario_to_dict(load_scenario(SCENARIOS_DIR / "head_on.toml", check_airframe=False)))
    base["seed"] = int(seed)
    base["shape_fitting"]["fitter"] = "points"   # the thesis's point fits: this study reproduces its method
    base["aircraft"]["airspeed_mps"] = float(speed_mps)
    base["zones"] = {"collision_margin_m": COLLISION_MARGIN_M, "safety_margin_m": SAFETY_MARGIN_M,
                     "action_margin_m": 20.0}
    base["sensors"] = [sensor_for(fov_deg, timing)]
    base["duration_s"] = TIME_TO_COLLISION_S + 8.0
    return angled(base, THETA_DEG, time_to_collision_s=TIME_TO_COLLISION_S, obstacle_speed_mps=OBSTACLE_SPEED_MPS,
                  shape={"kind": "sphere", "radius_m": OBSTACLE_RADIUS_M},
                  name=f"fov_{speed_mps:g}_{fov_deg:g}_{timing}")


def run(out_dir: str | Path, quick: bool = False, seed: int = 0, workers: int = 2,
        encounters: int = 1, conditions: tuple[str, ...] = ("perfect",)) -> dict[str, Any]:
    """Run the study; write results.json, fov_study.csv, trajectory PNGs and report.md.

    ``encounters``: seeded encounters per (speed, FOV, timing) cell (seeds seed .. seed + encounters - 1);
    the rows give the first one's details and the cell's collision and R_s breach rates with 95 % Wilson
    intervals (``range_study.rates_per_cell``). ``conditions`` (``experiments.conditions``): every cell is
    also flown ``encounters`` times under each other condition, written to fov_conditions.csv and
    fov_conditions_<timing>.png; the thesis's findings use the perfect runs."""
    if not (isinstance(encounters, int) and encounters >= 1):
        raise ValueError(f"fov_study.encounters = {encounters!r}: must be an integer >= 1")
    conditions = tuple(conditions)
    if "perfect" not in conditions:
        conditions = ("perfect",) + conditions
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    timings = ("thesis",) if quick else TIMINGS
    speeds = (8.0,) if quick else SPEEDS_MPS
    t0 = time.perf_counter()
    specs = [(v, f, tm) for v in speeds for tm in timings for f in FOVS_DEG if not (f == 0.0 and tm == "real")]
    runs = [RunSpec(angled_config(v, f, tm, seed), {"speed_mps": v, "fov_deg": f, "timing": tm}) for v, f, tm in specs]
    extra = [RunSpec(angled_config(v, f, tm, seed + k), {"speed_mps": v, "fov_deg": f, "timing": tm, "k": k})
             for v, f, tm in specs for k in range(1, encounters)]
    keys = ("speed_mps", "fov_deg", "timing")
    cond = condition_runs(specs, angled_config, keys, conditions, encounters, seed)
    base = baseline_runs(speeds, lambda v, sd: angled_config(v, 35.0, "real", sd), conditions, encounters, seed) \
        if len(conditions) > 1 else []
    summary = run_sweep(runs + extra + cond + base, RUN_FN, out / "encounters.jsonl",
                        backend="process" if workers > 1 else "serial", workers=workers, progress=len(cond) > 0)
    recs = ordered_results(runs, out / "encounters.jsonl")
    extra_recs = ordered_results(extra, out / "encounters.jsonl")
    cell_rates = rates_per_cell(specs, recs, extra, extra_recs, encounters)
    cond_rows = condition_rows(specs, keys, metrics_per_cell(specs, recs, extra, extra_recs), cond,
                               ordered_results(cond, out / "encounters.jsonl"), conditions)
    base_rows = baseline_rows(base, ordered_results(base, out / "encounters.jsonl"))
    write_csv(out / "fov_conditions.csv", flat(cond_rows))
    if len(conditions) > 1:
        for tm in timings:
            plot_rates(out / f"fov_conditions_{tm}.png", [r for r in cond_rows if r["timing"] == tm or r["fov_deg"] == 0],
                       "fov_deg", "speed_mps", "lidar horizontal FOV (deg; 0 = fixed laser)",
                       f"R_s breaches against FOV by condition, lidar timing '{tm}' ({encounters} encounters per point)")
    rows = []
    for (v, f, tm), rec in zip(specs, recs):
        m = rec["result"]["metrics"]
        rows.append({
            "speed_m_s": v, "fov_deg": f, "lidar_timing": tm if f > 0 else "fixed laser",
            "thesis_rs_breached": tt.SECTION_7_5["rs_breached"].get((v, f)),
            "airframe_rs_breached": bool(m["collision"] or m["close_call"]),
            "airframe_collision": bool(m["collision"]),
            "airframe_min_separation_m": m["min_separation_m"],
            "airframe_first_detection_m": float(m["first_detection_range_m"]),
            "airframe_max_bank_deg": m["max_bank_deg"],
            **cell_rates[(v, f, tm)],
        })
    write_csv(out / "fov_study.csv", rows)
    rs = OBSTACLE_RADIUS_M + SAFETY_MARGIN_M
    for v in speeds:
        for tm in timings:
            trajs = {f"FOV {f:g} deg": list(zip(rec["result"]["x_m"], rec["result"]["y_m"]))
                     for (vv, f, t2), rec in zip(specs, recs) if vv == v and (t2 == tm or f == 0.0)}
            cfg = next(r.config for r, s in zip(runs, specs) if s[0] == v)
            ob = cfg["obstacles"][0]
            meet = np.asarray(ob["position_m"]) + TIME_TO_COLLISION_S * np.asarray(ob["velocity_mps"])
            plot_trajectories(out / f"trajectories_{v:g}mps_{tm}.png", trajs,
                              [(meet[0], meet[1], rs, "R_s at the nominal meeting point")],
                              title=f"Fig. 7.{6 if v == 8.0 else 7} in 3-D: {v:g} m/s, lidar timing '{tm}'")
    wall = time.perf_counter() - t0
    agree = [r for r in rows if r["thesis_rs_breached"] is not None and r["lidar_timing"] in ("thesis", "fixed laser")]
    checks = [
        Finding("3-D: no collision with the 35 deg lidar sweeping at 50 Hz",
              sum(r["airframe_collision"] for r in rows if r["fov_deg"] == 35.0 and r["lidar_timing"] == "thesis"),
              "== 0", "runs",
              not any(r["airframe_collision"] for r in rows if r["fov_deg"] == 35.0 and r["lidar_timing"] == "thesis")),
        Finding("3-D agrees with the thesis's R_s verdicts (thesis timing)",
              sum(r["airframe_rs_breached"] == r["thesis_rs_breached"] for r in agree), f"== {len(agree)}", "cases",
              all(r["airframe_rs_breached"] == r["thesis_rs_breached"] for r in agree)),
    ]
    checks += condition_findings([r for r in cond_rows if r["timing"] == "thesis"], "fov_deg", 35.0,
                                 "the 35 deg lidar sweeping at 50 Hz")
    figures = {"rows": rows, "condition_rows": cond_rows, "baseline_rows": base_rows, "encounters_flown": summary.executed, "wall_s": wall}
    inputs = {"seed": seed, "quick": quick, "encounters": encounters, "conditions": list(conditions),
              "theta_deg": THETA_DEG, "speeds_m_s": list(speeds),
              "fovs_deg": list(FOVS_DEG), "timings": list(timings), "run_fn": RUN_FN}
    write_results(out, "fov_study", inputs, figures, checks)
    rep = Report("Lidar field of view (thesis 7.5, Figs 7.6-7.7) in 3-D")
    rep.paragraph("theta = 30 deg angled course, 2 m sphere at 10 m/s, lidar 0.5 deg steps / 100 m; FOV 0 is the "
                  "fixed laser. 'thesis' timing sweeps 50 times a second as the thesis assumed; 'real' uses the "
                  "LW20/C's 388 measurements per second.")
    rep.table(rows, ["speed_m_s", "fov_deg", "lidar_timing", "thesis_rs_breached", "airframe_rs_breached",
                     "airframe_collision", "airframe_min_separation_m", "airframe_first_detection_m"],
              ["V (m/s)", "FOV (deg)", "lidar", "R_s breached (thesis)", "R_s breached (3-D)", "collision (3-D)",
               "3-D least separation (m)", "3-D first detection (m)"],
              caption="Thesis 7.5 verdicts beside the 3-D results", digits=2)
    for v in speeds:
        for tm in timings:
            rep.image(f"trajectories_{v:g}mps_{tm}.png", f"trajectories {v:g} m/s {tm}")
    if len(conditions) > 1:
        condition_report(rep, cond_rows, "fov_deg", "FOV (deg)", f"fov_conditions_{timings[0]}.png")
        baseline_report(rep, base_rows)
        for tm in timings[1:]:
            rep.image(f"fov_conditions_{tm}.png", f"R_s breaches by condition, timing {tm}")
    rep.checks(checks)
    rep.write(out)
    return {"inputs": inputs, "figures": figures, **verdicts(checks)}


def main(argv: list[str] | None = None) -> int:
    return study_main(run, "python -m experiments.fov_study", __doc__.splitlines()[0], argv, encounters=True,
                      conditions=True)


if __name__ == "__main__":
    raise SystemExit(main())
