"""The attribution of failures (experiments.attribution): the classes on hand-made records, and a quick run."""

import json
import math

import pytest

from experiments import attribution as A


def _m(collision, closest=0, first=(1.0,)):
    return {"collision": collision, "closest_obstacle": closest, "first_detection_times_s": list(first)}


AVOIDABLE = {"avoidable": True, "latest_decision_s": 5.0}


@pytest.mark.parametrize("sensed, oracle_detected, avoid, expected", [
    (_m(False), _m(False), AVOIDABLE, None),                                    # no collision: nothing to explain
    (_m(True), _m(True), {"avoidable": False, "latest_decision_s": math.nan}, "unavoidable"),
    (_m(True, first=(math.nan,)), _m(False), AVOIDABLE, "coverage"),           # never detected
    (_m(True, first=(6.0,)), _m(False), AVOIDABLE, "coverage"),                 # detected after t* = 5 s
    (_m(True, closest=1, first=(1.0, 7.0)), _m(False), AVOIDABLE, "coverage"),  # the obstacle it hit counts
    (_m(True, first=(1.0,)), _m(True), AVOIDABLE, "planner"),                  # the truth in time did not help
    (_m(True, first=(1.0,)), _m(False), AVOIDABLE, "tracking"),                # the truth in time did
])
def test_classify(sensed, oracle_detected, avoid, expected):
    assert A.classify(sensed, oracle_detected, avoid) == expected


def test_avoidability_of_a_head_on_from_its_truth():
    """A generated head-on is avoidable at t = 0, and flying straight collides (clearance < 0)."""
    from uavsim.encounter.generators import head_on
    from uavsim.encounter.scenario import load_scenario, scenario_to_dict
    from uavsim.paths import scenario_path

    d = head_on(scenario_to_dict(load_scenario(scenario_path("head_on"))), range_m=150.0, obstacle_speed_mps=10.0,
                shape={"kind": "sphere", "radius_m": 2.0})
    a = A.avoidability_run(d)
    assert a["avoidable"] and a["straight_clearance_m"] < 0.0 < a["best_clearance_m"]
    assert 0.0 < a["latest_decision_s"] < 150.0 / 25.0


@pytest.mark.slow
def test_quick_study_classifies_every_collision(tmp_path):
    res = A.run(tmp_path, quick=True, encounters=3, planners=("potential_field", "predictive"))
    assert res["checks"] and all(c["passed"] for c in res["checks"])
    doc = json.loads((tmp_path / "results.json").read_text())
    assert {r["planner"] for r in doc["figures"]["attribution"]} == {"potential_field", "predictive"}
    assert (tmp_path / "attribution.png").stat().st_size > 1000 and (tmp_path / "report.md").exists()


def test_conditions_add_flights_and_leave_the_perfect_ones_as_shipped():
    from experiments import sensor_orientation as ch8
    from experiments.conditions import apply

    scen = ch8.scenarios(ch8.StudyConfig(n_scenarios=2, n_obstacles_max=2), 0)
    plain, avoid = A.plan_runs(scen, ("predictive",))
    both, avoid2 = A.plan_runs(scen, ("predictive",), ("perfect", "moderate"))
    assert [r.key for r in avoid] == [r.key for r in avoid2]  # the limit is the truth's in still air
    perfect = [r for r in both if A.condition_of(r) == "perfect"]
    assert [r.key for r in perfect] == [r.key for r in plain]  # resumes the shipped study's records
    moderate = [r for r in both if A.condition_of(r) == "moderate"]
    assert len(moderate) == len(plain) and not {r.key for r in moderate} & {r.key for r in plain}
    for p, q in zip(plain, moderate):
        assert q.config == apply(p.config, "moderate") and q.label == {**p.label, "condition": "moderate"}


def test_no_avoidance_baselines_fly_each_turbulence_level_once():
    from experiments import sensor_orientation as ch8

    scen = ch8.scenarios(ch8.StudyConfig(n_scenarios=3, n_obstacles_max=2), 0)
    base = A.baseline_flights(scen, ("perfect", "imperfect", "moderate", "cluttered_moderate"))
    assert [(r.label["baseline"], r.label["encounter"]) for r in base] == [
        (level, j) for level in ("none", "moderate") for j in range(3)]
    assert all(r.config["planner"]["kind"] == "none" and r.config["perception"] == {"mode": "oracle"} for r in base)
    assert all(("wind" in r.config) == (r.label["baseline"] == "moderate") for r in base)
