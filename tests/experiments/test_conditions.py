"""Sensing and air conditions (experiments.conditions, experiments.condition_cells): the overlays, the
tracker they bring, and the per-cell rates."""

import math

import numpy as np
import pytest

from experiments import conditions as C
from experiments.condition_cells import cell_rates, condition_rows, condition_runs
from experiments.intervals import wilson
from uavsim.encounter.components import MIN_SCORE_CLUTTER_PER_SCAN, sensor_models, tracker_for
from uavsim.encounter.scenario import load_scenario, scenario_from_dict, scenario_to_dict
from uavsim.paths import scenario_path


def standard() -> dict:
    return scenario_to_dict(load_scenario(scenario_path("standard"), check_airframe=False))


def test_perfect_changes_nothing_and_copies():
    d = standard()
    out = C.apply(d, "perfect")
    assert out == d and out is not d and out["sensors"] is not d["sensors"]


def test_every_condition_is_a_valid_scenario_with_what_it_names():
    d = standard()
    for name, cond in C.CONDITIONS.items():
        out = C.apply(d, name)
        s = scenario_from_dict(out, check_airframe=False)  # the schema accepts every overlay
        imperfect = [sc.imperfect for sc in s.sensors]
        if cond.imperfect is None:
            assert all(i is None for i in imperfect) and s.tracking.confirmation in (None, "updates")
        else:
            assert all(i is not None and i.enabled for i in imperfect) and s.tracking.confirmation == "score"
        assert ("wind" in out) == (cond.turbulence != "none")
        if cond.turbulence != "none":
            assert out["wind"]["turbulence"] == cond.turbulence
    assert d == standard()  # the input is never modified


def test_cluttered_is_one_rate_per_second_over_each_sensors_own_rate():
    from sensors.devices.presets import preset

    out = C.apply(standard(), "cluttered")
    for sensor in out["sensors"]:
        rate = float(sensor.get("rate_hz") or preset(sensor["preset"]).rate_hz)
        assert math.isclose(sensor["imperfect"]["false_alarms_per_scan"] * rate, C.CLUTTER_PER_S, rel_tol=1e-12)
    radar = next(s for s in out["sensors"] if s["preset"] == "usharp_patch")
    assert math.isclose(radar["imperfect"]["false_alarms_per_scan"], 0.05, rel_tol=1e-12)  # 4.5 / 90 Hz


def test_bad_names_are_refused_with_the_allowed_ones():
    with pytest.raises(ValueError, match=r"condition = 'stormy': must be one of \["):
        C.apply(standard(), "stormy")
    with pytest.raises(ValueError, match="named twice"):
        C.parse_conditions("perfect,perfect")
    with pytest.raises(ValueError, match="at least one"):
        C.parse_conditions(" , ")
    assert C.parse_conditions("perfect, moderate") == ("perfect", "moderate")


def test_score_tracker_takes_pd_and_clutter_from_the_radars_model():
    d = C.apply(standard(), "cluttered")
    s = scenario_from_dict(d, check_airframe=False)
    sensors = sensor_models(s, [np.random.default_rng(k) for k in range(len(s.sensors))])
    score = tracker_for(s, sensors).score
    radar = next(m for m in sensors if m.config.__class__.__name__ == "RadarConfig")
    model = radar.model
    # the preset's reference target (1 m^2 at 120 m) has P_D 0.9 by construction (presets docstring)
    assert math.isclose(score.p_detection, 0.9, abs_tol=1e-3)
    assert math.isclose(score.p_detection, model.pd(model.reference_range_m, model.reference_rcs_m2), rel_tol=1e-12)
    assert math.isclose(score.false_alarms_per_scan, 0.05, rel_tol=1e-12)
    # the presets' own clutter (5.4e-4 per scan) is below the floor the test needs
    s = scenario_from_dict(C.apply(standard(), "imperfect"), check_airframe=False)
    sensors = sensor_models(s, [np.random.default_rng(k) for k in range(len(s.sensors))])
    assert tracker_for(s, sensors).score.false_alarms_per_scan == MIN_SCORE_CLUTTER_PER_SCAN
    # the lasers confirm by update count (a point-target score does not suit a beam's returns)
    assert {k: v for k, v in tracker_for(s, sensors).sensor_scores.items()} == {
        m.config.name: None for m in sensors if m.config.name.startswith("laser")}
    # a stated key wins over the model's
    d["tracking"]["score_p_detection"] = 0.7
    s = scenario_from_dict(d, check_airframe=False)
    sensors = sensor_models(s, [np.random.default_rng(k) for k in range(len(s.sensors))])
    sc = tracker_for(s, sensors).score
    assert sc.p_detection == 0.7 and math.isclose(sc.false_alarms_per_scan, 0.05, rel_tol=1e-12)


def test_condition_runs_are_the_cells_configs_under_each_condition():
    def make(v, r, seed):
        return {"v": v, "r": r, "seed": seed, "sensors": [{"name": "radar", "preset": "usharp_patch"}]}

    specs = [(8.0, 10.0), (15.0, 120.0)]
    runs = condition_runs(specs, make, ("speed_mps", "range_m"), ("perfect", "imperfect", "moderate"), 3, 5)
    assert len(runs) == 2 * 2 * 3  # perfect's runs are the study's own
    for r in runs:
        spec = (r.label["speed_mps"], r.label["range_m"])
        assert r.config == C.apply(make(*spec, 5 + r.label["k"]), r.label["condition"])
    assert len({r.key for r in runs}) == len(runs)  # every run its own seed


def test_cell_rates_and_rows_count_each_conditions_own_runs():
    from uavsim.sweep import RunSpec

    def m(col, close, sep=3.0):
        return {"collision": col, "close_call": close, "min_separation_m": sep, "max_bank_deg": 30.0}

    r = cell_rates([m(True, False), m(False, True), m(False, False), m(False, False)])
    assert (r["collisions"], r["rs_breaches"], r["encounters"]) == (1, 2, 4)
    assert r["collision_ci"] == list(wilson(1, 4)) and r["rs_breach_ci"] == list(wilson(2, 4))
    specs = [(8.0, 10.0)]
    runs = [RunSpec({"a": k}, {"speed_mps": 8.0, "range_m": 10.0, "k": k, "condition": "moderate"}) for k in range(3)]
    recs = [{"result": {"metrics": m(k == 0, False)}} for k in range(3)]
    rows = condition_rows(specs, ("speed_mps", "range_m"), {(8.0, 10.0): [m(False, False)]}, runs, recs,
                          ("perfect", "moderate"))
    assert [(x["condition"], x["encounters"], x["collisions"]) for x in rows] == [("perfect", 1, 0), ("moderate", 3, 1)]
    with pytest.raises(RuntimeError, match="no finished runs"):
        condition_rows(specs, ("speed_mps", "range_m"), {(8.0, 10.0): [m(False, False)]}, [], [], ("perfect", "light"))


def test_baselines_fly_each_turbulence_level_once_without_an_avoider():
    from experiments.condition_cells import baseline_rows, baseline_runs

    def make(v, seed):
        return {"v": v, "seed": seed, "sensors": [{"name": "radar", "preset": "usharp_patch"}]}

    runs = baseline_runs((8.0, 15.0), make, ("perfect", "imperfect", "moderate", "cluttered_moderate"), 2, 0)
    # sensors do not matter without an avoider: one set per turbulence level (none, moderate)
    assert sorted({(r.label["baseline"], r.label["speed_mps"]) for r in runs}) == [
        ("moderate", 8.0), ("moderate", 15.0), ("none", 8.0), ("none", 15.0)]
    assert len(runs) == 8 and all(r.config["planner"]["kind"] == "none" for r in runs)
    assert all(("wind" in r.config) == (r.label["baseline"] == "moderate") for r in runs)
    assert all("imperfect" not in r.config["sensors"][0] for r in runs)
    recs = [{"result": {"metrics": {"collision": r.label["k"] == 0, "close_call": False, "min_separation_m": 1.0,
                                    "max_bank_deg": 0.0}}} for r in runs]
    rows = baseline_rows(runs, recs)
    assert all(x["encounters"] == 2 and x["collisions"] == 1 for x in rows)
