"""Thesis chapter 8 in 3-D: where to point the sensors (eq. 8.1, Tables 8.1-8.3).

``python -m experiments.sensor_orientation --out DIR [--quick] [--sets two_radars,...] [--no-free]``
``python -m experiments.sensor_orientation --out DIR --baselines-only`` (Tables 8.1-8.3's own
configurations on the 50 scenarios, no optimisation)
``python -m experiments.sensor_orientation --out DIR --cost-only`` (the 50 scenarios flown once: the cost
of one full optimisation, projected)

Set-up (thesis 8.1): random encounters from ``uavsim.encounter.generators.random_encounters``
(a random number of obstacles with random velocities, kept only when the
aircraft would collide flying straight on), flown closed loop by
``uavsim.encounter.closed_loop`` with the MuJoCo airframe. The fitness of a sensor
orientation is eq. 8.1 summed over all scenarios (``uavsim.encounter.metrics``: +50
per instant inside R_c, +1 inside R_s, instants every 20 ms); the failure
rate is the fraction of scenarios with a collision and the close-call rate
the fraction that breached R_s without one (Tables 8.1-8.3).

Sensor sets (Table 4.2's devices: ``usharp_patch`` radar, ``lw20c`` laser):

- ``two_radars``: two radars on the nose site at azimuths +beta / -beta;
- ``two_lasers``: lasers on the wing-tip sites at +beta (left) / -beta (right);
- ``two_lasers_one_radar``: the lasers as above and a radar fixed forward.

beta in [0, 90] deg, optimised by the GA of thesis 8.1
(``experiments.optimize``, population 30, 20 generations, 80 % crossover,
adaptive feasible mutation). Baselines as in Tables 8.1-8.3 (one forward
radar, one forward laser, radars at 25 deg, lasers alone at the optimum of
the mixed set) and the thesis's own optima flown in 3-D. Then every
sensor's azimuth and elevation free (azimuth in [-90, 90], elevation in
[-30, 30] deg) for the mixed set, GA against differential evolution on the
same evaluation budget and the same initial population.

Differences from the thesis's 2-D study, written down: the aircraft turns
only by banking (limit ``aircraft.bank_max_deg`` of the template, 45 deg,
not the 77 deg / 168 deg/s of Table 7.1); obstacles may climb or descend
up to 10 deg; zones are margins about the true surface (collision margin
= half span, so a wing-tip strike counts); the two wing-tip lasers sit
1.88 m off the centre line, the radars share the nose. Sensor angles are
rounded to 0.1 deg before flying (the thesis reports its optima to 0.1
deg): the fitness is that of the rounded design, and once the GA's
mutation step falls below 0.1 deg its children repeat designs already
flown, which the encounter cache then serves (about 150 distinct designs
instead of 590 in a 30 x 20 run on a plateau-shaped test function).

Every encounter is one run of ``uavsim.sweep`` (resumable JSONL in
``DIR/encounters.jsonl``): an interrupted study restarts without flying a
finished encounter again, and the GA and DE share the encounters of their
common initial population. The designs of one encounter share its random
numbers (common random numbers: ``seed_stream``), and a generation's designs of
one encounter are flown with their common start once
(``uavsim.encounter.shared_prefix``; the same records as flying each alone). The cache knows configurations, not code:
delete the folder to fly again after changing the closed loop.
"""

from __future__ import annotations

import copy
import enum
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments import thesis_tables as tt
from experiments.intervals import mcnemar_exact, wilson
from experiments.optimize import (
    DEConfig,
    Evaluator,
    GAConfig,
    OptimizationResult,
    differential_evolution,
    genetic_algorithm,
)
from experiments.report import Report, finish, plot_convergence, study_parser, write_csv
from experiments.results import Check, Finding, verdicts, write_results
from uavsim.encounter.generators import RandomEncounterParams, random_encounters
from uavsim.encounter.metrics import aggregate
from uavsim.encounter.scenario import load_scenario, scenario_to_dict
from uavsim.encounter.shared_prefix import group_key
from uavsim.paths import scenarios_dir
from uavsim.provenance import jsonable as _jsonable
from uavsim.sweep import Grouping, ResultStore, RunSpec, WorkerPool, run_sweep

RUN_FN = "experiments.sensor_orientation:timed_run"
GROUP_FN = "uavsim.encounter.shared_prefix:run_group"   # the designs of one encounter, their common start flown once
WARM_UP = "uavsim.encounter.warm_up:warm_up_process"
SCENARIOS_DIR = scenarios_dir()
ANGLE_DECIMALS = 1  # sensor angles are flown rounded to 0.1 deg (the thesis reports its optima to 0.1 deg)
RADAR = "usharp_patch"
LASER = "lw20c"


def timed_run(config: dict[str, Any], seeds: np.random.SeedSequence) -> dict[str, Any]:
    """``uavsim.encounter.closed_loop.run_config`` plus the CPU seconds it took (``cpu_s``).

    CPU time, not wall time, because the machine is shared: the projection
    of a full optimisation assumes two otherwise idle cores. ``cpu_s`` is a
    measurement, not a result: nothing else in a record depends on it.
    """
    from uavsim.encounter.closed_loop import run_config

    c0 = time.process_time()
    out = run_config(config, seeds)
    out["cpu_s"] = time.process_time() - c0
    return out


class SensorSet(enum.Enum):
    """The sensor sets of thesis sections 8.2-8.4."""

    TWO_RADARS = "two_radars"
    TWO_LASERS = "two_lasers"
    TWO_LASERS_ONE_RADAR = "two_lasers_one_radar"


THESIS_TABLE = {
    SensorSet.TWO_RADARS: ("8.1", tt.TABLE_8_1),
    SensorSet.TWO_LASERS: ("8.2", tt.TABLE_8_2),
    SensorSet.TWO_LASERS_ONE_RADAR: ("8.3", tt.TABLE_8_3),
}


def _sensor(name: str, preset: str, mount: str, az: float, el: float = 0.0) -> dict[str, Any]:
    return {
        "name": name,
        "preset": preset,
        "mount": mount,
        "azimuth_deg": round(float(az), ANGLE_DECIMALS) + 0.0,
        "elevation_deg": round(float(el), ANGLE_DECIMALS) + 0.0,
    }


def one_radar() -> list[dict[str, Any]]:
    """Baseline: one radar pointing forward (Tables 8.1 and 8.3, first rows)."""
    return [_sensor("radar_nose", RADAR, "radar_nose", 0.0)]


def one_laser() -> list[dict[str, Any]]:
    """Baseline: one laser pointing forward (Table 8.2, first row)."""
    return [_sensor("laser_nose", LASER, "laser_nose", 0.0)]


def pair(kind: SensorSet, beta_deg: float) -> list[dict[str, Any]]:
    """The symmetric pair of ``kind`` at +beta (left) / -beta (right) degrees of azimuth."""
    if kind is SensorSet.TWO_RADARS:
        return [
            _sensor("radar_left", RADAR, "radar_nose", beta_deg),
            _sensor("radar_right", RADAR, "radar_nose", -beta_deg),
        ]
    lasers = [
        _sensor("laser_left", LASER, "laser_left", beta_deg),
        _sensor("laser_right", LASER, "laser_right", -beta_deg),
    ]
    if kind is SensorSet.TWO_LASERS_ONE_RADAR:
        return one_radar() + lasers
    return lasers


def symmetric_sensors(kind: SensorSet, x: np.ndarray) -> list[dict[str, Any]]:
    """Design vector [beta_deg] -> sensor list."""
    return pair(kind, float(x[0]))


FREE_BOUNDS_AZ_DEG = (-90.0, 90.0)
FREE_BOUNDS_EL_DEG = (-30.0, 30.0)


def free_sensors(x: np.ndarray) -> list[dict[str, Any]]:
    """Design [az_radar, el_radar, az_left, el_left, az_right, el_right] (deg) of the mixed set."""
    return [
        _sensor("radar_nose", RADAR, "radar_nose", x[0], x[1]),
        _sensor("laser_left", LASER, "laser_left", x[2], x[3]),
        _sensor("laser_right", LASER, "laser_right", x[4], x[5]),
    ]


FREE_BOUNDS = [FREE_BOUNDS_AZ_DEG, FREE_BOUNDS_EL_DEG] * 3


@dataclass(frozen=True)
class StudyConfig:
    """Sizes of the study (``quick`` shrinks every one of them)."""

    n_scenarios: int = 50
    population_size: int = 30
    generations: int = 20
    duration_s: float = 24.0
    time_to_cpa_max_s: float = 20.0
    airspeed_mps: float = 15.0
    n_obstacles_max: int = 5
    workers: int = 2
    common_random_numbers: bool = True   # every design of one encounter draws alike (False: the seeds before 2026-12-21)
    shared_start: bool = True            # fly a generation's designs of one encounter with their common start once

    def __post_init__(self) -> None:
        for name in ("n_scenarios", "population_size", "generations", "workers", "n_obstacles_max"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"StudyConfig.{name} = {v!r}: must be an integer >= 1")
        if self.population_size < 5:
            raise ValueError(f"StudyConfig.population_size = {self.population_size!r}: must be >= 5 (DE needs 5)")
        if not self.time_to_cpa_max_s >= 6.0:
            raise ValueError(f"StudyConfig.time_to_cpa_max_s = {self.time_to_cpa_max_s!r}: must be >= 6 s")
        if not self.duration_s >= self.time_to_cpa_max_s + 1.0:
            raise ValueError(
                f"StudyConfig.duration_s = {self.duration_s!r}: must be >= time_to_cpa_max_s + 1 "
                f"({self.time_to_cpa_max_s + 1.0:g} s)"
            )


QUICK = StudyConfig(n_scenarios=2, population_size=5, generations=2, duration_s=10.0, time_to_cpa_max_s=8.0,
                    n_obstacles_max=2)


def template(cfg: StudyConfig) -> dict[str, Any]:
    """The encounter template: the shipped head-on scenario without its obstacle and sensors."""
    base = scenario_to_dict(load_scenario(SCENARIOS_DIR / "head_on.toml", check_airframe=False))
    base = copy.deepcopy(base)
    base["obstacles"] = []
    base["shape_fitting"]["fitter"] = "points"   # the thesis's point fits: this study reproduces its method
    base["sensors"] = one_radar()
    base["duration_s"] = float(cfg.duration_s)
    base["aircraft"]["airspeed_mps"] = float(cfg.airspeed_mps)
    base["waypoints"] = [[0.0, 0.0, 100.0], [0.0, 2000.0, 100.0]]
    return base


def scenarios(cfg: StudyConfig, seed: int) -> list[dict[str, Any]]:
    """The study's random imminent-collision encounters (thesis 8.1)."""
    params = RandomEncounterParams(n_obstacles_min=1, n_obstacles_max=cfg.n_obstacles_max,
                                   time_to_cpa_max_s=cfg.time_to_cpa_max_s)
    return random_encounters(template(cfg), cfg.n_scenarios, seed, params, prefix="ch8")


class EncounterBank:
    """Flies (sensor list x scenario) encounters through ``uavsim.sweep`` and remembers them.

    ``score(sensor_lists)`` returns one aggregate (``uavsim.encounter.metrics.aggregate``
    over the scenarios) per sensor list; every encounter is a sweep run keyed
    by its full config (seed included), so repeated designs, baselines and restarts cost nothing:
    the results file is opened once (``uavsim.sweep.ResultStore``, its records in memory) and the
    encounters go to one warmed pool of ``workers`` processes kept for the whole study
    (``uavsim.sweep.WorkerPool``: no start-up, kernel loading or world assembly per generation).
    ``close()`` (or ``with``) releases both.

    Every design of one encounter draws the same random numbers (``seed_stream`` = the encounter's name:
    common random numbers, so two designs' difference is theirs, not their noise's), and with ``share``
    (the default) the designs of one encounter asked for together are flown with their common start once
    (``uavsim.encounter.shared_prefix``: until a design's lasers could first see anything, its flight is
    every other's); the records are those of flying each design alone, bit for bit.
    """

    def __init__(self, scenario_list: list[dict[str, Any]], out_dir: Path, workers: int, share: bool = True,
                 common_random_numbers: bool = True) -> None:
        self.scenarios = scenario_list
        self.common_random_numbers = common_random_numbers
        self.path = Path(out_dir) / "encounters.jsonl"
        self.workers = workers
        self.grouping = Grouping(group_key, GROUP_FN) if share else None
        self.flown = 0
        self.wall_s = 0.0
        self.cpu_s: dict[str, float] = {}  # per encounter key
        self.store = ResultStore(self.path)
        self.pool = WorkerPool(workers, warm_up=WARM_UP) if workers > 1 else None

    def close(self) -> None:
        if self.pool is not None:
            self.pool.close()
            self.pool = None
        self.store.close()

    def __enter__(self) -> EncounterBank:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _runs(self, sensors: list[dict[str, Any]]) -> list[RunSpec]:
        runs = []
        for j, sc in enumerate(self.scenarios):
            cfg = copy.deepcopy(sc)
            cfg["sensors"] = copy.deepcopy(sensors)
            if self.common_random_numbers:   # every design of one encounter draws alike
                cfg["seed_stream"] = sc["name"]
            runs.append(RunSpec(cfg, {"scenario": j, "sensors": [
                [s["name"], s["azimuth_deg"], s["elevation_deg"]] for s in sensors]}))
        return runs

    def score(self, sensor_lists: list[list[dict[str, Any]]]) -> list[dict[str, Any]]:
        per = [self._runs(s) for s in sensor_lists]
        flat = [r for rs in per for r in rs]
        t0 = time.perf_counter()
        summary = run_sweep(flat, RUN_FN, self.store, backend="process" if self.pool is not None else "serial",
                            pool=self.pool, progress=False, grouping=self.grouping)
        self.wall_s += time.perf_counter() - t0
        self.flown += summary.executed
        out = []
        for rs in per:
            recs = self.store.ordered(rs)
            if len(recs) != len(rs):
                raise RuntimeError(f"EncounterBank: {len(rs) - len(recs)} encounters missing from {self.path}")
            for r in recs:
                self.cpu_s[r["key"]] = float(r["result"].get("cpu_s", math.nan))
            out.append(aggregate([r["result"]["metrics"] for r in recs]))
        return out

    def collisions(self, sensors: list[dict[str, Any]]) -> list[bool]:
        """Per scenario, in order: whether ``sensors`` collided there (scored already by ``score``)."""
        return [bool(r["result"]["metrics"]["collision"]) for r in self.store.ordered(self._runs(sensors))]

    @property
    def mean_cpu_s(self) -> float:
        """Mean CPU seconds per distinct encounter flown (or read back)."""
        vals = [v for v in self.cpu_s.values() if math.isfinite(v)]
        return float(np.mean(vals)) if vals else math.nan


def _row(label: str, agg: dict[str, Any], thesis: tt.SensorSetRow | None) -> dict[str, Any]:
    """One table row; rates in percent as the thesis prints them."""
    return {
        "configuration": label,
        "fitness_3d": agg["fitness_total"],
        "failure_pct_3d": 100.0 * agg["failure_rate"],
        "failure_pct_3d_ci": [100.0 * x for x in wilson(agg["collisions"], agg["runs"])],
        "close_call_pct_3d": 100.0 * agg["close_call_rate"],
        "fitness_thesis": None if thesis is None else thesis.fitness,
        "failure_pct_thesis": None if thesis is None else round(100.0 * thesis.failure_rate, 6),
        "close_call_pct_thesis": None if thesis is None else round(100.0 * thesis.close_call_rate, 6),
        "min_separation_m_3d": agg["min_separation_m_min"],
    }


def optimise_symmetric(kind: SensorSet, bank: EncounterBank, cfg: StudyConfig, seed: int) -> OptimizationResult:
    """GA over beta in [0, 90] deg for one sensor set."""
    aggregates: dict[bytes, dict[str, Any]] = {}

    def batch(designs: list[np.ndarray]) -> list[float]:
        aggs = bank.score([symmetric_sensors(kind, x) for x in designs])
        for x, a in zip(designs, aggs):
            aggregates[x.tobytes()] = a
        return [float(a["fitness_total"]) for a in aggs]

    ga_cfg = GAConfig(population_size=cfg.population_size, generations=cfg.generations,
                      elite_count=max(1, math.ceil(0.05 * cfg.population_size)))
    return genetic_algorithm(Evaluator(batch_fn=batch), [(0.0, 90.0)], ga_cfg, seed=seed)


def study_symmetric(kind: SensorSet, bank: EncounterBank, cfg: StudyConfig, seed: int) -> dict[str, Any]:
    """One of thesis sections 8.2-8.4: optimum, baselines, the thesis's table beside ours."""
    res = optimise_symmetric(kind, bank, cfg, seed)
    beta = round(float(res.x[0]), ANGLE_DECIMALS)
    number, table = THESIS_TABLE[kind]
    thesis_opt = tt.CHAPTER_8_RUNS[kind.value]["optimum_deg"]
    if kind is SensorSet.TWO_RADARS:
        configs = [("0 deg (one radar)", one_radar(), table[0]), ("25 deg (doubled FOV)", pair(kind, 25.0), table[1]),
                   (f"{thesis_opt} deg (thesis optimum)", pair(kind, thesis_opt), table[2]),
                   (f"{beta} deg (3-D optimum)", pair(kind, beta), None)]
    elif kind is SensorSet.TWO_LASERS:
        configs = [("0 deg (one laser)", one_laser(), table[0]),
                   (f"{thesis_opt} deg (thesis optimum)", pair(kind, thesis_opt), table[1]),
                   (f"{beta} deg (3-D optimum)", pair(kind, beta), None)]
    else:
        configs = [("one radar", one_radar(), table[0]),
                   (f"two lasers at {beta} deg (3-D optimum)", pair(SensorSet.TWO_LASERS, beta), None),
                   (f"two lasers at {thesis_opt} deg (thesis)", pair(SensorSet.TWO_LASERS, thesis_opt), table[1]),
                   (f"radar + two lasers at {thesis_opt} deg (thesis optimum)", pair(kind, thesis_opt), table[2]),
                   (f"radar + two lasers at {beta} deg (3-D optimum)", pair(kind, beta), None)]
    aggs = bank.score([c[1] for c in configs])
    rows = [_row(label, agg, th) for (label, _, th), agg in zip(configs, aggs)]
    opt = configs[-1]
    paired = [paired_failures(bank, opt, c) for c in configs[:-1] if c[1] != opt[1]]
    return {"kind": kind.value, "table": number, "optimum_deg": beta, "fitness": res.fun,
            "optimisation": res.as_dict(), "rows": rows, "paired": paired}


def paired_failures(bank: EncounterBank, a: tuple, b: tuple) -> dict[str, Any]:
    """Configurations a and b (label, sensors, ...) on the same encounters: where only a collided, only b,
    both, and the exact McNemar p-value. With common random numbers the pairs share their noise too, so
    the discordant encounters are the designs' difference."""
    ca, cb = bank.collisions(a[1]), bank.collisions(b[1])
    only_a = sum(x and not y for x, y in zip(ca, cb))
    only_b = sum(y and not x for x, y in zip(ca, cb))
    return {"a": a[0], "b": b[0], "only_a": only_a, "only_b": only_b,
            "both": sum(x and y for x, y in zip(ca, cb)), "p_value": mcnemar_exact(only_a, only_b)}


def thesis_configurations(kind: SensorSet) -> list[tuple[str, list[dict[str, Any]], tt.SensorSetRow]]:
    """The rows of the thesis's table for ``kind`` as sensor lists (Tables 8.1-8.3, as printed)."""
    _, table = THESIS_TABLE[kind]
    if kind is SensorSet.TWO_RADARS:
        sensors = [one_radar(), pair(kind, 25.0), pair(kind, 34.6)]
    elif kind is SensorSet.TWO_LASERS:
        sensors = [one_laser(), pair(kind, 25.1)]
    else:
        sensors = [one_radar(), pair(SensorSet.TWO_LASERS, 69.2), pair(kind, 69.2)]
    return [(row.configuration, sens, row) for row, sens in zip(table, sensors)]


def run_baselines(out_dir: str | Path, seed: int = 0, workers: int = 2,
                  config: StudyConfig | None = None) -> dict[str, Any]:
    """Every configuration of Tables 8.1-8.3 flown in 3-D on the study's scenarios, without optimising.

    Writes results.json, one CSV per table and report.md with the thesis's
    tables beside the 3-D ones.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = config if config is not None else StudyConfig(workers=workers)
    scen = scenarios(cfg, seed)
    t0 = time.perf_counter()
    tables = []
    with EncounterBank(scen, out, workers, cfg.shared_start, cfg.common_random_numbers) as bank:
        for kind in SensorSet:
            confs = thesis_configurations(kind)
            aggs = bank.score([c[1] for c in confs])
            tables.append({"kind": kind.value, "table": THESIS_TABLE[kind][0],
                           "rows": [_row(label, agg, th) for (label, _, th), agg in zip(confs, aggs)]})
    wall = time.perf_counter() - t0
    by = {t["kind"]: t["rows"] for t in tables}
    mixed = by[SensorSet.TWO_LASERS_ONE_RADAR.value]
    radars = by[SensorSet.TWO_RADARS.value]
    checks = [
        Finding("Table 8.3 order in 3-D: radar + two lasers at 69.2 deg has a lower fitness than one radar",
              mixed[2]["fitness_3d"], f"< {mixed[0]['fitness_3d']}", "", mixed[2]["fitness_3d"] < mixed[0]["fitness_3d"]),
        Finding("Table 8.1 order in 3-D: two radars at 34.6 deg beat one radar",
              radars[2]["fitness_3d"], f"< {radars[0]['fitness_3d']}", "", radars[2]["fitness_3d"] < radars[0]["fitness_3d"]),
        Finding("Table 8.3 in 3-D: two lasers alone have more close calls than one radar (thesis 62 % vs 22 %)",
              mixed[1]["close_call_pct_3d"], f"> {mixed[0]['close_call_pct_3d']:g}", "%",
              mixed[1]["close_call_pct_3d"] > mixed[0]["close_call_pct_3d"]),
    ]
    figures = {"tables": tables, "encounters_flown": bank.flown, "wall_s": wall,
               "cpu_s_per_encounter": bank.mean_cpu_s}
    inputs = {"seed": seed, "config": cfg.__dict__, "run_fn": RUN_FN, "scenario_names": [s["name"] for s in scen]}
    write_results(out, "sensor_orientation_baselines", inputs, figures, checks)
    rep = Report("Tables 8.1-8.3 flown in 3-D (the thesis's configurations, no optimisation)")
    rep.paragraph(
        f"{cfg.n_scenarios} random imminent-collision encounters (thesis 8.1; 1-{cfg.n_obstacles_max} obstacles, "
        f"{cfg.duration_s:g} s, aircraft at {cfg.airspeed_mps:g} m/s with a 45 deg bank limit), each "
        "configuration of the thesis's tables flown closed loop with the MuJoCo airframe. Fitness is eq. 8.1 "
        "summed over the encounters with instants every 20 ms; the thesis's absolute values use its own time "
        "step and scenarios, so compare orders and rates, not fitness values."
    )
    columns = ["configuration", "fitness_thesis", "fitness_3d", "failure_pct_thesis", "failure_pct_3d",
               "close_call_pct_thesis", "close_call_pct_3d", "min_separation_m_3d"]
    headers = ["configuration", "fitness (thesis)", "fitness (3-D)", "failure % (thesis)", "failure % (3-D)",
               "close call % (thesis)", "close call % (3-D)", "least separation (3-D, m)"]
    for t in tables:
        write_csv(out / f"table_{t['table'].replace('.', '_')}_{t['kind']}.csv", t["rows"], columns)
        rep.table(t["rows"], columns, headers, caption=f"Thesis Table {t['table']} beside the 3-D result")
    rep.checks(checks)
    rep.write(out)
    return {"inputs": inputs, "figures": figures, **verdicts(checks)}


def study_free(bank: EncounterBank, cfg: StudyConfig, seed: int) -> dict[str, Any]:
    """All six angles of the mixed set free: GA against DE on the same budget and start."""

    def batch(designs: list[np.ndarray]) -> list[float]:
        return [float(a["fitness_total"]) for a in bank.score([free_sensors(x) for x in designs])]

    ga_cfg = GAConfig(population_size=cfg.population_size, generations=cfg.generations,
                      elite_count=max(1, math.ceil(0.05 * cfg.population_size)))
    ga = genetic_algorithm(Evaluator(batch_fn=batch), FREE_BOUNDS, ga_cfg, seed=seed)
    de = differential_evolution(Evaluator(batch_fn=batch), FREE_BOUNDS,
                                DEConfig.for_budget(ga.n_evaluations, cfg.population_size), seed=seed)
    return {"ga": ga.as_dict(), "de": de.as_dict()}


def plateau_surrogate(x: np.ndarray) -> float:
    """A fitness shaped like eq. 8.1 on one angle (3-deg plateaus, minimum near 35 deg).

    Used only to count how many distinct 0.1-deg designs a full GA run asks
    for (the cache serves the rest); it says nothing about any encounter.
    """
    return float(abs(round(float(x[0]), ANGLE_DECIMALS) - 34.6) // 3.0)


def projection(cpu_s_per_simulated_s: float, seed: int) -> dict[str, float]:
    """Cost of one full chapter-8 optimisation of one symmetric set on two idle workers.

    Projected (an upper bound): every GA design distinct
    (``GAConfig().max_evaluations`` x 50 encounters). The closed loop's
    fitness is noisy at the 0.1-deg scale, so the GA's crossover children
    stay new designs until it converges (a run of the mixed set flew 161
    designs, all distinct, in its first ~5 generations; the full two-laser
    run flew 212 of 590). Optimistic: the number of distinct 0.1-deg designs
    of the same GA run on :func:`plateau_surrogate`.
    """
    full = StudyConfig()
    ga_cfg = GAConfig(population_size=full.population_size, generations=full.generations)
    seen: set[float] = set()

    def count(x: np.ndarray) -> float:
        seen.add(round(float(x[0]), ANGLE_DECIMALS))
        return plateau_surrogate(x)

    genetic_algorithm(count, [(0.0, 90.0)], ga_cfg, seed=seed)
    per_encounter = cpu_s_per_simulated_s * full.duration_s
    return {
        "full_designs_upper_bound": ga_cfg.max_evaluations,
        "full_designs_plateau": len(seen),
        "projected_full_optimisation_s": per_encounter * ga_cfg.max_evaluations * full.n_scenarios / 2.0,
        "projected_full_optimisation_plateau_s": per_encounter * len(seen) * full.n_scenarios / 2.0,
    }


def run(out_dir: str | Path, quick: bool = False, seed: int = 0, sets: tuple[str, ...] | None = None,
        free: bool = True, config: StudyConfig | None = None) -> dict[str, Any]:
    """Run the study; write results.json, CSV tables, PNG plots and report.md in ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = config if config is not None else (QUICK if quick else StudyConfig())
    kinds = [SensorSet(s) for s in (sets if sets is not None else [k.value for k in SensorSet])]
    t0 = time.perf_counter()
    scen = scenarios(cfg, seed)
    with EncounterBank(scen, out, cfg.workers, cfg.shared_start, cfg.common_random_numbers) as bank:
        studies = [study_symmetric(k, bank, cfg, seed) for k in kinds]
        free_result = study_free(bank, cfg, seed) if free else None
    wall = time.perf_counter() - t0

    checks: list[Check] = []
    figures: dict[str, Any] = {"studies": studies, "free": free_result, "encounters_flown": bank.flown,
                               "wall_s": wall, "sweep_wall_s": bank.wall_s}
    figures["wall_s_per_encounter_2_workers"] = bank.wall_s / bank.flown if bank.flown else math.nan
    figures["cpu_s_per_encounter"] = bank.mean_cpu_s
    figures["cpu_s_per_simulated_s"] = bank.mean_cpu_s / cfg.duration_s
    figures.update(projection(figures["cpu_s_per_simulated_s"], seed))
    for st in studies:
        opt = st["optimisation"]
        hist = opt["history"]
        checks.append(Check(f"{st['kind']}: optimum inside [0, 90] deg", st["optimum_deg"], "0 <= beta <= 90",
                            "deg", 0.0 <= st["optimum_deg"] <= 90.0))
        checks.append(Check(f"{st['kind']}: best fitness never increases over generations",
                            hist[-1]["best_fitness"], f"<= {hist[0]['best_fitness']}", "",
                            all(b["best_fitness"] <= a["best_fitness"] for a, b in zip(hist, hist[1:]))))
        opt_row = st["rows"][-1]
        checks.append(Check(f"{st['kind']}: re-flown optimum has the optimiser's fitness", opt_row["fitness_3d"],
                            f"== {st['fitness']}", "", opt_row["fitness_3d"] == st["fitness"]))
        base = st["rows"][0]
        checks.append(Check(f"{st['kind']}: optimum no worse than the single forward sensor (thesis Table {st['table']})",
                            opt_row["fitness_3d"], f"<= {base['fitness_3d']}", "",
                            opt_row["fitness_3d"] <= base["fitness_3d"]))
    if free_result is not None:
        g, d = free_result["ga"], free_result["de"]
        checks.append(Check("free angles: DE used no more evaluations than the GA", d["n_evaluations"],
                            f"<= {g['n_evaluations']}", "designs", d["n_evaluations"] <= g["n_evaluations"]))
        checks.append(Check("free angles: GA and DE start from the same population",
                            d["history"][0]["best_fitness"], f"== {g['history'][0]['best_fitness']}", "",
                            d["history"][0]["best_fitness"] == g["history"][0]["best_fitness"]))
    checks.append(Finding("one full optimisation of one set, projected on 2 idle workers (all designs distinct)",
                        figures["projected_full_optimisation_s"] / 60.0, "< 45", "min",
                        figures["projected_full_optimisation_s"] < 45 * 60))

    inputs = {"seed": seed, "quick": quick, "config": cfg.__dict__, "sets": [k.value for k in kinds],
              "free": free, "run_fn": RUN_FN, "scenario_names": [s["name"] for s in scen]}
    write_results(out, "sensor_orientation", inputs, figures, checks)
    _write_tables_and_report(out, cfg, studies, free_result, checks, figures)
    return {"inputs": inputs, "figures": figures, **verdicts(checks)}


def _write_tables_and_report(out: Path, cfg: StudyConfig, studies: list[dict[str, Any]],
                             free_result: dict[str, Any] | None, checks: list[Check],
                             figures: dict[str, Any]) -> None:
    rep = Report("Sensor orientation (thesis chapter 8) in 3-D")
    rep.paragraph(
        f"{cfg.n_scenarios} random imminent-collision encounters (thesis 8.1; 1-{cfg.n_obstacles_max} obstacles, "
        f"{cfg.duration_s:g} s each, aircraft at {cfg.airspeed_mps:g} m/s, bank limit 45 deg), flown closed loop "
        "with the MuJoCo airframe. Fitness = eq. 8.1 summed over the encounters (instants every 20 ms; the "
        "thesis's MATLAB instants are its time step, so absolute fitness values are not comparable, their order "
        f"is). GA: population {cfg.population_size}, {cfg.generations} generations, 80 % crossover, adaptive "
        "feasible mutation. Thesis columns are the thesis's 2-D results on its own 50 scenarios."
    )
    columns = ["configuration", "fitness_thesis", "fitness_3d", "failure_pct_thesis", "failure_pct_3d",
               "close_call_pct_thesis", "close_call_pct_3d", "min_separation_m_3d"]
    headers = ["configuration", "fitness (thesis)", "fitness (3-D)", "failure % (thesis)", "failure % (3-D)",
               "close call % (thesis)", "close call % (3-D)", "least separation (3-D, m)"]
    histories = {}
    for st in studies:
        write_csv(out / f"table_{st['table'].replace('.', '_')}_{st['kind']}.csv", st["rows"], columns)
        rep.heading(f"{st['kind']} (thesis Table {st['table']})")
        th = tt.CHAPTER_8_RUNS[st["kind"]]
        rep.paragraph(f"3-D optimum beta = {st['optimum_deg']:g} deg (fitness {st['fitness']:g}); "
                      f"thesis optimum {th['optimum_deg']:g} deg (fitness {th['best_fitness']:g}).")
        rep.table(st["rows"], columns, headers, caption=f"Thesis Table {st['table']} beside the 3-D result")
        if st.get("paired"):
            rep.table(st["paired"], ["a", "b", "only_a", "only_b", "both", "p_value"],
                      ["A", "B", "collided with A only", "with B only", "with both", "exact McNemar p"],
                      caption="Paired on the same encounters" + (
                          " and the same noise (common random numbers)" if cfg.common_random_numbers else ""))
        name = f"convergence_{st['kind']}.png"
        plot_convergence(out / name, {"GA": st["optimisation"]["history"]}, title=f"{st['kind']}: eq. 8.1 fitness")
        rep.image(name, f"convergence {st['kind']}")
        histories[st["kind"]] = st["optimisation"]["history"]
        hist = st["optimisation"]["history"]
        write_csv(out / f"history_{st['kind']}.csv", hist,
                  ["generation", "best_fitness", "mean_fitness", "n_evaluations", "step"])
    if free_result is not None:
        g, d = free_result["ga"], free_result["de"]
        rep.heading("All azimuths and elevations free: GA against differential evolution")
        rep.paragraph(
            "Design: radar, left laser, right laser, each (azimuth in [-90, 90], elevation in [-30, 30]) deg. "
            "Both start from the same uniform population and DE gets no more evaluations than the GA used."
        )
        rows = [{"method": m["method"], "fitness": m["fun"], "evaluations": m["n_evaluations"],
                 "angles_deg": " ".join(f"{v:.1f}" for v in m["x"])} for m in (g, d)]
        rep.table(rows, ["method", "fitness", "evaluations", "angles_deg"],
                  ["method", "best fitness", "designs evaluated", "az/el radar, left, right (deg)"])
        plot_convergence(out / "convergence_free.png", {"GA": g["history"], "DE": d["history"]},
                         title="free angles: GA vs DE")
        rep.image("convergence_free.png", "GA vs DE convergence")
        for m in (g, d):
            write_csv(out / f"history_free_{m['method']}.csv", m["history"],
                      ["generation", "best_fitness", "mean_fitness", "n_evaluations"])
    rep.heading("Cost")
    rep.paragraph(
        f"{figures['encounters_flown']} encounters of {cfg.duration_s:g} s flown in {figures['sweep_wall_s']:.1f} s "
        f"wall on {cfg.workers} workers of a shared machine; {figures['cpu_s_per_encounter']:.2f} CPU s per "
        f"encounter ({figures['cpu_s_per_simulated_s']:.3f} CPU s per simulated second). Projected full "
        f"optimisation of one set (30 x 20 GA, 50 encounters of {StudyConfig().duration_s:g} s per design, two "
        f"idle workers): at most {figures['projected_full_optimisation_s'] / 60:.1f} min, if all "
        f"{figures['full_designs_upper_bound']} designs are distinct (they repeat once the GA converges at the "
        f"0.1-deg scale, which the closed loop's noisy fitness delays); "
        f"{figures['projected_full_optimisation_plateau_s'] / 60:.1f} min for the {figures['full_designs_plateau']} "
        f"distinct 0.1-deg designs the same GA asks for on a plateau-shaped test function. This run: "
        f"{figures['encounters_flown']} encounters, {figures['wall_s'] / 60:.1f} min wall in all."
    )
    rep.checks(checks)
    rep.write(out)


def measure_cost(out_dir: str | Path, seed: int = 0, workers: int = 2,
                 config: StudyConfig | None = None) -> dict[str, Any]:
    """Fly the full study's scenarios once (one forward radar) and project a full optimisation.

    Writes ``cost.json`` in ``out_dir``: CPU seconds per encounter (mean, min,
    max), wall time on ``workers`` workers, and :func:`projection`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = config if config is not None else StudyConfig(workers=workers)
    scen = scenarios(cfg, seed)
    t0 = time.perf_counter()
    with EncounterBank(scen, out, workers, cfg.shared_start, cfg.common_random_numbers) as bank:
        (agg,) = bank.score([one_radar()])
    wall = time.perf_counter() - t0
    cpu = [v for v in bank.cpu_s.values() if math.isfinite(v)]
    doc = {"n_encounters": len(scen), "duration_s": cfg.duration_s, "workers": workers, "wall_s": wall,
           "cpu_s_mean": float(np.mean(cpu)), "cpu_s_min": float(np.min(cpu)), "cpu_s_max": float(np.max(cpu)),
           "cpu_s_per_simulated_s": float(np.mean(cpu)) / cfg.duration_s,
           "real_time_factor_per_core": cfg.duration_s / float(np.mean(cpu)),
           "one_radar": {k: agg[k] for k in ("fitness_total", "failure_rate", "close_call_rate")},
           **projection(float(np.mean(cpu)) / cfg.duration_s, seed)}
    (out / "cost.json").write_text(json.dumps(_jsonable(doc), indent=2, allow_nan=False) + "\n")
    return doc


def main(argv: list[str] | None = None) -> int:
    ap = study_parser("python -m experiments.sensor_orientation", __doc__.splitlines()[0],
                      quick="tiny sizes (seconds to minutes)", workers=True)
    ap.add_argument("--sets", default=",".join(k.value for k in SensorSet),
                    help="comma-separated sensor sets: " + ", ".join(k.value for k in SensorSet))
    ap.add_argument("--no-free", action="store_true", help="skip the free-angle GA vs DE comparison")
    ap.add_argument("--cost-only", action="store_true",
                    help="fly the full study's 50 scenarios once and print the projected cost of a full optimisation")
    ap.add_argument("--scenarios", type=int, default=None, help="number of random encounters (default 50)")
    ap.add_argument("--population", type=int, default=None, help="GA population (default 30)")
    ap.add_argument("--generations", type=int, default=None, help="GA generations (default 20)")
    ap.add_argument("--baselines-only", action="store_true",
                    help="fly every configuration of Tables 8.1-8.3 on the 50 scenarios, without optimising")
    ap.add_argument("--independent-seeds", action="store_true",
                    help="seed every encounter by its whole config, as before 2026-12-21 (no common random numbers "
                         "across designs, so no shared start either)")
    ap.add_argument("--no-shared-start", action="store_true",
                    help="fly every design from the start (the same records, slower: the reference)")
    args = ap.parse_args(argv)
    seeding = {"common_random_numbers": not args.independent_seeds, "shared_start": not args.no_shared_start}
    if args.baselines_only:
        return finish(run_baselines(args.out, seed=args.seed, workers=args.workers,
                                    config=StudyConfig(workers=args.workers, **seeding)), args.out)
    if args.cost_only:
        doc = measure_cost(args.out, seed=args.seed, workers=args.workers,
                           config=StudyConfig(workers=args.workers, **seeding))
        print(json.dumps({**doc, "projected_full_optimisation_min": doc["projected_full_optimisation_s"] / 60,
                          "projected_full_optimisation_plateau_min": doc["projected_full_optimisation_plateau_s"] / 60},
                         indent=2))
        return 0
    base = QUICK if args.quick else StudyConfig()
    sizes = {k: v for k, v in (("n_scenarios", args.scenarios), ("population_size", args.population),
                               ("generations", args.generations)) if v is not None}
    cfg = StudyConfig(**{**base.__dict__, "workers": args.workers, **sizes, **seeding})
    res = run(args.out, quick=args.quick, seed=args.seed, sets=tuple(s for s in args.sets.split(",") if s),
              free=not args.no_free, config=cfg)
    print(f"projected full optimisation: {res['figures']['projected_full_optimisation_s'] / 60:.1f} min")
    return finish(res, args.out)


if __name__ == "__main__":
    raise SystemExit(main())
