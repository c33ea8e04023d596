"""Imperfect sensors in the closed loop: the example scenario loads and flies, the off switch is the
perfect run bit for bit (seeds included), the shipped scenarios are untouched, latency reaches the
tracker, the schema refuses what a device cannot do, and serial = parallel."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from sensors.devices.detection_model import FALSE_ALARM_ID
from sensors.devices.imperfect import ImperfectSensor
from uavsim.encounter.closed_loop import build, run_encounter
from uavsim.encounter.scenario import (
    ScenarioError,
    config_hash,
    dump_toml,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    seed_sequence,
    set_path,
)
from uavsim.paths import scenarios_dir
from uavsim.sweep import grid_runs, read_results, results_fingerprint, run_sweep

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "experiments" / "scenarios" / "head_on_imperfect.toml"


def _head_on(duration: float) -> dict:
    return set_path(scenario_to_dict(load_scenario(scenarios_dir() / "head_on.toml")), "duration_s", duration)


def test_example_scenario_with_an_imperfect_radar_loads_and_flies():
    s = load_scenario(EXAMPLE)
    assert s.sensors[0].imperfect is not None and s.sensors[0].imperfect.enabled
    assert scenario_from_dict(tomllib.loads(dump_toml(scenario_to_dict(s)))) == s   # the TOML writer keeps it
    s = scenario_from_dict(set_path(scenario_to_dict(s), "duration_s", 14.0))
    world, runner, loop, _ = build(s)
    sen = loop.sensors[0]
    assert isinstance(sen, ImperfectSensor)
    assert sen.config.latency_s == pytest.approx(1 / 90)       # the preset's default: one frame
    assert sen.model.false_alarms_per_scan == 0.05            # the file's override
    runner.run(14.0)
    truths = [d.truth_id for d in loop.detections]
    assert truths.count(FALSE_ALARM_ID) == sen.n_false_alarms > 0
    assert truths.count(0) > 100
    runner.run(40.0)   # on to 40 s: dropouts come at 0.1 per s (none in 14 s for 25 % of seeds)
    assert sen.n_missed + sen.n_silent_scans > 0


def test_off_switch_reproduces_the_perfect_run_bit_for_bit():
    base = _head_on(14.0)   # past the closest approach (t = 12 s): the avoidance is in it
    off = set_path(base, "sensors[0].imperfect", {"enabled": False, "false_alarms_per_scan": 3.0, "latency_s": 0.2})
    s0, s1 = scenario_from_dict(base), scenario_from_dict(off)
    assert s1.sensors[0].imperfect is not None and not s1.sensors[0].imperfect.enabled
    assert (seed_sequence(s0).generate_state(4) == seed_sequence(s1).generate_state(4)).all()
    r0, r1 = run_encounter(s0), run_encounter(s1)
    assert len(r0.detections) == len(r1.detections) > 0
    assert all(a.t_s == b.t_s and a.value.tobytes() == b.value.tobytes() for a, b in zip(r0.detections, r1.detections))
    m0, m1 = r0.metrics.as_dict(), r1.metrics.as_dict()
    assert m0.keys() == m1.keys()
    assert all(m0[k] == m1[k] or (m0[k] != m0[k] and m1[k] != m1[k]) for k in m0)   # NaN = NaN here


def test_shipped_scenarios_resolve_without_the_new_keys():
    """Their resolved data (and so their config hash and seeds) has no imperfect / rcs_m2 / reflectivity
    key: the defaults are None and dropped."""
    for p in scenarios_dir().glob("*.toml"):
        d = scenario_to_dict(load_scenario(p))
        assert all("imperfect" not in x for x in d["sensors"]), p
        assert all("rcs_m2" not in o and "reflectivity" not in o for o in d.get("obstacles", [])), p
        assert config_hash(d) == config_hash(scenario_to_dict(scenario_from_dict(d)))


def test_latency_reaches_the_tracker_late_with_the_measurement_time():
    d = set_path(_head_on(9.0), "sensors[0].imperfect", {"latency_s": 0.05, "false_alarms_per_scan": 0.0,
                                                          "dropout_rate_per_s": 0.0})
    s = scenario_from_dict(d)
    world, runner, loop, _ = build(s)
    seen = []
    hook = loop.hooks[0]
    deliver = hook.deliver

    def spy(t_now_s):   # what the radar's runner hook hands to the tracker, and when
        out = deliver(t_now_s)
        seen.extend((runner.time_s, x.t_s) for x in out)
        return out

    hook.deliver = spy
    runner.run(s.duration_s)
    assert loop.n_detections == len(seen)
    assert len(seen) > 50
    lag = np.array([a - b for a, b in seen])
    assert lag.min() >= 0.05 - 1e-9
    assert lag.max() <= 0.05 + 1 / 90 + s.simulation.physics_dt_s + 1e-9   # the next tick of the sensor


@pytest.mark.parametrize("table,path", [
    ({"probability_of_false_alarm": 1.5}, "sensors[0].imperfect.probability_of_false_alarm"),
    ({"pd_model": "gaussian"}, "sensors[0].imperfect.pd_model"),
    ({"clutter": 1}, "sensors[0].imperfect.clutter"),
])
def test_schema_refuses_bad_tables_naming_the_key(table, path):
    with pytest.raises(ScenarioError, match=path.replace("[", r"\[").replace("]", r"\]")):
        scenario_from_dict(set_path(_head_on(5.0), "sensors[0].imperfect", table))


def test_schema_refuses_false_alarms_for_a_camera():
    d = _head_on(5.0)
    d = set_path(d, "sensors[0]", {"name": "camera_nose", "preset": "d435", "mount": "radar_nose",
                                   "imperfect": {"false_alarms_per_scan": 1.0}})
    with pytest.raises(ScenarioError, match=r"sensors\[0\]\.imperfect\.false_alarms_per_scan"):
        scenario_from_dict(d, check_airframe=False)
    with pytest.raises(ScenarioError, match=r"sensors\[0\]\.imperfect\.pd_model"):
        scenario_from_dict(set_path(d, "sensors[0].imperfect", {"pd_model": "swerling1"}), check_airframe=False)


@pytest.mark.slow
def test_imperfect_runs_bit_identical_serial_and_two_workers(tmp_path):
    base = scenario_to_dict(scenario_from_dict(set_path(scenario_to_dict(load_scenario(EXAMPLE)), "duration_s", 10.0)))
    runs = grid_runs([base], {"seed": [1, 2]})
    a = run_sweep(runs, "uavsim.encounter.closed_loop:run_config", tmp_path / "s.jsonl", backend="serial",
                  progress=False)
    b = run_sweep(runs, "uavsim.encounter.closed_loop:run_config", tmp_path / "p.jsonl", backend="process",
                  workers=2, progress=False)
    assert a.executed == b.executed == 2
    ra, rb = read_results(tmp_path / "s.jsonl"), read_results(tmp_path / "p.jsonl")
    assert results_fingerprint(ra.values()) == results_fingerprint(rb.values())
    n = [rec["result"]["n_detections"] for rec in ra.values()]
    assert n[0] != n[1]
