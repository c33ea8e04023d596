"""Closed-loop encounters: the scenario schema, the closed loop (sensors -> trackers -> shapes ->
planner -> autopilot on the MuJoCo airframe), its metrics, random encounter generators, and the
files a run writes.

The public names are importable from here (``from uavsim.encounter import run_encounter``); they are
loaded on first use, so importing ``uavsim.encounter.scenario`` alone stays light."""

from __future__ import annotations

import importlib

_EXPORTS = {
    "run_encounter": "closed_loop", "build": "closed_loop", "run_config": "closed_loop",
    "write_outputs": "outputs", "EncounterResult": "outputs", "ClosedLoop": "closed_loop",
    "Scenario": "scenario", "ScenarioError": "scenario", "load_scenario": "scenario",
    "scenario_from_dict": "scenario", "scenario_to_dict": "scenario",
    "RunMetrics": "metrics", "compute_metrics": "metrics", "aggregate": "metrics",
    "RandomEncounterParams": "generators", "random_encounters": "generators",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
