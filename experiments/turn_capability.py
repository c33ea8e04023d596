"""Thesis 7.2 in 3-D: the smallest bank limit that avoids the head-on case, against speed.

``python -m experiments.turn_capability --out DIR [--quick]``

The thesis (7.2, Fig. 7.2, Table 7.1) lowered the maximum angular velocity
of its 2-D point until the head-on avoidance breached R_s, for 8-15 m/s,
and converted the result to a roll angle with eq. 7.1,
tan(phi) = omega V / g. Here the aircraft can only turn by banking, so the
searched quantity is the bank limit itself (``aircraft.bank_max_deg``, the
autopilot's and the planner's limit), found by bisection; its equivalent
turn rate omega = g tan(phi) / V is set beside Table 7.1's omega.

Set-up (7.2): obstacle a 2 m sphere flying head-on at the aircraft's own
speed; radar ``usharp_patch`` (50 deg, 120 m) in the nose; the obstacle
starts 150 m ahead (beyond the radar's range). Success = no breach of
R_s = 4 m about the obstacle centre (safety margin 2 m about its surface;
7.2's "safety radius of 2 m" read as the margin, see
``experiments.thesis_tables.SECTION_7_2``) and no collision (collision
margin: half the span). Three columns:

- thesis 2-D: Table 7.1;
- point-mass with bank limit: the planner's commands flown by
  ``planners.pointmass`` (``experiments.benchmark_planner.fly_encounter``:
  exact obstacle state once it is inside the radar's range and FOV);
- 3-D MuJoCo airframe: ``uavsim.encounter.closed_loop`` closed loop (radar model,
  tracker, shape fitting, planner, autopilot, aerodynamics).

Bisection assumes success is monotone in the bank limit; it is not
guaranteed (the planner's action radius shrinks as the bank limit grows,
``planners.zones.action_radius``), so after the search the study flies
the case again at bank limits above the result, and over a grid of bank
limits (2-60 deg and the stall ceiling) at every speed, and reports every
failure there.

Encounters are cached in ``DIR/encounters.jsonl`` by their full scenario
(``uavsim.sweep``): a rerun flies only what is missing. Delete the folder
to fly again after changing the code.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from experiments import thesis_tables as tt
from experiments.benchmark_planner import EncounterSpec, fly_encounter
from experiments.report import Report, plot_series, study_main, write_csv
from experiments.results import Check, Finding, verdicts, write_results
from uavsim.encounter.generators import head_on
from uavsim.encounter.scenario import load_scenario, scenario_to_dict
from uavsim.paths import scenarios_dir
from uavsim.sweep import RunSpec, ordered_results, run_sweep

RUN_FN = "uavsim.encounter.closed_loop:run_config"
SCENARIOS_DIR = scenarios_dir()
G = tt.G_M_S2
BANK_MIN_DEG = 2.0
BANK_MAX_DEG = 79.0  # the flight core's limit (aircraft.bank_max_deg < 80); lower where the airframe would stall
START_RANGE_M = 150.0
OBSTACLE_RADIUS_M = 2.0
SAFETY_MARGIN_M = 2.0  # R_s = 4 m about the centre of the 2 m sphere
COLLISION_MARGIN_M = 1.9  # half the span of the aerosonde4
ROLL_RATE_LIMIT_DPS = 60.0  # the shipped scenarios' and the point-mass's
GRID_BANKS_DEG = (2.0, 5.0, 10.0, 20.0, 30.0, 45.0, 60.0)  # plus each speed's stall ceiling


@dataclass
class Bisection:
    """Search state for one speed: success known at ``hi``, failure at ``lo``."""

    speed_mps: float
    lo: float
    hi: float
    tol: float
    evaluations: list[tuple[float, bool]] = field(default_factory=list)
    status: str = "searching"  # searching | found | below_range | not_avoidable

    @property
    def done(self) -> bool:
        return self.status != "searching"

    def next_point(self) -> float:
        return 0.5 * (self.lo + self.hi)

    def record(self, bank_deg: float, ok: bool) -> None:
        self.evaluations.append((bank_deg, ok))
        if ok:
            self.hi = bank_deg
        else:
            self.lo = bank_deg
        if self.hi - self.lo <= self.tol:
            self.status = "found"

    @property
    def result_deg(self) -> float:
        """The smallest successful bank limit found (nan if none in range)."""
        return math.nan if self.status == "not_avoidable" else self.hi


def bisect_bank_limits(
    speeds: Sequence[float],
    succeeds: Callable[[list[tuple[float, float]]], list[bool]],
    lo_deg: float = BANK_MIN_DEG,
    hi_deg: float | Sequence[float] = BANK_MAX_DEG,
    tol_deg: float = 0.5,
) -> list[Bisection]:
    """Smallest bank limit with success, per speed, all speeds searched in lock-step.

    ``succeeds([(speed, bank), ...])`` flies a batch and returns one verdict
    each (so a batch can go to a process pool). ``hi_deg`` is one ceiling or
    one per speed. Endpoints first: success at ``lo_deg`` -> status
    ``below_range``; failure at the ceiling -> ``not_avoidable``; otherwise
    bisection until hi - lo <= ``tol_deg``.
    """
    his = [float(hi_deg)] * len(speeds) if isinstance(hi_deg, (int, float)) else [float(h) for h in hi_deg]
    if len(his) != len(speeds):
        raise ValueError(f"bisect_bank_limits.hi_deg = {hi_deg!r}: must be one number or one per speed")
    for h in his:
        if not (0.0 < lo_deg < h):
            raise ValueError(f"bisect_bank_limits lo_deg = {lo_deg!r}, hi_deg = {h!r}: must be 0 < lo < hi")
    if not tol_deg > 0:
        raise ValueError(f"bisect_bank_limits.tol_deg = {tol_deg!r}: must be > 0")
    states = [Bisection(float(v), lo_deg, h, tol_deg) for v, h in zip(speeds, his)]
    ends = succeeds([(s.speed_mps, s.hi) for s in states] + [(s.speed_mps, lo_deg) for s in states])
    n = len(states)
    for s, ok_hi, ok_lo in zip(states, ends[:n], ends[n:]):
        s.evaluations += [(s.hi, ok_hi), (lo_deg, ok_lo)]
        if not ok_hi:
            s.status = "not_avoidable"
        elif ok_lo:
            s.status = "below_range"
            s.hi = lo_deg
    while True:
        active = [s for s in states if not s.done]
        if not active:
            return states
        points = [s.next_point() for s in active]
        for s, b, ok in zip(active, points, succeeds([(s.speed_mps, b) for s, b in zip(active, points)])):
            s.record(b, ok)


def bank_ceiling_deg(speed_mps: float, airframe: str = "aerosonde4") -> float:
    """Largest bank limit the flight core accepts at ``speed_mps``: stall at its load factor.

    The flight core refuses a bank limit whose load factor 1/cos(phi) puts
    the stall speed V_s sqrt(1/cos(phi)) above the airspeed
    (``uavsim.flight.autopilot.flyable_airspeed_band``), so phi <= acos((V_s/V)^2),
    rounded down to 0.1 deg and capped at 79 deg.
    """
    from uavsim.flight.airframe import load_airframe
    from uavsim.flight.autopilot import flyable_airspeed_band

    af = load_airframe(airframe)
    ratio = (af.stall_speed_mps(1.0) / speed_mps) ** 2
    if ratio >= 1.0:
        raise ValueError(f"bank_ceiling_deg.speed_mps = {speed_mps!r}: below the 1-g stall speed of {airframe!r}")
    phi = math.floor(math.degrees(math.acos(ratio)) * 10.0) / 10.0
    phi = min(phi, BANK_MAX_DEG)
    while flyable_airspeed_band(af, math.radians(phi))[0] > speed_mps:
        phi -= 0.1
    return round(phi, 1)


def turn_rate_deg_s(speed_mps: float, bank_deg: float) -> float:
    """Eq. 7.1: omega = g tan(phi) / V, in deg/s (nan for a nan bank)."""
    if not math.isfinite(bank_deg):
        return math.nan
    return tt.turn_rate_from_roll_deg_s(speed_mps, bank_deg)


# --------------------------------------------------------------------------
# The two flyers
# --------------------------------------------------------------------------


def point_mass_separation(speed_mps: float, bank_deg: float) -> dict[str, float]:
    """Head-on of 7.2 flown by the bank-limited point mass: min centre distance and max bank."""
    t_c = START_RANGE_M / (2.0 * speed_mps)
    res = fly_encounter(EncounterSpec(own_speed_mps=speed_mps, obstacle_speed_mps=speed_mps,
                                      initial_range_m=START_RANGE_M, collision_radius_m=OBSTACLE_RADIUS_M,
                                      safety_radius_m=OBSTACLE_RADIUS_M + SAFETY_MARGIN_M,
                                      bank_max_deg=bank_deg, roll_rate_limit_degps=ROLL_RATE_LIMIT_DPS,
                                      duration_s=t_c + 6.0))
    return {"min_separation_m": res.min_separation_m, "max_bank_deg": res.max_bank_deg}


def point_mass_succeeds(batch: list[tuple[float, float]]) -> list[bool]:
    return [point_mass_separation(v, b)["min_separation_m"] > OBSTACLE_RADIUS_M + SAFETY_MARGIN_M for v, b in batch]


def head_on_config(speed_mps: float, bank_deg: float, seed: int = 0) -> dict[str, Any]:
    """The 7.2 head-on as plain scenario data for ``uavsim.encounter.closed_loop`` (``seed``: sensor noise)."""
    base = scenario_to_dict(load_scenario(SCENARIOS_DIR / "head_on.toml", check_airframe=False))
    base = copy.deepcopy(base)
    base["seed"] = int(seed)
    base["shape_fitting"]["fitter"] = "points"   # the thesis's point fits: this study reproduces its method
    base["aircraft"]["airspeed_mps"] = float(speed_mps)
    base["aircraft"]["bank_max_deg"] = round(float(bank_deg), 4)
    base["aircraft"]["roll_rate_limit_dps"] = ROLL_RATE_LIMIT_DPS
    base["zones"] = {"collision_margin_m": COLLISION_MARGIN_M, "safety_margin_m": SAFETY_MARGIN_M,
                     "action_margin_m": 20.0}
    t_c = START_RANGE_M / (2.0 * speed_mps)
    base["duration_s"] = round(t_c + 6.0, 3)
    cfg = head_on(base, range_m=START_RANGE_M, obstacle_speed_mps=float(speed_mps),
                  shape={"kind": "sphere", "radius_m": OBSTACLE_RADIUS_M}, name=f"turn_{speed_mps:g}_{bank_deg:.3f}")
    return cfg


class AirframeFlyer:
    """Flies batches of (speed, bank) head-on cases in 3-D through ``uavsim.sweep``."""

    def __init__(self, out_dir: Path, workers: int, seed: int = 0) -> None:
        self.path = Path(out_dir) / "encounters.jsonl"
        self.workers = workers
        self.seed = seed
        self.metrics: dict[tuple[float, float], dict[str, Any]] = {}
        self.flown = 0
        self.wall_s = 0.0

    def fly(self, batch: list[tuple[float, float]]) -> list[dict[str, Any]]:
        runs = [RunSpec(head_on_config(v, b, self.seed), {"speed_mps": v, "bank_deg": b}) for v, b in batch]
        t0 = time.perf_counter()
        summary = run_sweep(runs, RUN_FN, self.path, backend="process" if self.workers > 1 else "serial",
                            workers=self.workers, progress=False)
        self.wall_s += time.perf_counter() - t0
        self.flown += summary.executed
        recs = ordered_results(runs, self.path)
        out = [r["result"]["metrics"] for r in recs]
        for key, m in zip(batch, out):
            self.metrics[key] = m
        return out

    def succeeds(self, batch: list[tuple[float, float]]) -> list[bool]:
        return [not m["collision"] and not m["close_call"] for m in self.fly(batch)]


# --------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------


def run(out_dir: str | Path, quick: bool = False, seed: int = 0, workers: int = 2) -> dict[str, Any]:
    """Run the study; write results.json, turn_capability.csv, PNG plots and report.md."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    speeds = [8.0, 15.0] if quick else [float(r.speed_m_s) for r in tt.TABLE_7_1]
    tol = 8.0 if quick else 0.5
    t0 = time.perf_counter()
    ceilings = [bank_ceiling_deg(v) for v in speeds]
    pm = bisect_bank_limits(speeds, point_mass_succeeds, hi_deg=ceilings, tol_deg=tol)
    flyer = AirframeFlyer(out, workers, seed)
    air = bisect_bank_limits(speeds, flyer.succeeds, hi_deg=ceilings, tol_deg=tol)
    # monotonicity probe above each 3-D result
    probes: list[tuple[float, float]] = []
    for s in air:
        if math.isfinite(s.result_deg):
            steps = (0.5,) if quick else (0.25, 0.5, 0.75)
            ceiling = ceilings[speeds.index(s.speed_mps)]
            probes += [(s.speed_mps, round(s.result_deg + f * (ceiling - s.result_deg), 3)) for f in steps
                       if ceiling - s.result_deg > 2.0 * tol]
    probe_ok = dict(zip(probes, flyer.succeeds(probes))) if probes else {}
    # the whole picture: success over a grid of bank limits at every speed
    grid_pts = [(v, b) for v, c in zip(speeds, ceilings) for b in sorted({*(g for g in GRID_BANKS_DEG if g < c), c})]
    if quick:
        grid_pts = [(v, b) for v, b in grid_pts if b in (BANK_MIN_DEG, 30.0)]
    grid = []
    for (v, b), m in zip(grid_pts, flyer.fly(grid_pts)):
        pmr = point_mass_separation(v, b)
        grid.append({"speed_m_s": v, "bank_max_deg": b,
                     "airframe_verdict": "collision" if m["collision"] else ("R_s breached" if m["close_call"] else "ok"),
                     "airframe_min_separation_m": m["min_separation_m"],
                     "pointmass_min_centre_distance_m": pmr["min_separation_m"],
                     "pointmass_verdict": "ok" if pmr["min_separation_m"] > OBSTACLE_RADIUS_M + SAFETY_MARGIN_M
                     else "R_s breached"})
    write_csv(out / "bank_grid.csv", grid)
    wall = time.perf_counter() - t0

    thesis = {float(r.speed_m_s): r for r in tt.TABLE_7_1}
    found = {a.speed_mps: a.result_deg for a in air}
    failures_above = sorted({(v, b) for (v, b), ok in probe_ok.items() if not ok} | {
        (g["speed_m_s"], g["bank_max_deg"]) for g in grid
        if g["airframe_verdict"] != "ok" and g["bank_max_deg"] > found[g["speed_m_s"]]})
    rows = []
    for p, a, ceiling in zip(pm, air, ceilings):
        v = p.speed_mps
        th = thesis.get(v)
        m = flyer.metrics.get((v, a.result_deg), {}) if math.isfinite(a.result_deg) else {}
        bad_probes = [b for vv, b in failures_above if vv == v]
        rows.append({
            "speed_m_s": v,
            "thesis_omega_deg_s": None if th is None else th.angular_velocity_deg_s,
            "thesis_roll_deg": None if th is None else th.roll_deg,
            "bank_ceiling_deg": ceiling,
            "pointmass_bank_deg": p.result_deg,
            "pointmass_status": p.status,
            "pointmass_omega_deg_s": turn_rate_deg_s(v, p.result_deg),
            "airframe_bank_deg": a.result_deg,
            "airframe_status": a.status,
            "airframe_omega_deg_s": turn_rate_deg_s(v, a.result_deg),
            "airframe_max_bank_used_deg": m.get("max_bank_deg"),
            "airframe_min_separation_m": m.get("min_separation_m"),
            "airframe_failures_above": ";".join(f"{b:g}" for b in bad_probes),
            "airframe_evaluations": len(a.evaluations),
        })
    write_csv(out / "turn_capability.csv", rows)
    evals = [{"model": name, "speed_m_s": s.speed_mps, "bank_deg": b, "success": ok}
             for name, states in (("pointmass", pm), ("airframe", air)) for s in states for b, ok in s.evaluations]
    evals += [{"model": "airframe_probe", "speed_m_s": v, "bank_deg": b, "success": ok} for (v, b), ok in probe_ok.items()]
    write_csv(out / "bisection_evaluations.csv", evals)

    # equivalent turn rates beside Table 7.1 (Fig. 7.2)
    th_v = [float(r.speed_m_s) for r in tt.TABLE_7_1]
    series = {"thesis 2-D (Table 7.1)": (th_v, [float(r.angular_velocity_deg_s) for r in tt.TABLE_7_1])}
    for label, key in (("point mass, bank limit", "pointmass_omega_deg_s"), ("3-D airframe", "airframe_omega_deg_s")):
        pts = [(r["speed_m_s"], r[key]) for r in rows if r[key] is not None and math.isfinite(r[key])]
        if pts:
            series[label] = ([p[0] for p in pts], [p[1] for p in pts])
    plot_series(out / "turn_rate_vs_speed.png", series, "speed (m/s)", "turn rate needed (deg/s)",
                "Fig. 7.2 in 3-D: least turn rate that avoids the head-on case")
    bank_series = {"thesis 2-D (Table 7.1, eq. 7.1)": (th_v, [r.roll_deg for r in tt.TABLE_7_1])}
    for label, key in (("point mass, bank limit", "pointmass_bank_deg"), ("3-D airframe", "airframe_bank_deg")):
        pts = [(r["speed_m_s"], r[key]) for r in rows if math.isfinite(r[key])]
        if pts:
            bank_series[label] = ([p[0] for p in pts], [p[1] for p in pts])
    plot_series(out / "bank_vs_speed.png", bank_series, "speed (m/s)", "bank limit needed (deg)",
                "Least bank limit that avoids the head-on case")

    checks = [
        Check("Table 7.1 roll angles follow eq. 7.1", max(abs(tt.roll_from_turn_rate_deg(r.speed_m_s,
              r.angular_velocity_deg_s) - r.roll_deg) for r in tt.TABLE_7_1), "<= 0.06", "deg",
              all(abs(tt.roll_from_turn_rate_deg(r.speed_m_s, r.angular_velocity_deg_s) - r.roll_deg) <= 0.06
                  for r in tt.TABLE_7_1)),
        Finding("3-D airframe avoids the head-on case within the flight core's bank limit at every speed",
              sum(1 for a in air if a.status != "not_avoidable"), f"== {len(air)}", "speeds",
              all(a.status != "not_avoidable" for a in air)),
        Check("3-D search bracketed to the tolerance at every speed",
              max((a.hi - a.lo) if a.status == "found" else 0.0 for a in air), f"<= {tol}", "deg",
              all(a.status in ("found", "below_range", "not_avoidable") for a in air)),
        Finding("3-D bank limit needed at or below the thesis's roll angle at every speed",
              max((a.result_deg - thesis[a.speed_mps].roll_deg) for a in air if math.isfinite(a.result_deg)
                  and a.speed_mps in thesis) if any(math.isfinite(a.result_deg) for a in air) else math.nan,
              "<= 0", "deg",
              all(a.result_deg <= thesis[a.speed_mps].roll_deg for a in air
                  if math.isfinite(a.result_deg) and a.speed_mps in thesis)),
        Check("3-D success at every bank limit above the smallest one (probes and grid; bisection assumes it)",
              len(failures_above), "== 0", "failures", not failures_above),
    ]
    figures = {"rows": rows, "grid": grid, "airframe_encounters_flown": flyer.flown, "airframe_sweep_wall_s": flyer.wall_s,
               "wall_s": wall}
    inputs = {"seed": seed, "quick": quick, "speeds_m_s": speeds, "tolerance_deg": tol,
              "bank_range_deg": [BANK_MIN_DEG, BANK_MAX_DEG], "start_range_m": START_RANGE_M,
              "obstacle_radius_m": OBSTACLE_RADIUS_M, "safety_margin_m": SAFETY_MARGIN_M,
              "collision_margin_m": COLLISION_MARGIN_M, "roll_rate_limit_dps": ROLL_RATE_LIMIT_DPS,
              "run_fn": RUN_FN}
    write_results(out, "turn_capability", inputs, figures, checks)
    plot_series(out / "separation_vs_bank.png",
                {f"{v:g} m/s": ([g["bank_max_deg"] for g in grid if g["speed_m_s"] == v],
                                [g["airframe_min_separation_m"] for g in grid if g["speed_m_s"] == v]) for v in speeds},
                "bank limit (deg)", "3-D least separation to the surface (m)",
                f"Head-on in 3-D: separation against bank limit (R_s breached below {SAFETY_MARGIN_M:g} m)")
    _report(out, rows, grid, checks, tol)
    return {"inputs": inputs, "figures": figures, **verdicts(checks)}


def _report(out: Path, rows: list[dict[str, Any]], grid: list[dict[str, Any]], checks: list[Check],
            tol: float) -> None:
    rep = Report("Turn capability against speed (thesis 7.2, Fig. 7.2, Table 7.1) in 3-D")
    rep.paragraph(
        "Head-on: a 2 m sphere at the aircraft's own speed, radar 50 deg / 120 m in the nose, obstacle 150 m "
        f"ahead at t = 0. Success: no breach of R_s = 4 m about the centre (2 m about the surface) and no "
        f"collision. Searched: the least bank limit (bisection, tolerance {tol:g} deg, range "
        f"{BANK_MIN_DEG:g}-{BANK_MAX_DEG:g} deg); its equivalent turn rate is eq. 7.1, omega = g tan(phi) / V."
    )
    rep.table(rows, ["speed_m_s", "thesis_omega_deg_s", "thesis_roll_deg", "bank_ceiling_deg", "pointmass_bank_deg",
                     "pointmass_omega_deg_s", "pointmass_status", "airframe_bank_deg", "airframe_omega_deg_s",
                     "airframe_status", "airframe_max_bank_used_deg", "airframe_min_separation_m",
                     "airframe_failures_above"],
              ["V (m/s)", "thesis omega (deg/s)", "thesis roll (deg)", "stall ceiling (deg)", "point-mass bank (deg)",
               "point-mass omega (deg/s)", "point-mass search", "3-D bank limit (deg)", "3-D omega (deg/s)",
               "3-D search", "3-D max bank used (deg)", "3-D least separation to surface (m)",
               "3-D failures above (deg)"],
              caption="Thesis Table 7.1 beside the point-mass and 3-D results", digits=1)
    rep.image("turn_rate_vs_speed.png", "turn rate needed against speed")
    rep.image("bank_vs_speed.png", "bank limit needed against speed")
    rep.heading("Success over a grid of bank limits")
    rep.paragraph("Bisection assumes that a larger bank limit never hurts. The grid checks it: each cell is the "
                  "3-D verdict and least separation to the obstacle's surface (m) at that bank limit; the point-mass "
                  "verdict is beside it.")
    rep.table(grid, ["speed_m_s", "bank_max_deg", "airframe_verdict", "airframe_min_separation_m",
                     "pointmass_verdict", "pointmass_min_centre_distance_m"],
              ["V (m/s)", "bank limit (deg)", "3-D", "3-D least separation (m)", "point mass",
               "point-mass least centre distance (m)"], digits=2)
    rep.image("separation_vs_bank.png", "separation against bank limit")
    rep.heading("Why the numbers differ")
    rep.bullets([
        "The thesis's 2-D point turned at whatever rate its field asked, and its action radius was fixed; "
        "its least angular velocity therefore measures how late its field started the turn. Here the "
        "planner's action radius grows as the bank limit shrinks (planners.zones.action_radius: roll-in plus "
        "the turn needed to move sideways by R_s), so a gentle bank limit starts the turn earlier.",
        "A larger bank limit is not always safer here: it shrinks the planner's action radius, so the turn "
        "starts later, closer to an obstacle whose track is still settling; the grid and the probes above "
        "the bisection result show where that costs a breach (the '3-D failures above' column).",
        "A real airframe needs time to roll in (roll-rate limit 60 deg/s here) and loses some lift in the bank; "
        "the point mass has the roll-rate limit but no aerodynamics; the thesis's point has neither.",
        "Status 'below_range' means the case is avoided even at the smallest bank limit tried "
        f"({BANK_MIN_DEG:g} deg): the head-on geometry alone does not demand agility when detection is at "
        "120 m; 'not_avoidable' means it failed even at the stall ceiling.",
        "The stall ceiling: a bank phi needs load factor 1/cos(phi), so the airframe stalls in the turn "
        "unless V >= V_s sqrt(1/cos(phi)) (aerosonde4: V_s = 5.24 m/s at 1 g); the flight core refuses "
        "bank limits above it, so the search stops there (64.5 deg at 8 m/s, 79 deg, the flight core's "
        "cap, from 12 m/s). The thesis's 2-D point had no such limit.",
    ])
    rep.checks(checks)
    rep.write(out)


def main(argv: list[str] | None = None) -> int:
    return study_main(run, "python -m experiments.turn_capability", __doc__.splitlines()[0], argv, show=lambda res: {"rows": res["figures"]["rows"]})


if __name__ == "__main__":
    raise SystemExit(main())
