"""A sweep worker's start-up: every compiled kernel of the closed loop loaded before its first run."""

from __future__ import annotations

from uavsim.encounter.closed_loop import run_encounter
from uavsim.encounter.scenario import load_scenario, scenario_from_dict, scenario_to_dict, set_path
from uavsim.paths import scenario_path


def warm_up_process() -> None:
    """``uavsim.sweep.WorkerPool(warm_up="uavsim.encounter.warm_up:warm_up_process")``: fly 1 s of the
    shipped standard encounter (radar, two lasers, tracker, fitter, potential field), so that every
    compiled (numba) kernel of the loop is loaded (compiled, on a fresh install) at the worker's
    start, not in its first timed run."""
    base = scenario_to_dict(load_scenario(scenario_path("standard")))
    run_encounter(scenario_from_dict(set_path(base, "duration_s", 1.0), check_airframe=False), record=False)
