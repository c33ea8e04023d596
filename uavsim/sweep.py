"""Sweeps: many runs, resumable, reproducible serial / parallel / on Ray.

A *run* is plain JSON data (a resolved scenario dict, seed included) and a
run function ``fn(config: dict, seeds: numpy.random.SeedSequence) -> dict``
returning JSON-able results. The sweep engine does not know what a run
does; ``uavsim.encounter.closed_loop.run_config`` is the run function of ``uavsim sweep``.

Reproducibility: each run's key is the SHA-256 of the canonical JSON of
its full config (seed included); its SeedSequence is derived from the
config's ``seed`` and that key (``run_seed_sequence``), never from the
worker, the order or the time, so the results are bit-identical serial,
with N workers and on Ray.

Resumption: every finished run is appended to a JSONL file at once (one
line, flush + fsync); a restarted sweep reads the file, drops a torn last
line, and runs only the keys not yet there. A run killed mid-way was never
written and is run again; no finished run is run twice. A file holding
anything else than records (another file given as ``--out`` by mistake, a
corrupted line in the middle) is refused, never truncated; a sweep holds an
exclusive lock on its file, so a second sweep on it stops with an error.
"""

from __future__ import annotations

import concurrent.futures as cf
import importlib
import itertools
import json
import multiprocessing
import os
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np
from tqdm import tqdm

from uavsim.encounter.scenario import ScenarioError, canonical_json, config_hash, seed_sequence_for, set_path
from uavsim.provenance import jsonable, provenance
from uavsim.results_file import (  # noqa: F401  (re-exported: the sweep's results file)
    ResultsFileError,
    ResultsFileLocked,
    ResultStore,
    VersionsChangedWarning,
    _Appender,
    read_results,
    warn_if_versions_changed,
)


class BackendUnavailable(RuntimeError):
    """The requested sweep backend cannot be used here (e.g. Ray not installed)."""


RunFn = Callable[[dict[str, Any], np.random.SeedSequence], dict[str, Any]]
BACKENDS = ("process", "serial", "ray")


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its full config, the values that vary, its key."""

    config: dict[str, Any]
    label: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> str:
        return config_hash(self.config)


def run_seed_sequence(config: dict[str, Any]) -> np.random.SeedSequence:
    """SeedSequence of a run: entropy = its ``seed``, spawn key from its config hash
    (``uavsim.encounter.scenario.seed_sequence_for``; ``uavsim run`` uses the same)."""
    return seed_sequence_for(config)


def grid_runs(bases: Sequence[dict[str, Any]], grid: dict[str, Sequence[Any]] | None = None,
              repeat: int = 1, common_random_numbers: bool = False) -> list[RunSpec]:
    """The product of every base config with every combination of ``grid`` values.

    ``grid`` maps dotted field paths (``aircraft.airspeed_mps``,
    ``sensors[1].azimuth_deg``) to value lists. ``repeat`` > 1 adds runs with
    ``seed`` = base seed + 0 .. repeat - 1. Duplicate configs are kept once.
    ``common_random_numbers``: every grid point of one base draws the same random numbers (its
    ``seed_stream`` is the base's name and index), so two points differ by their values, not by their
    noise; and points differing only in their lasers' angles can share their common start
    (``shared_grouping``).
    """
    grid = dict(grid or {})
    if repeat < 1:
        raise ValueError(f"grid_runs.repeat = {repeat!r}: must be >= 1")
    paths = list(grid)
    runs: list[RunSpec] = []
    seen: set[str] = set()
    for bi, base in enumerate(bases):
        for combo in itertools.product(*(grid[p] for p in paths)):
            cfg = base
            if common_random_numbers:
                cfg = {**base, "seed_stream": f"{base.get('name', '')}#{bi}"}
            label: dict[str, Any] = {"scenario": base.get("name", f"#{bi}")}
            for p, v in zip(paths, combo):
                cfg = set_path(cfg, p, v)
                label[p] = v
            for r in range(repeat):
                c = cfg if repeat == 1 else set_path(cfg, "seed", int(cfg.get("seed", 0)) + r)
                if repeat > 1:
                    label = {**label, "seed": c["seed"]}
                spec = RunSpec(config=c, label=label)
                if spec.key not in seen:
                    seen.add(spec.key)
                    runs.append(spec)
    return runs


def parse_set_option(text: str) -> tuple[str, list[Any]]:
    """``PATH=V1,V2`` (TOML values; use ``;`` to separate list values) -> (path, values)."""
    if "=" not in text:
        raise ValueError(f"--set {text!r}: must be PATH=VALUE[,VALUE...]")
    path, raw = text.split("=", 1)
    parts = raw.split(";") if (";" in raw or raw.strip().startswith("[")) else raw.split(",")
    values = []
    for part in parts:
        part = part.strip()
        try:
            values.append(tomllib.loads(f"v = {part}")["v"])
        except tomllib.TOMLDecodeError:
            values.append(part)  # a bare string
    return path.strip(), values


def progress_bar(total: int, done: int = 0, stream: Any = None, enabled: bool = True) -> Any:
    """A tqdm bar of runs on stderr (done/total, rate, ETA), starting at ``done`` (a resumed sweep)."""

    return tqdm(total=total, initial=done, unit="run", desc="sweep", file=stream if stream is not None else sys.stderr,
                disable=not enabled, dynamic_ncols=True, smoothing=0.1)


# --------------------------------------------------------------------------
# Executing runs
# --------------------------------------------------------------------------


def resolve_run_fn(spec: str | RunFn) -> RunFn:
    """A callable, or ``"package.module:function"``."""
    if callable(spec):
        return spec
    if not isinstance(spec, str) or ":" not in spec:
        raise ValueError(f"run_fn = {spec!r}: must be a callable or 'module:function'")
    mod, name = spec.split(":", 1)
    fn = importlib.import_module(mod)
    for part in name.split("."):
        fn = getattr(fn, part)
    return fn  # type: ignore[return-value]


def execute_run(run_fn: str | RunFn, config: dict[str, Any]) -> tuple[str, dict[str, Any], float, dict[str, Any]]:
    """Run one config (in whatever process): (key, result, wall seconds, provenance)."""
    fn = resolve_run_fn(run_fn)
    t0 = time.perf_counter()
    result = fn(config, run_seed_sequence(config))
    # Round trip through JSON so every backend returns exactly what is stored (non-finite numbers as the
    # strings "nan", "inf", "-inf": strict JSON has no NaN/Infinity tokens; float() reads them back).
    result = json.loads(json.dumps(jsonable(result), sort_keys=True, allow_nan=False))
    key = config_hash(config)
    return key, result, time.perf_counter() - t0, provenance(key, config.get("seed"))


GroupFn = Callable[[list[dict[str, Any]], list[np.random.SeedSequence]], list[dict[str, Any]]]


@dataclass(frozen=True)
class Grouping:
    """Runs that share work, flown together: ``key(config)`` names the group a run may join (None: it flies
    alone); ``fn(configs, seeds) -> results`` (a callable or ``"module:function"``) flies one group and
    returns, for each run, exactly what the sweep's run function would return for it alone; at most
    ``max_size`` runs per group (``uavsim.encounter.shared_prefix``: a study's sensor designs of one
    encounter). Each run is still stored under its own key."""

    key: Callable[[dict[str, Any]], Any]
    fn: str | GroupFn
    max_size: int = 30

    def __post_init__(self) -> None:
        if not isinstance(self.max_size, int) or self.max_size < 1:
            raise ValueError(f"Grouping.max_size = {self.max_size!r}: must be an integer >= 1")


def execute_group(group_fn: str | GroupFn, configs: list[dict[str, Any]]) -> list[tuple[str, dict[str, Any], float,
                                                                                      dict[str, Any]]]:
    """Run one group of configs (in whatever process): one (key, result, wall seconds, provenance) per config,
    the group's wall time shared evenly."""
    fn = resolve_run_fn(group_fn)  # type: ignore[arg-type]
    t0 = time.perf_counter()
    results = fn(configs, [run_seed_sequence(c) for c in configs])  # type: ignore[call-arg]
    if len(results) != len(configs):
        raise RuntimeError(f"group function {group_fn!r} returned {len(results)} results for {len(configs)} runs")
    wall = (time.perf_counter() - t0) / len(configs)
    out = []
    for c, r in zip(configs, results):
        key = config_hash(c)
        out.append((key, json.loads(json.dumps(jsonable(r), sort_keys=True, allow_nan=False)), wall,
                    provenance(key, c.get("seed"))))
    return out


def _tasks(todo: Sequence[RunSpec], run_fn: str | RunFn, grouping: Grouping | None) -> list[tuple[Callable, tuple]]:
    """The work of a sweep: (function, args) per task; each task returns a list of records' parts."""
    if grouping is None:
        return [(_one, (run_fn, r.config)) for r in todo]
    alone, groups = [], {}
    for r in todo:
        g = grouping.key(r.config)
        if g is None:
            alone.append(r)
        else:
            groups.setdefault(g, []).append(r.config)
    tasks: list[tuple[Callable, tuple]] = []
    for configs in groups.values():
        for i in range(0, len(configs), grouping.max_size):
            part = configs[i:i + grouping.max_size]
            tasks.append((execute_group, (grouping.fn, part)) if len(part) > 1 else (_one, (run_fn, part[0])))
    return tasks + [(_one, (run_fn, r.config)) for r in alone]


def _one(run_fn: str | RunFn, config: dict[str, Any]) -> list[tuple[str, dict[str, Any], float, dict[str, Any]]]:
    return [execute_run(run_fn, config)]


def shared_grouping() -> Grouping:
    """The Grouping of ``uavsim.encounter.shared_prefix`` for sweeps of ``closed_loop.run_config``: runs that
    differ only in their lasers' angles, with one ``seed_stream``, fly their common start once."""
    from uavsim.encounter.shared_prefix import group_key

    return Grouping(group_key, "uavsim.encounter.shared_prefix:run_group_plain")


def _warm_worker(warm_up: str | None) -> None:
    """Pool initializer: run the warm-up function (``module:function``) once in the new worker."""
    if warm_up:
        resolve_run_fn(warm_up)()  # type: ignore[call-arg]


class WorkerPool:
    """A local process pool kept across sweeps (``run_sweep(..., pool=...)``).

    The workers are spawned once, all at construction, and each runs ``warm_up`` (``"module:function"``,
    e.g. ``uavsim.encounter.warm_up:warm_up_process``: imports, numba kernels) before its first run, so
    a study of many short sweeps (a GA generation each) pays the start-up once instead of once per
    sweep, and whatever a worker caches by content (``uavsim.world.assembly``'s assembled worlds)
    lives across its sweeps. Which worker flies a run never changes its result (the run's seeds come
    from its config). Use as a context manager, or ``close()``.
    """

    def __init__(self, workers: int | None = None, *, warm_up: str | None = None,
                 start_method: str = "spawn") -> None:
        n = workers or os.cpu_count() or 1
        if n < 1:
            raise ValueError(f"WorkerPool.workers = {workers!r}: must be >= 1")
        self.workers = n
        ctx = multiprocessing.get_context(start_method)
        self.executor = cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_warm_worker,
                                               initargs=(warm_up,))
        # start every worker now (they warm up while the caller prepares its runs)
        self._started = [self.executor.submit(os.getpid) for _ in range(n)]

    def close(self) -> None:
        self.executor.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


@dataclass(frozen=True)
class SweepSummary:
    total: int
    already_done: int
    executed: int
    path: str


def run_sweep(
    runs: Sequence[RunSpec],
    run_fn: str | RunFn,
    out_path: str | Path | ResultStore,
    *,
    backend: str = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    start_method: str = "spawn",
    pool: WorkerPool | None = None,
    grouping: Grouping | None = None,
) -> SweepSummary:
    """Run every not-yet-finished run, appending each result as it finishes.

    Record per line: ``{"key", "label", "result", "wall_s", "provenance"}`` (provenance:
    ``uavsim.provenance.provenance``, versions and fast paths of the process that ran it). ``backend``
    is ``process`` (a local pool, ``workers`` processes, default
    ``os.cpu_count()``, 'spawn' context; or the given ``pool``, kept open), ``serial`` (this process) or
    ``ray`` (``ray.init(address=address)``; needs ``pip install 'uavsim[ray]'``). ``out_path`` may be an
    open ResultStore (kept open). Runs of one key are flown once (the first one's label is recorded).
    ``grouping`` (``Grouping``): runs that share work are flown together by its function (local backends;
    on Ray every run flies alone), each still recorded as it would be alone.
    """
    if backend not in BACKENDS:
        raise ValueError(f"run_sweep.backend = {backend!r}: must be one of {', '.join(BACKENDS)}")
    if workers is not None and workers < 1:
        raise ValueError(f"run_sweep.workers = {workers!r}: must be >= 1")
    own_store = not isinstance(out_path, ResultStore)
    store = ResultStore(out_path) if own_store else out_path
    todo: list[RunSpec] = []
    labels: dict[str, dict[str, Any]] = {}
    for r in runs:
        key = r.key
        if key not in store and key not in labels:
            todo.append(r)
        labels.setdefault(key, r.label)
    n_distinct = len(labels)
    bar = progress_bar(n_distinct, n_distinct - len(todo), enabled=progress)

    def record(key: str, result: dict[str, Any], wall: float, prov: dict[str, Any]) -> None:
        store.add({"key": key, "label": labels[key], "result": result, "wall_s": wall, "provenance": prov})
        bar.update()

    try:
        if not todo:
            pass
        elif backend == "serial":
            for fn, args in _tasks(todo, run_fn, grouping):
                for rec in fn(*args):
                    record(*rec)
        elif backend == "process" and pool is not None:
            futs = [pool.executor.submit(fn, *args) for fn, args in _tasks(todo, run_fn, grouping)]
            try:
                for f in cf.as_completed(futs):
                    for rec in f.result():
                        record(*rec)
            except BaseException:
                for f in futs:   # stop now: the queued runs are not flown unrecorded; the pool stays open
                    f.cancel()
                cf.wait(futs)
                raise
        elif backend == "process":
            ctx = multiprocessing.get_context(start_method)
            tasks = _tasks(todo, run_fn, grouping)
            n = min(workers or os.cpu_count() or 1, len(tasks))
            with cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx) as ex:
                futs = [ex.submit(fn, *args) for fn, args in tasks]
                try:
                    for f in cf.as_completed(futs):
                        for rec in f.result():
                            record(*rec)
                except BaseException:
                    # a run that raised (or ^C): stop now, do not fly the queued runs unrecorded
                    ex.shutdown(wait=True, cancel_futures=True)
                    raise
        else:
            _run_ray(todo, run_fn, address, workers, record)
    finally:
        bar.close()
        if own_store:
            store.close()
    return SweepSummary(total=n_distinct, already_done=n_distinct - len(todo), executed=len(todo),
                        path=str(store.path))


def _run_ray(todo: Sequence[RunSpec], run_fn: str | RunFn, address: str | None, workers: int | None,
             record: Callable[[str, dict[str, Any], float, dict[str, Any]], None]) -> None:
    try:
        import ray  # optional extra, imported only when asked for
    except ImportError as exc:
        raise BackendUnavailable(
            "run_sweep.backend = 'ray': Ray is not installed; install the optional extra with "
            "pip install 'uavsim[ray]' (or use --backend process)"
        ) from exc
    if not ray.is_initialized():
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    remote = ray.remote(execute_run)
    pending = [remote.remote(run_fn, r.config) for r in todo]
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        for ref in ready:
            record(*ray.get(ref))


def ordered_results(runs: Sequence[RunSpec], path: str | Path) -> list[dict[str, Any]]:
    """The stored records in sweep order (missing runs skipped)."""
    got = read_results(path)
    return [got[r.key] for r in runs if r.key in got]


def results_fingerprint(records: Iterable[dict[str, Any]]) -> str:
    """Canonical text of (key, result) pairs sorted by key: equal iff bit-identical results."""
    pairs = sorted((r["key"], r["result"]) for r in records)
    return json.dumps(pairs, sort_keys=True, allow_nan=True)




__all__ = [
    "RunSpec", "grid_runs", "parse_set_option", "read_results", "run_sweep", "execute_run",
    "run_seed_sequence", "ordered_results", "results_fingerprint", "SweepSummary", "progress_bar",
    "ScenarioError", "canonical_json", "BackendUnavailable", "ResultsFileError", "ResultsFileLocked",
    "WorkerPool", "ResultStore", "Grouping", "execute_group", "shared_grouping",
]
