"""Why encounters fail: every collision attributed, and the avoiders head to head (issue 16).

    python -m experiments.attribution --out DIR [--quick] [--seed N] [--workers N] [--encounters N]
                                      [--planners potential_field,predictive,velocity_obstacle]
                                      [--conditions perfect,cluttered_moderate]

The encounters are the chapter-8 study's random imminent-collision set
(``experiments.sensor_orientation.scenarios``: 15 m/s, 45 deg bank, 1-5
obstacles on straight lines, each a collision without avoidance). Every
avoider (``[planner] kind``) flies every encounter

- with ``oracle`` perception (the true obstacles within 120 m), and, for each
  sensor set (one forward radar; the radar and two lasers at +-30 deg),
- with ``sensors`` perception (detections -> tracks -> fits, as shipped) and
- with ``oracle_detected`` perception (the truth of each obstacle from its
  first detection by those sensors),

same planner, same flight, only what the planner knows changes. The
avoidability limit of each encounter comes from the truth at t = 0
(``planners.avoidability.assess``: the bank-limited manoeuvre family on the
point mass, the autopilot's limits; combined radius = bounding radius + the
collision margin). A collision with ``sensors`` perception is then

1. ``unavoidable``: no manoeuvre of the family decided at t = 0 clears it;
2. ``coverage``: the obstacle it hit (``closest_obstacle``) was never
   detected, or first detected after the encounter's latest workable
   decision time t*;
3. ``planner``: detected in time, and the same planner also collides when
   handed the truth from that detection on (``oracle_detected``);
4. ``tracking``: the rest: it collides with the tracks, not with the truth
   from the same detections.

With ``--conditions`` (``experiments.conditions``: imperfect or cluttered
sensors with the score-confirming tracker, light or moderate turbulence) every
flight is flown again under each condition and attributed the same way; the
avoidability limit stays that of the truth in still air (the planners'
manoeuvre family has no gusts in it).

Every rate is given with its 95 % Wilson interval (``experiments.intervals``).
Each flight is a run of ``uavsim.sweep`` keyed by its full config
(``encounters.jsonl``): a rerun resumes, and serial = parallel bit for bit.
Writes results.json (checks: every collision classified once; findings: the
issue's targets), attribution.csv, head_to_head.csv, report.md and
attribution.png.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np

from experiments import sensor_orientation as ch8
from experiments.conditions import CONDITIONS, apply, condition, parse_conditions
from experiments.intervals import wilson
from experiments.report import finish, markdown_table, pyplot, save_figure, study_parser, write_csv
from experiments.results import Check, Finding, write_results
from planners.avoidability import Encounter, assess
from planners.limits import ManoeuvreLimits
from uavsim.encounter.scenario import scenario_from_dict
from uavsim.flight.autopilot import AutopilotConfig
from uavsim.sweep import RunSpec, ordered_results, run_sweep

RUN_FN = "uavsim.encounter.closed_loop:run_config"
AVOID_FN = "experiments.attribution:avoidability_run"
PLANNERS = ("potential_field", "predictive", "velocity_obstacle")
LASER_BETA_DEG = 30.0
SENSOR_SETS = {"radar": ch8.one_radar(), "radar_lasers": ch8.pair(ch8.SensorSet.TWO_LASERS_ONE_RADAR, LASER_BETA_DEG)}
CLASSES = ("unavoidable", "coverage", "planner", "tracking")


def avoidability_run(config: dict[str, Any], seeds: Any = None) -> dict[str, Any]:
    """The avoidability limit of one encounter from its truth at t = 0 (a sweep run function)."""
    s = scenario_from_dict(config, check_airframe=False)
    p0 = np.asarray(s.aircraft.start_position_m, dtype=float)
    heading = np.asarray(s.waypoints[1], dtype=float) - p0
    v0 = heading / np.linalg.norm(heading) * s.aircraft.airspeed_mps
    obs_p = np.array([o.position_m for o in s.obstacles], dtype=float)
    obs_v = np.array([o.velocity_mps for o in s.obstacles], dtype=float)
    radius = np.array([o.shape.bounding_radius_m() for o in s.obstacles]) + s.zones.collision_margin_m
    limits = ManoeuvreLimits.from_autopilot(AutopilotConfig.from_degrees(s.aircraft.bank_max_deg,
                                                                         s.aircraft.roll_rate_limit_dps))
    a = assess(Encounter(p0, v0, obs_p, obs_v, radius), limits, decision_time_s=0.0)
    return {"status": "ok", "avoidable": bool(a.avoidable), "best_clearance_m": float(a.search.clearance_m),
            "straight_clearance_m": float(a.straight_clearance_m), "latest_decision_s": float(a.latest_decision_s)}


def _flight(scenario: dict[str, Any], planner: str, sensors: str, mode: str) -> dict[str, Any]:
    cfg = copy.deepcopy(scenario)
    cfg["sensors"] = copy.deepcopy(SENSOR_SETS[sensors])
    cfg.setdefault("planner", {})["kind"] = planner
    cfg["perception"] = {"mode": mode}
    return cfg


def plan_runs(scenarios: list[dict[str, Any]], planners: tuple[str, ...],
              conditions: tuple[str, ...] = ("perfect",)) -> tuple[list[RunSpec], list[RunSpec]]:
    """(flights, avoidability runs) of the study, each labelled by encounter, planner, sensors, perception
    (and condition, for every condition but ``perfect``: its flights are the shipped study's)."""
    flights, avoid = [], []
    for j, sc in enumerate(scenarios):
        avoid.append(RunSpec(copy.deepcopy(sc), {"encounter": j}))
    for cond in conditions:
        tag = {} if cond == "perfect" else {"condition": cond}
        for j, sc in enumerate(scenarios):
            for planner in planners:
                flights.append(RunSpec(apply(_flight(sc, planner, "radar", "oracle"), cond),
                                       {"encounter": j, "planner": planner, "sensors": "oracle", "mode": "oracle", **tag}))
                for sensors in SENSOR_SETS:
                    for mode in ("sensors", "oracle_detected"):
                        flights.append(RunSpec(apply(_flight(sc, planner, sensors, mode), cond),
                                               {"encounter": j, "planner": planner, "sensors": sensors, "mode": mode,
                                                **tag}))
    return flights, avoid


def baseline_flights(scenarios: list[dict[str, Any]], conditions: tuple[str, ...]) -> list[RunSpec]:
    """Every encounter without avoidance (``[planner] kind = "none"``, oracle perception: no sensor
    matters) once per turbulence level of ``conditions``: how many collision courses the air alone
    turns into misses, the reference the conditions' collision counts need."""
    levels = list(dict.fromkeys(condition(c).turbulence for c in conditions))
    return [RunSpec(apply(_flight(sc, "none", "radar", "oracle"), "perfect" if level == "none" else level),
                    {"encounter": j, "baseline": level}) for level in levels for j, sc in enumerate(scenarios)]


def condition_of(run: RunSpec) -> str:
    """The condition a flight of ``plan_runs`` is flown under."""
    return run.label.get("condition", "perfect")


def classify(sensed: dict[str, Any], oracle_detected: dict[str, Any], avoid: dict[str, Any]) -> str | None:
    """The class of a collision with sensors perception (module docstring), None without a collision."""
    if not sensed["collision"]:
        return None
    if not avoid["avoidable"]:
        return "unavoidable"
    j = int(sensed["closest_obstacle"])
    times = sensed.get("first_detection_times_s") or []
    first = float(times[j]) if 0 <= j < len(times) and times[j] is not None else math.nan
    if not math.isfinite(first) or first > avoid["latest_decision_s"]:
        return "coverage"
    return "planner" if oracle_detected["collision"] else "tracking"


def _rate(k: int, n: int) -> dict[str, Any]:
    lo, hi = wilson(k, n)
    return {"k": k, "n": n, "rate": k / n, "ci_lo": lo, "ci_hi": hi}


def _metrics(rec: dict[str, Any]) -> dict[str, Any]:
    res = rec["result"]
    if res.get("status") != "ok":
        raise RuntimeError(f"attribution: run {rec['label']} was refused: {res.get('message')}")
    return res["metrics"]


def analyse(flights: list[RunSpec], flown: list[dict[str, Any]], avoid: list[dict[str, Any]],
            planners: tuple[str, ...]) -> dict[str, Any]:
    """Head-to-head rows and attribution rows from the flown records."""
    by = {(r.label["encounter"], r.label["planner"], r.label["sensors"], r.label["mode"]): _metrics(rec)
          for r, rec in zip(flights, flown)}
    n = len(avoid)
    head, attribution = [], []
    for planner in planners:
        for sensors, mode in [("oracle", "oracle")] + [(s, m) for s in SENSOR_SETS for m in ("sensors", "oracle_detected")]:
            ms = [by[(j, planner, sensors, mode)] for j in range(n)]
            col = _rate(sum(bool(m["collision"]) for m in ms), n)
            close = _rate(sum(bool(m["close_call"]) for m in ms), n)
            ttr = [m["time_to_return_s"] for m in ms if m["time_to_return_s"] is not None
                   and math.isfinite(float(m["time_to_return_s"]))]
            label = {"oracle": "oracle", "sensors": sensors, "oracle_detected": f"{sensors}, truth once detected"}[mode]
            head.append({"planner": planner, "perception": label, "sensors": sensors,
                         "mode": mode, "collisions": col["k"], "runs": n, "collision_rate": col["rate"],
                         "collision_ci": [col["ci_lo"], col["ci_hi"]], "close_calls": close["k"],
                         "close_call_rate": close["rate"], "close_call_ci": [close["ci_lo"], close["ci_hi"]],
                         "mean_path_deviation_m": float(np.mean([m["max_path_deviation_m"] for m in ms])),
                         "mean_time_to_return_s": float(np.mean(ttr)) if ttr else math.nan})
        for sensors in SENSOR_SETS:
            counts = dict.fromkeys(CLASSES, 0)
            cases = []
            for j in range(n):
                c = classify(by[(j, planner, sensors, "sensors")], by[(j, planner, sensors, "oracle_detected")], avoid[j])
                if c is not None:
                    counts[c] += 1
                    cases.append({"encounter": j, "class": c})
            total = sum(counts.values())
            row = {"planner": planner, "sensors": sensors, "runs": n, "collisions": total,
                   "unavoidable_at_t0": sum(not a["avoidable"] for a in avoid), "cases": cases}
            for c in CLASSES:
                r = _rate(counts[c], n)
                row[f"n_{c}"] = counts[c]
                row[f"n_{c}_ci"] = [r["ci_lo"], r["ci_hi"]]
            attribution.append(row)
    return {"head_to_head": head, "attribution": attribution}


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def _plot(path: Path, attribution: list[dict[str, Any]]) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    labels = [f"{r['planner']}\n{r['sensors']}" for r in attribution]
    bottom = np.zeros(len(attribution))
    for c in CLASSES:
        vals = np.array([100.0 * r[f"n_{c}"] / r["runs"] for r in attribution])
        ax.bar(labels, vals, bottom=bottom, label=c)
        bottom += vals
    ax.set_ylabel("collisions [% of encounters]")
    ax.set_title("Collisions with sensors, by cause")
    ax.legend()
    ax.grid(True, axis="y", alpha=0.3)
    ax.tick_params(axis="x", labelsize=7)
    return save_figure(fig, path)


def run(out_dir: str | Path, quick: bool = False, seed: int = 0, workers: int = 2, encounters: int | None = None,
        planners: tuple[str, ...] = PLANNERS, conditions: tuple[str, ...] = ("perfect",)) -> dict[str, Any]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    conditions = tuple(dict.fromkeys(conditions))
    for c in conditions:
        condition(c)
    n = encounters if encounters is not None else (6 if quick else 200)
    base = ch8.QUICK if quick else ch8.StudyConfig()
    cfg = ch8.StudyConfig(n_scenarios=n, population_size=base.population_size, generations=base.generations,
                          duration_s=base.duration_s, time_to_cpa_max_s=base.time_to_cpa_max_s,
                          n_obstacles_max=base.n_obstacles_max, workers=workers)
    scenarios = ch8.scenarios(cfg, seed)
    flights, avoid_runs = plan_runs(scenarios, planners, conditions)
    backend = "process" if workers > 1 else "serial"
    print(f"attribution: {n} encounters x {len(planners)} avoiders x {len(conditions)} conditions: {len(flights)} "
          f"flights, {len(avoid_runs)} avoidability searches -> {out}")
    run_sweep(avoid_runs, AVOID_FN, out / "avoidability.jsonl", backend=backend, workers=workers)
    base = baseline_flights(scenarios, conditions) if len(conditions) > 1 else []
    run_sweep(flights + base, RUN_FN, out / "encounters.jsonl", backend=backend, workers=workers)
    avoid = [rec["result"] for rec in ordered_results(avoid_runs, out / "avoidability.jsonl")]
    flown = ordered_results(flights, out / "encounters.jsonl")
    if len(flown) != len(flights) or len(avoid) != len(avoid_runs):
        raise RuntimeError(f"attribution: runs missing from {out}")
    figs: dict[str, Any] = {"head_to_head": [], "attribution": []}
    for cond in conditions:
        sel = [(r, rec) for r, rec in zip(flights, flown) if condition_of(r) == cond]
        part = analyse([r for r, _ in sel], [rec for _, rec in sel], avoid, planners)
        for key in ("head_to_head", "attribution"):
            figs[key] += [{"condition": cond, **row} for row in part[key]]
    figs["conditions"] = list(conditions)
    figs["no_avoidance"] = []
    for level in dict.fromkeys(r.label["baseline"] for r in base):
        ms = [_metrics(rec) for r, rec in zip(base, ordered_results(base, out / "encounters.jsonl"))
              if r.label["baseline"] == level]
        figs["no_avoidance"].append({"turbulence": level, **_rate(sum(bool(m["collision"]) for m in ms), len(ms))})
    figs["encounters"] = n
    figs["unavoidable_at_t0"] = _rate(sum(not a["avoidable"] for a in avoid), n)
    figs["latest_decision_s_median"] = float(np.nanmedian([a["latest_decision_s"] for a in avoid
                                                           if math.isfinite(a["latest_decision_s"])] or [math.nan]))
    checks = _checks(figs, planners)
    write_csv(out / "head_to_head.csv", [{**h, "collision_ci": "", **{"ci_lo": h["collision_ci"][0],
                                                                        "ci_hi": h["collision_ci"][1]}}
                                         for h in figs["head_to_head"]])
    write_csv(out / "attribution.csv", figs["attribution"],
              ["condition", "planner", "sensors", "runs", "collisions", *(f"n_{c}" for c in CLASSES)])
    _plot(out / "attribution.png", [r for r in figs["attribution"] if r["condition"] == conditions[0]])
    if len(conditions) > 1:
        _plot_conditions(out / "attribution_conditions.png", figs["head_to_head"], conditions)
    _report(out, figs)
    write_results(out, "attribution", {"seed": seed, "quick": quick, "encounters": n, "planners": list(planners),
                                       "conditions": list(conditions), "sensor_sets": SENSOR_SETS}, figs, checks)
    return {"figures": figs, "checks": [c.as_dict() for c in checks if not c.finding],
            "findings": [c.as_dict() for c in checks if c.finding]}


def _checks(figs: dict[str, Any], planners: tuple[str, ...]) -> list[Check]:
    """Every collision classified once (per condition); the issue's findings (perfect), and per other
    condition the sensed collisions beside the perfect ones."""
    checks = []
    heads = {(h["condition"], h["planner"], h["sensors"], h["mode"]): h for h in figs["head_to_head"]}
    for row in figs["attribution"]:
        sensed = heads[(row["condition"], row["planner"], row["sensors"], "sensors")]
        where = "" if row["condition"] == "perfect" else f" ({row['condition']})"
        checks.append(Check(f"{row['planner']} with {row['sensors']}{where}: every collision classified once",
                            sum(row[f"n_{c}"] for c in CLASSES), f"= {sensed['collisions']} collisions", "",
                            sum(row[f"n_{c}"] for c in CLASSES) == sensed["collisions"]))
    if "perfect" in figs["conditions"] and "predictive" in planners:
        o = heads[("perfect", "predictive", "oracle", "oracle")]
        checks.append(Finding("predictive with oracle perception: collision rate", 100 * o["collision_rate"],
                              "<= 1 %", "%", o["collision_rate"] <= 0.01))
        if "potential_field" in planners:
            a, b = heads[("perfect", "predictive", "radar", "sensors")], heads[("perfect", "potential_field", "radar",
                                                                                 "sensors")]
            checks.append(Finding("one radar: predictive collisions vs potential_field's", a["collisions"],
                                  f"< {b['collisions']}", "", a["collisions"] < b["collisions"]))
    for cond in figs["conditions"]:
        if cond == "perfect" or "perfect" not in figs["conditions"]:
            continue
        for planner in planners:
            for sensors in SENSOR_SETS:
                a, b = heads[(cond, planner, sensors, "sensors")], heads[("perfect", planner, sensors, "sensors")]
                checks.append(Finding(f"{condition(cond).label}: {planner} with {sensors}, collisions within the "
                                      "perfect case's 95 % interval", a["collisions"],
                                      f"<= {math.floor(b['collision_ci'][1] * b['runs'])}", "",
                                      a["collision_rate"] <= b["collision_ci"][1]))
    return checks


def _plot_conditions(path: Path, head: list[dict[str, Any]], conditions: tuple[str, ...]) -> Path:
    """Sensed collision rates with their Wilson intervals, per avoider and sensor set, one bar per condition."""
    plt = pyplot()
    rows = [h for h in head if h["mode"] == "sensors"]
    groups = list(dict.fromkeys((h["planner"], h["sensors"]) for h in rows))
    fig, ax = plt.subplots(figsize=(8.5, 4.4))
    width = 0.8 / len(conditions)
    x = np.arange(len(groups))
    for k, cond in enumerate(conditions):
        sel = {(h["planner"], h["sensors"]): h for h in rows if h["condition"] == cond}
        y = np.array([100 * sel[g]["collision_rate"] for g in groups])
        lo = np.array([100 * sel[g]["collision_ci"][0] for g in groups])
        hi = np.array([100 * sel[g]["collision_ci"][1] for g in groups])
        ax.bar(x + (k - (len(conditions) - 1) / 2) * width, y, width, yerr=[y - lo, hi - y], capsize=2, label=cond)
    ax.set_xticks(x, [f"{p}\n{s}" for p, s in groups], fontsize=7)
    ax.set_ylabel("collisions [% of encounters], 95 % CI")
    ax.set_title("Collisions with sensors, by sensing and air condition")
    ax.legend(fontsize=7)
    ax.grid(True, axis="y", alpha=0.3)
    return save_figure(fig, path)


def _report(out: Path, figs: dict[str, Any]) -> None:
    multi = len(figs["conditions"]) > 1
    cond = (lambda r: {"condition": r["condition"]}) if multi else (lambda r: {})  # noqa: E731
    head = [{**cond(h), "avoider": h["planner"], "perception": h["perception"], "collisions": f"{h['collisions']}/{h['runs']}",
             "rate %": f"{_pct(h['collision_rate'])} [{_pct(h['collision_ci'][0])}, {_pct(h['collision_ci'][1])}]",
             "close calls %": f"{_pct(h['close_call_rate'])} [{_pct(h['close_call_ci'][0])}, "
                              f"{_pct(h['close_call_ci'][1])}]",
             "path dev. m": h["mean_path_deviation_m"], "return s": h["mean_time_to_return_s"]}
            for h in figs["head_to_head"]]
    att = [{**cond(r), "avoider": r["planner"], "sensors": r["sensors"], "collisions": f"{r['collisions']}/{r['runs']}",
            **{c: f"{r[f'n_{c}']} [{_pct(r[f'n_{c}_ci'][0])}, {_pct(r[f'n_{c}_ci'][1])} %]" for c in CLASSES}}
           for r in figs["attribution"]]
    u = figs["unavoidable_at_t0"]
    text = (f"# Attribution of failures and avoiders head to head\n\n{figs['encounters']} chapter-8 encounters; "
            f"unavoidable from t = 0: {u['k']}/{u['n']} [{_pct(u['ci_lo'])}, {_pct(u['ci_hi'])} %]; median latest "
            f"workable decision {figs['latest_decision_s_median']:.2f} s after the start.\n\n## Head to head "
            f"(95 % Wilson intervals)\n\n{markdown_table(head)}\n\n## Collisions with sensors, by cause\n\n"
            f"{markdown_table(att)}\n\n![attribution](attribution.png)\n")
    if multi:
        none = [{"turbulence": b["turbulence"], "collisions without avoidance": f"{b['k']}/{b['n']}",
                 "rate %": f"{_pct(b['rate'])} [{_pct(b['ci_lo'])}, {_pct(b['ci_hi'])}]"} for b in figs["no_avoidance"]]
        text += ("\n## By condition\n\n" + "\n".join(f"- `{c}`: {condition(c).label}" for c in figs["conditions"])
                 + "\n\n![collisions by condition](attribution_conditions.png)\n\n"
                 "The same encounters without avoidance (planner none), per turbulence level:\n\n"
                 + markdown_table(none) + "\n")
    (out / "report.md").write_text(text)


def main(argv: list[str] | None = None) -> int:
    p = study_parser("python -m experiments.attribution", __doc__.splitlines()[0],
                     quick="6 encounters, short flights", workers=True)
    p.add_argument("--encounters", type=int, default=None, help="encounter count (default 200; quick 6)")
    p.add_argument("--planners", default=",".join(PLANNERS), help="comma-separated [planner] kinds")
    p.add_argument("--conditions", type=parse_conditions, default=("perfect",),
                   help=f"comma-separated sensing/air conditions, of {', '.join(CONDITIONS)} (default perfect)")
    a = p.parse_args(argv)
    res = run(a.out, a.quick, a.seed, a.workers, a.encounters, tuple(x for x in a.planners.split(",") if x),
              a.conditions)
    return finish(res, a.out)


if __name__ == "__main__":
    raise SystemExit(main())
