"""The designs of one encounter that differ only in where their lasers point, flown with one common start.

A sensor-orientation study (thesis chapter 8) flies every encounter once per design, and its designs
differ only in the lasers' azimuth and elevation. With common random numbers (one ``seed_stream`` per
encounter: ``uavsim.encounter.scenario.seed_sequence_for``) two such flights are the same, bit for bit,
until a laser of either first returns something: a laser tick whose ray reaches no geom changes no state
(``sensors.devices.laser_group``: no detection, no draw, only its measurement count). So
``run_group`` flies one flight with the lasers of one design and watches every design's laser rays with
the same exact cull (``LaserGroupHook.watch_mounts``, no ray cast). At the first tick where a ray of design
k may reach a geom, the process forks (``os.fork``: every object, the MuJoCo data and the compiled loop's
buffers included, copied as they are); the child points its lasers as design k
(``LaserGroupHook.remount``) and flies on to the end as k alone; the parent waits for its result and goes
on as the common start. When the design mounted on the parent is the one reaching, the child goes on as it
and the parent takes the mounts of a design not yet reaching, so the common start lasts until the last
design reaches. Designs whose rays never reach anything fly the flight flown. Each result is what
``closed_loop.run_config`` gives for that design alone (tests/experiments/test_shared_start.py, bit for
bit). A fork costs about 17 ms of CPU (the page tables of a ~350 MB process). Measured on four chapter-8
encounters: 7 designs each cost 0.80x, 19 designs 0.44x the CPU of flying each alone.

It applies when (``shareable``): the designs share a non-empty ``seed_stream`` and everything but the
lasers' angles; the lasers are single-ray rangefinders without latency (one ``LaserGroupHook``); the
planner is not ``predictive`` (its coverage reads the mounts); the fitter is not ``rays`` (it keeps the
lasers' misses); and the platform is Linux (``os.fork`` of a process holding MuJoCo, numba and BLAS is
tested there; macOS forbids forking some system libraries' state). Otherwise every design is flown alone,
with the same records.
"""

from __future__ import annotations

import copy
import gc
import hashlib
import os
import pickle
import sys
import time
from typing import Any

import numpy as np

from sensors.devices.laser_group import LaserGroupHook
from sensors.devices.mount import Mount
from uavsim.encounter.scenario import ScenarioError, canonical_json, scenario_from_dict, seed_sequence_for

__all__ = ["group_key", "shareable", "run_group", "run_group_plain"]

_ANGLES = ("azimuth_deg", "elevation_deg")
_CAN_FORK = sys.platform.startswith("linux") and hasattr(os, "fork")
_simple_presets: dict[str, bool] = {}


def _is_simple_laser_preset(name: str) -> bool:
    """Whether sensor preset ``name`` is a single-ray rangefinder without latency (``is_simple_laser``)."""
    if name not in _simple_presets:
        from sensors.devices.laser_group import is_simple_laser
        from sensors.devices.presets import make_sensor, preset
        try:
            cfg = preset(name)
            _simple_presets[name] = is_simple_laser(make_sensor(cfg, np.random.default_rng(0)))
        except (ValueError, TypeError, KeyError):
            _simple_presets[name] = False
    return _simple_presets[name]


def _laser_indices(config: dict[str, Any]) -> list[int]:
    return [i for i, x in enumerate(config.get("sensors") or [])
            if isinstance(x, dict) and x.get("imperfect") is None and _is_simple_laser_preset(str(x.get("preset")))]


def group_key(config: dict[str, Any]) -> str | None:
    """The key of the designs ``config`` may share its flight with (its config without its lasers' angles),
    or None when it flies alone (no ``seed_stream``, no laser)."""
    if not config.get("seed_stream") or not _CAN_FORK:
        return None
    lasers = _laser_indices(config)
    if not lasers:
        return None
    blank = copy.deepcopy(config)
    for i in lasers:
        for k in _ANGLES:
            blank["sensors"][i].pop(k, None)
    return hashlib.sha256(canonical_json(blank).encode()).hexdigest()[:16]


def shareable(configs: list[dict[str, Any]]) -> str | None:
    """None if ``run_group`` can fly ``configs`` with one common start, else why not."""
    if not _CAN_FORK:
        return f"forking is used only on Linux (this is {sys.platform})"
    keys = {group_key(c) for c in configs}
    if None in keys or len(keys) != 1:
        return "the configs differ in more than their lasers' angles, or have no seed_stream or no laser"
    s = scenario_from_dict(configs[0], check_airframe=False)
    if s.planner.kind == "predictive":
        return "the predictive planner's coverage reads the sensors' mounts"
    if s.shape_fitting.enabled and s.shape_fitting.fitter == "rays":
        return "the ray fitter keeps the lasers' misses"
    return None


def _mounts(config: dict[str, Any], names: list[str]) -> list[Mount]:
    by = {x["name"]: x for x in config["sensors"]}
    return [Mount(by[n]["mount"], float(by[n].get("azimuth_deg", 0.0)), float(by[n].get("elevation_deg", 0.0)))
            for n in names]


def _children_cpu_s() -> float:
    t = os.times()
    return t.children_user + t.children_system


def run_group(configs: list[dict[str, Any]], seeds: list[np.random.SeedSequence] | None = None) -> list[dict[str, Any]]:
    """``closed_loop.run_config`` of every config, the common start flown once (see the module docstring).

    Each result also carries ``cpu_s``: the group's CPU seconds (this process and its forks) shared evenly, and
    ``shared_until_s``: the simulated time until which its flight was the common start (the whole flight when
    its lasers never reached anything). Configs that cannot share (``shareable``) are each flown alone."""
    from uavsim.encounter.closed_loop import build, finish, fly, sweep_result
    from uavsim.encounter.components import flight_scenario

    seeds = seeds if seeds is not None else [seed_sequence_for(c) for c in configs]
    c0, k0 = time.process_time(), _children_cpu_s()
    reason = shareable(configs) if len(configs) > 1 else "one design"
    if reason is None:
        s0 = scenario_from_dict(configs[0], check_airframe=False)
        try:
            flight_scenario(s0)
        except ScenarioError:
            reason = "refused"
    if reason is None and any((q.entropy, q.spawn_key) != (seeds[0].entropy, seeds[0].spawn_key) for q in seeds):
        reason = "the designs' seeds differ"
    if reason is not None:
        return _alone(configs, seeds)

    cap = 63 // len(_laser_indices(configs[0])) - 1   # designs a laser group can watch (one mask bit per ray)
    if len(configs) > cap:
        return run_group(configs[:cap], seeds[:cap]) + run_group(configs[cap:], seeds[cap:])
    scen = [scenario_from_dict(c, check_airframe=False) for c in configs]
    world, runner, loop, timer = build(scen[0], seeds[0], record=False)
    groups = [h for h in loop.hooks if isinstance(h, LaserGroupHook)]
    names = [h.sensor.sensor_id for g in groups for h in g.hooks]
    lasers = {configs[0]["sensors"][i]["name"] for i in _laser_indices(configs[0])}
    if len(groups) != 1 or set(names) != lasers:   # e.g. lasers at two rates
        return _alone(configs, seeds)
    group = groups[0]
    mounts = [_mounts(c, names) for c in configs]
    results: list[dict[str, Any] | None] = [None] * len(configs)
    shared = [np.inf] * len(configs)
    me: dict[str, Any] = {"design": 0, "pipe": None, "mounted": 0}   # the design whose mounts the lasers have

    def fork(t_s: float, j: int) -> bool:
        """Fork the flight: True in the child (design j from here on), False in the parent once the child's
        result is in."""
        r, w = os.pipe()
        # every object now out of the collector's reach: a full collection in the child would otherwise touch
        # (and so copy) every page of the heap, ~0.15 s of CPU per fork (measured by the issue18-radarshare helper)
        gc.freeze()
        pid = os.fork()
        if pid == 0:
            os.close(r)
            if j != me["mounted"]:
                group.remount(mounts[j])
            group.stop_watching()
            me["design"], me["pipe"], me["mounted"] = j, w, j
            loop.s = scen[j]
            return True
        os.close(w)
        with os.fdopen(r, "rb") as f:
            data = f.read()
        _, status = os.waitpid(pid, 0)
        got = pickle.loads(data) if data else ("error", f"design {j}: the forked flight died (status {status})")
        if got[0] == "error":
            raise RuntimeError(f"shared_prefix.run_group: {got[1]}")
        results[j], shared[j] = got[1], t_s
        return False

    def on_reach(t_s: float, ks: list[int]) -> None:
        """Designs ks may see something at this tick: each flies on in a fork; the flight mounted now goes on
        as a design not yet reached, if any (the flight keeps being the common start as long as possible)."""
        p = me["mounted"]
        for j in ks:
            if j == p:
                continue
            if fork(t_s, j):
                return
        if p not in ks:
            return
        rest = group.watch["designs"]
        if not rest:   # every design has reached: this flight is design p's
            group.stop_watching()
            loop.s = scen[p]
            shared[p] = t_s
            return
        if fork(t_s, p):
            return
        q = rest[0]    # the parent becomes q, which sees nothing at this tick (still watched: its reach ends it)
        group.remount(mounts[q])
        me["mounted"], loop.s = q, scen[q]

    group.watch_mounts(mounts, on_reach)
    try:
        t0 = time.perf_counter()
        terminated = fly(runner, loop.s.duration_s)
        res = sweep_result(finish(world, runner, loop, timer, terminated, time.perf_counter() - t0, 0.0))
    except BaseException as exc:
        if me["pipe"] is not None:
            _send(me["pipe"], ("error", f"design {me['design']}: {type(exc).__name__}: {exc}"))
        raise
    finally:
        if me["pipe"] is None:
            gc.unfreeze()   # the process that called run_group: its objects collectable again
    if me["pipe"] is not None:
        _send(me["pipe"], ("ok", res))
    results[me["mounted"]] = res
    for j in range(len(configs)):
        if results[j] is None:   # its lasers never reached anything: the flight flown
            results[j] = copy.deepcopy(res)
    cpu = time.process_time() - c0 + _children_cpu_s() - k0
    out = []
    for j, r in enumerate(results):
        r = dict(r)
        r["cpu_s"] = cpu / len(configs)
        r["shared_until_s"] = float(min(shared[j], res["sim_time_s"]))
        out.append(r)
    return out


def run_group_plain(configs: list[dict[str, Any]],
                    seeds: list[np.random.SeedSequence] | None = None) -> list[dict[str, Any]]:
    """``run_group`` without its measurements (``cpu_s``, ``shared_until_s``): exactly the records of
    ``closed_loop.run_config`` (``uavsim sweep --common-random-numbers``)."""
    return [{k: v for k, v in r.items() if k not in ("cpu_s", "shared_until_s")} for r in run_group(configs, seeds)]


def _alone(configs: list[dict[str, Any]], seeds: list[np.random.SeedSequence]) -> list[dict[str, Any]]:
    """Every config flown alone (``closed_loop.run_config``), with its CPU seconds."""
    from uavsim.encounter.closed_loop import run_config

    out = []
    for c, q in zip(configs, seeds):
        t0 = time.process_time()
        out.append(dict(run_config(c, q), cpu_s=time.process_time() - t0, shared_until_s=0.0))
    return out


def _send(fd: int, payload: Any) -> None:
    """The forked child's last act: its result to the parent, then exit without running anything else."""
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(pickle.dumps(payload))
    finally:
        os._exit(0)
