"""Do the fits the avoider uses hold the obstacle? The points and the rays fitter in the closed loop (issue 19).

    python -m experiments.loop_fit_safety --out DIR [--quick] [--seed N] [--encounters N]

Every encounter is flown twice on the same seeds (those of its ``"points"``
scenario: the same noise draws), ``[shape_fitting] fitter = "points"`` (the
thesis's, the default until issue 19: ``fit_superellipsoid`` of each track's returns) and
``"rays"`` (``uavsim.encounter.ray_fitting``: the beam sensors' rays as
cast, hits and misses, with the safe fitter ``sensors.shapes.safe_fit``),
same seeds, same everything else. Encounter sets:

- ``shipped``: the four shipped scenarios (``uavsim/scenarios``) as shipped;
- ``shipped_lidar``: the same with the thesis lidar (``lw20c_lidar_thesis``:
  70 deg, 50 sweeps/s) added in the nose;
- ``ch8_radar_lasers``: ``--encounters`` of the chapter-8 study's random
  imminent-collision encounters (``experiments.sensor_orientation.scenarios``)
  with the attribution study's radar + two lasers at +-30 deg;
- ``ch8_radar_lidar``: the same encounters with the radar and the thesis
  lidar in the nose.

Each distinct fit the planner is given (``ClosedLoop.fit_log``; used from
then on, until the next one; with ``"rays"`` the safe fits and, for tracks
without one, the point fits) is scored against the true obstacle
nearest its centre at the fit's time: **coverage** = share of the true
solid's volume inside the fitted shape (Monte Carlo, ``SAMPLES`` points
uniform in the true solid, a seed per fit from the run's seed), and
**planner coverage** = the share inside the sphere the planner is given
(the fit's centre, radius max(bounding radius, ``prior_radius_m``)). A fit
whose centre lies farther than ``SPURIOUS_M`` from every true surface is
counted as spurious (a false track's) and not scored. Per set and fitter:
coverage min / median / share >= 0.95 (Wilson 95 %) over all fits used and
over the safe (ray) fits alone, the same for the planner's sphere, collisions, safety-zone (R_s) breaches (a collision or a
close call), and CPU seconds per encounter (the whole run, the points
fitter's in the same run as the reference) with the fitting stage's time.

Each ray fit is put in one of three cases, so that a share short of 0.95
says what is inherent to the data and what is the fitter's error (per set:
count, share with coverage >= 0.95, Wilson 95 %, planner sphere's share):
**association** (more than ``ASSOCIATION_SHARE`` of the hits it was given,
moved to the fit time, lie off the true solid by more than 3 x its range
sigma + ``ASSOCIATION_SLACK_M``: rays of another obstacle, or moved with a
wrong track velocity), else **unbounded** (some semi-axis the data bound
only by the obstacle class's size prior or the size bound: the rays cannot
say where the obstacle ends), else **bounded** (every axis observed or
bounded by the free space the rays crossed). ``ray_fits_own_hits_out``
counts the ray fits whose safe shape lets out more than 1 - ``OWN_HITS_MIN``
of their own hits by more than 3 sigma (``own_hits_held``): a fitter error
whatever the case. The planner sphere's share is given with its Wilson 95 %
interval over the ray fits of a set (``ray_planner_*``), over all fits used
(``planner_lo`` / ``planner_hi``) and per case (``<case>_planner_*``), and
pooled over the sets as a finding (target >= 0.95); ``ray_fits_motion``
counts the ray fits whose sphere carries a motion error
(``RayFit.motion_m`` > 0: a track velocity the rays cannot credit).
"""

from __future__ import annotations

import copy
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from experiments import sensor_orientation as ch8
from experiments.attribution import SENSOR_SETS
from experiments.intervals import wilson
from experiments.report import Report, markdown_table, study_parser, write_csv
from experiments.results import Check, Finding, write_results
from uavsim.encounter.closed_loop import build, flight_metrics
from uavsim.encounter.scenario import load_scenario, scenario_from_dict, scenario_to_dict, seed_sequence
from uavsim.flight.runner import SimulationError
from uavsim.world.obstacles import Shape

SHIPPED = ("head_on", "angled_30", "standard", "random_5")
SCENARIOS_DIR = Path(__file__).resolve().parents[1] / "uavsim" / "scenarios"
FITTERS = ("points", "rays")
SAMPLES = 4000
SPURIOUS_M = 10.0
ASSOCIATION_SHARE = 0.1  # a ray fit with more of its hits off the true solid is an association error
ASSOCIATION_SLACK_M = 0.3  # ... off by more than 3 x its range sigma + this [m]
CAUSES = ("bounded", "unbounded", "association")
OWN_HITS_MIN = 0.9  # a ray fit holding less of its own hits (own_hits_held) is counted in ray_fits_own_hits_out
LIDAR = {"name": "lidar_nose", "preset": "lw20c_lidar_thesis", "mount": "lidar_nose"}


def true_interior(obstacle, t_s: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """n world points uniform in a true obstacle's solid at t_s (every ``uavsim.world.obstacles`` shape)."""
    s = obstacle.size_m
    if obstacle.shape is Shape.BOX or obstacle.shape is Shape.CYLINDER:
        box = np.array(s if obstacle.shape is Shape.BOX else (s[0], s[0], s[1]), dtype=float)
        out = np.empty((0, 3))
        while len(out) < n:
            loc = rng.uniform(-1.0, 1.0, (2 * n, 3)) * box
            if obstacle.shape is Shape.CYLINDER:
                loc = loc[np.hypot(loc[:, 0], loc[:, 1]) <= s[0]]
            out = np.vstack([out, loc])
        c, sn = math.cos(obstacle.yaw_rad), math.sin(obstacle.yaw_rad)
        rot = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
        return out[:n] @ rot.T + np.asarray(obstacle.position_at(t_s), dtype=float)
    from sensors.shapes.scoring import sample_interior
    return sample_interior(obstacle.superellipsoid(t_s), n, rng)


def outside_distance(obstacle, t_s: float, points: np.ndarray, interior: np.ndarray) -> np.ndarray:
    """Distance [m] of each point outside the true solid at t_s (0 inside): exact for boxes, cylinders and
    spheres; for ellipsoids and superellipsoids the distance to the nearest of ``interior`` (samples of the
    solid: an upper bound, by about the samples' spacing)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3) - np.asarray(obstacle.position_at(t_s), dtype=float)
    s = obstacle.size_m
    if obstacle.shape is Shape.SPHERE:
        return np.maximum(np.linalg.norm(p, axis=1) - s[0], 0.0)
    if obstacle.shape is Shape.BOX or obstacle.shape is Shape.CYLINDER:
        c, sn = math.cos(obstacle.yaw_rad), math.sin(obstacle.yaw_rad)
        loc = p @ np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
        if obstacle.shape is Shape.BOX:
            return np.linalg.norm(np.maximum(np.abs(loc) - np.asarray(s, dtype=float), 0.0), axis=1)
        return np.hypot(np.maximum(np.hypot(loc[:, 0], loc[:, 1]) - s[0], 0.0), np.maximum(np.abs(loc[:, 2]) - s[1], 0.0))
    from scipy.spatial import cKDTree
    inside = obstacle.superellipsoid(t_s).contains(np.asarray(points, dtype=float).reshape(-1, 3))
    return np.where(inside, 0.0, cKDTree(interior).query(np.asarray(points, dtype=float).reshape(-1, 3))[0])


def fit_cause(fit, obstacle, t_s: float, interior: np.ndarray) -> tuple[str, float]:
    """A ray fit's case (module docstring): ``"association"`` if more than ``ASSOCIATION_SHARE`` of its hits,
    moved to the fit time, lie outside the true solid by more than 3 x the fit's range sigma +
    ``ASSOCIATION_SLACK_M`` (the fitter was given rays of another obstacle or moved with a wrong velocity);
    else ``"unbounded"`` if the data bound some semi-axis only by the class prior or the size bound (status
    "unbounded", or "bounded" by the "prior"); else ``"bounded"`` (every axis observed or bounded by free
    space: a fit short of the obstacle is then the fitter's error). Returns (case, share of hits off)."""
    hits = getattr(fit, "hits_m", None)
    off = math.nan
    if hits is not None and len(hits):
        d = outside_distance(obstacle, t_s, hits, interior)
        off = float(np.mean(d > 3.0 * fit.range_sigma_m + ASSOCIATION_SLACK_M))
        if off > ASSOCIATION_SHARE:
            return "association", off
    if any(a.status == "unbounded" or a.source in ("prior", "size bound") for a in fit.safe.axes):
        return "unbounded", off
    return "bounded", off


def own_hits_held(fit) -> float:
    """Share of a ray fit's own hits (``hits_m``) inside its safe shape once pulled 3 x its range sigma towards
    the shape's centre (a shape that lets its own returns out by more than the noise cannot hold the obstacle
    they lie on: the fitter's error, whatever the data); nan for a point fit."""
    hits = getattr(fit, "hits_m", None)
    if hits is None or not len(hits) or not hasattr(fit, "safe"):
        return math.nan
    c = np.asarray(fit.shape.center_m, dtype=float)
    d = hits - c
    n = np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    return float(np.mean(fit.shape.contains(c + d * np.maximum(1.0 - 3.0 * fit.range_sigma_m / n, 0.0))))


def score_fits(world, fit_log, prior_radius_m: float, seed: np.random.SeedSequence) -> list[dict[str, Any]]:
    """Coverage of the true obstacle by each distinct fit of ``fit_log`` (see the module docstring)."""
    rows, seen = [], set()
    for t_s, track_id, fit in fit_log:
        if id(fit) in seen:
            continue   # one cluster fit given to several tracks is scored once
        seen.add(id(fit))
        c = np.asarray(fit.center_m, dtype=float)
        gaps = [float(np.linalg.norm(np.asarray(o.position_at(t_s)) - c)) - o.bounding_radius_m
                for o in world.obstacles]
        if not gaps or min(gaps) > SPURIOUS_M:
            rows.append({"t_s": t_s, "track_id": track_id, "spurious": True,
                         "kind": "rays" if hasattr(fit, "safe") else "points"})
            continue
        i = int(np.argmin(gaps))
        rng = np.random.default_rng(seed.spawn(1)[0])
        pts = true_interior(world.obstacles[i], t_s, SAMPLES, rng)
        radius = max(float(fit.bounding_radius_m), prior_radius_m)
        cause, off = fit_cause(fit, world.obstacles[i], t_s, pts) if hasattr(fit, "safe") else ("points", math.nan)
        rows.append({"cause": cause, "hits_off_share": off, "own_hits_held": own_hits_held(fit),"t_s": t_s, "track_id": track_id, "spurious": False, "obstacle": i,
                     "kind": "rays" if hasattr(fit, "safe") else "points",
                     "coverage": float(np.mean(fit.shape.contains(pts))),
                     "planner_coverage": float(np.mean(np.linalg.norm(pts - c, axis=1) <= radius)),
                     "bounding_radius_m": float(fit.bounding_radius_m), "true_radius_m": world.obstacles[i].bounding_radius_m,
                     "n_hits": getattr(fit, "n_hits", -1), "n_misses": getattr(fit, "n_misses", -1),
                     "motion_m": float(getattr(fit, "motion_m", 0.0))})
    return rows


def fly(config: dict[str, Any], fitter: str, seed: np.random.SeedSequence) -> dict[str, Any]:
    """One encounter with ``fitter``: metrics, CPU time and the scored fits. Both fitters fly on the seeds of
    the ``"points"`` scenario (the same noise draws: ``"rays"`` alone would change the config hash)."""
    cfg = copy.deepcopy(config)
    cfg.setdefault("shape_fitting", {})["fitter"] = "points"
    run_seeds = seed_sequence(scenario_from_dict(cfg, check_airframe=False))
    cfg["shape_fitting"]["fitter"] = fitter
    s = scenario_from_dict(cfg, check_airframe=False)
    world, runner, loop, timer = build(s, run_seeds)
    c0 = time.process_time()
    terminated = None
    try:
        runner.run(s.duration_s)
    except SimulationError as exc:
        terminated = str(exc)
    cpu = time.process_time() - c0
    m = flight_metrics(s, world, runner.log.as_dict(), loop)
    fits = score_fits(world, loop.fit_log, s.shape_fitting.prior_radius_m, seed)
    return {"collision": bool(m.collision), "breach": bool(m.collision or m.close_call),
            "min_separation_m": float(m.min_separation_m), "cpu_s": cpu,
            "fitting_s": float(timer.seconds.get("fitting", 0.0)), "n_bad_fits": loop.n_bad_fits + (loop.rays.n_bad_fits if loop.rays else 0),
            "terminated": terminated, "fits": fits}


def encounter_sets(quick: bool, seed: int, n: int) -> dict[str, list[dict[str, Any]]]:
    """The four encounter sets (module docstring) as plain scenario data."""
    shipped = [scenario_to_dict(load_scenario(SCENARIOS_DIR / f"{k}.toml", check_airframe=False))
               for k in (SHIPPED[:2] if quick else SHIPPED)]
    cfg = ch8.StudyConfig(n_scenarios=n)
    base = ch8.scenarios(cfg, seed)
    lasers = []
    lidar = []
    for sc in base:
        a = copy.deepcopy(sc)
        a["sensors"] = copy.deepcopy(SENSOR_SETS["radar_lasers"])
        lasers.append(a)
        b = copy.deepcopy(sc)
        b["sensors"] = copy.deepcopy(SENSOR_SETS["radar"]) + [dict(LIDAR)]
        lidar.append(b)
    shipped_lidar = []
    for sc in shipped:
        b = copy.deepcopy(sc)
        b["sensors"] = b["sensors"] + [dict(LIDAR)]
        shipped_lidar.append(b)
    return {"shipped": shipped, "shipped_lidar": shipped_lidar, "ch8_radar_lasers": lasers, "ch8_radar_lidar": lidar}


def summarise(flights: list[dict[str, Any]], **labels) -> dict[str, Any]:
    """One row per (set, fitter)."""
    fits = [f for fl in flights for f in fl["fits"] if not f["spurious"]]
    cov = np.array([f["coverage"] for f in fits])
    pc = np.array([f["planner_coverage"] for f in fits])
    n = len(fits)
    k, kp = int(np.sum(cov >= 0.95)), int(np.sum(pc >= 0.95))
    cpu = np.array([fl["cpu_s"] for fl in flights])
    rc = np.array([f["coverage"] for f in fits if f["kind"] == "rays"])
    kr = int(np.sum(rc >= 0.95))
    row = {**labels, "encounters": len(flights), "fits": n, "ray_fits": len(rc),
           "spurious_fits": sum(f["spurious"] for fl in flights for f in fl["fits"]),
           "coverage_min": float(cov.min()) if n else math.nan,
           "coverage_median": float(np.median(cov)) if n else math.nan,
           "share_coverage_ge_0.95": k / n if n else math.nan,
           "share_lo": wilson(k, n)[0] if n else math.nan, "share_hi": wilson(k, n)[1] if n else math.nan,
           "ray_coverage_min": float(rc.min()) if len(rc) else math.nan,
           "ray_share_ge_0.95": kr / len(rc) if len(rc) else math.nan,
           "ray_share_lo": wilson(kr, len(rc))[0] if len(rc) else math.nan,
           "ray_share_hi": wilson(kr, len(rc))[1] if len(rc) else math.nan,
           "planner_coverage_min": float(pc.min()) if n else math.nan,
           "planner_share_ge_0.95": kp / n if n else math.nan,
           "collisions": sum(fl["collision"] for fl in flights), "rs_breaches": sum(fl["breach"] for fl in flights),
           "cpu_s_mean": float(cpu.mean()), "cpu_s_median": float(np.median(cpu)),
           "fitting_s_mean": float(np.mean([fl["fitting_s"] for fl in flights])),
           "bad_fits": sum(fl["n_bad_fits"] for fl in flights)}
    row["ray_fits_own_hits_out"] = sum(f.get("own_hits_held", 1.0) < OWN_HITS_MIN for f in fits if f["kind"] == "rays")
    row.update(_planner_row("ray", [f for f in fits if f["kind"] == "rays"]))
    row.update({k.replace("ray_", "", 1): v for k, v in _planner_row("ray", fits).items() if k.endswith(("_lo", "_hi"))})
    row["ray_fits_motion"] = sum(f.get("motion_m", 0.0) > 0.0 for f in fits if f["kind"] == "rays")
    for cause in CAUSES:   # the ray fits by case (module docstring): held share and its Wilson interval
        sub = [f for f in fits if f.get("cause") == cause]
        k = sum(f["coverage"] >= 0.95 for f in sub)
        kp = sum(f["planner_coverage"] >= 0.95 for f in sub)
        lo, hi = wilson(k, len(sub)) if sub else (math.nan, math.nan)
        row.update({f"{cause}_fits": len(sub), f"{cause}_held": k,
                    f"{cause}_share": k / len(sub) if sub else math.nan, f"{cause}_lo": lo, f"{cause}_hi": hi,
                    f"{cause}_planner_share": kp / len(sub) if sub else math.nan})
        row.update({k2: v for k2, v in _planner_row(cause, sub).items() if not k2.endswith("_share")})
    return row


def _planner_row(prefix: str, fits: list[dict[str, Any]]) -> dict[str, Any]:
    """How many of ``fits`` the planner's sphere holds (coverage >= 0.95), their share and its Wilson 95 %."""
    k = sum(f["planner_coverage"] >= 0.95 for f in fits)
    lo, hi = wilson(k, len(fits)) if fits else (math.nan, math.nan)
    return {f"{prefix}_planner_held": k, f"{prefix}_planner_share": k / len(fits) if fits else math.nan,
            f"{prefix}_planner_lo": lo, f"{prefix}_planner_hi": hi}


def run(out_dir: str | Path, quick: bool = False, seed: int = 0, encounters: int = 10) -> dict[str, Any]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n = 2 if quick else encounters
    sets = encounter_sets(quick, seed, n)
    root = np.random.SeedSequence(seed)
    rows, flights_csv, same = [], [], []
    for si, (set_name, configs) in enumerate(sets.items()):
        per = {f: [] for f in FITTERS}
        for e, config in enumerate(configs):
            for fitter in FITTERS:
                # the scoring's Monte Carlo seed: one per (set, encounter), the same for both fitters
                fl = fly(config, fitter, np.random.SeedSequence(root.entropy, spawn_key=(si, e)))
                per[fitter].append(fl)
                flights_csv.append({"set": set_name, "encounter": config.get("name", e), "fitter": fitter,
                                    **{k: v for k, v in fl.items() if k != "fits"},
                                    "n_fits": len(fl["fits"]),
                                    "coverage_min": min((f["coverage"] for f in fl["fits"] if not f["spurious"]),
                                                        default=math.nan)})
                print(f"{set_name} {e} {fitter}: cpu {fl['cpu_s']:.1f} s, fits {len(fl['fits'])}, "
                      f"collision {fl['collision']}, breach {fl['breach']}", flush=True)
        for a, b in zip(per["points"], per["rays"]):
            if not any(f["kind"] == "rays" for f in b["fits"]):   # no ray fit: the same flight as "points"
                same.append(a["min_separation_m"] == b["min_separation_m"] and a["collision"] == b["collision"])
        for fitter in FITTERS:
            rows.append(summarise(per[fitter], set=set_name, fitter=fitter))
    write_csv(out / "summary.csv", rows)
    write_csv(out / "flights.csv", flights_csv)
    by = {(r["set"], r["fitter"]): r for r in rows}
    checks: list[Check] = []
    for set_name in sets:
        r = by[(set_name, "rays")]
        if r["ray_fits"]:
            checks.append(Finding(f"{set_name}, rays: share of the safe (ray) fits used with coverage >= 0.95",
                                  r["ray_share_ge_0.95"], ">= 0.95", "-", r["ray_share_ge_0.95"] >= 0.95))
        p = by[(set_name, "points")]
        checks.append(Finding(f"{set_name}: R_s breaches, rays vs points", r["rs_breaches"],
                              f"<= {p['rs_breaches']} (points)", "encounters", r["rs_breaches"] <= p["rs_breaches"]))
    held = sum(by[(n, "rays")]["ray_planner_held"] for n in sets)
    total = sum(by[(n, "rays")]["ray_fits"] for n in sets)
    if total:
        checks.append(Finding("rays, all sets: share of the ray fits whose planner sphere holds the obstacle "
                              "(coverage >= 0.95)", held / total, ">= 0.95", "-", held / total >= 0.95))
    checks.append(Check("a rays flight without a ray fit is its points flight (same seeds; the miss sinks draw "
                        "nothing)", float(sum(same)), f"= {len(same)}", "flights", all(same)))
    checks.append(Check("every flight scored with both fitters", float(len(flights_csv)),
                        f"= {2 * sum(len(c) for c in sets.values())}", "flights",
                        len(flights_csv) == 2 * sum(len(c) for c in sets.values())))
    figures = {"summary": rows}
    write_results(out, "loop_fit_safety", {"seed": seed, "quick": quick, "encounters": n, "samples": SAMPLES,
                                           "spurious_m": SPURIOUS_M, "lidar": LIDAR}, figures, checks)
    rep = Report("Safe fits in the closed loop: points vs rays")
    rep.paragraph(__doc__.split("\n\n", 1)[1])
    cols = ["set", "fitter", "encounters", "fits", "spurious_fits", "coverage_min", "coverage_median",
            "share_coverage_ge_0.95", "share_lo", "share_hi", "ray_fits", "ray_coverage_min", "ray_share_ge_0.95",
            "ray_share_lo", "ray_share_hi", "planner_coverage_min", "planner_share_ge_0.95",
            "collisions", "rs_breaches", "cpu_s_mean", "fitting_s_mean"]
    rep.table(rows, cols, caption="Per encounter set and fitter (coverage: of the true volume by each distinct fit "
              "the loop stored; planner: by the sphere the planner is given)")
    cause_cols = (["set", "fitter", "ray_fits", "ray_fits_own_hits_out", "ray_fits_motion", "ray_planner_share",
                   "ray_planner_lo", "ray_planner_hi"]
                  + [f"{c}_{x}" for c in CAUSES for x in ("fits", "share", "lo", "hi", "planner_share", "planner_lo",
                                                          "planner_hi")])
    rep.table([r for r in rows if r["fitter"] == "rays"], cause_cols,
              caption="The ray fits by case: bounded (every axis observed or bounded by free space: a miss is the "
              "fitter's error), unbounded (an axis the data bound only by the class prior: inherent to the data), "
              "association (the hits given were not the obstacle's at the fit time); share with coverage >= 0.95, "
              "Wilson 95 %, and the planner sphere's share with its Wilson 95 %; ray_fits_motion: fits whose "
              "planner sphere carries a motion error (RayFit.motion_m > 0)")
    rep.checks(checks)
    rep.write(out)
    return {"summary": rows, "checks": [c.__dict__ for c in checks if not c.finding],
            "findings": [{"name": c.name, "value": c.value, "target": c.target, "unit": c.unit, "agrees": c.passed}
                         for c in checks if c.finding]}


def main(argv: list[str] | None = None) -> int:
    from experiments.report import finish

    ap = study_parser("python -m experiments.loop_fit_safety", __doc__.split("\n", 1)[0])
    ap.add_argument("--encounters", type=int, default=10, help="chapter-8 encounters per sensor set (default 10)")
    args = ap.parse_args(argv)
    res = run(args.out, quick=args.quick, seed=args.seed, encounters=args.encounters)
    print(markdown_table(res["summary"], ["set", "fitter", "fits", "coverage_min", "share_coverage_ge_0.95",
                                          "ray_fits", "ray_coverage_min", "ray_share_ge_0.95",
                                          "planner_coverage_min", "collisions", "rs_breaches", "cpu_s_mean"]))
    print(markdown_table([r for r in res["summary"] if r["fitter"] == "rays"],
                         ["set", "ray_fits", "ray_fits_own_hits_out"] + [f"{c}_{x}" for c in CAUSES for x in ("fits", "share", "lo", "hi")]))
    print(markdown_table([r for r in res["summary"] if r["fitter"] == "rays"],
                         ["set", "ray_fits", "ray_fits_motion", "ray_planner_share", "ray_planner_lo", "ray_planner_hi",
                          "planner_share_ge_0.95", "planner_lo", "planner_hi"]
                         + [f"{c}_planner_{x}" for c in CAUSES for x in ("held", "share", "lo", "hi")]))
    return finish(res, args.out)


if __name__ == "__main__":
    raise SystemExit(main())
