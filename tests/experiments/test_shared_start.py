"""The designs of one chapter-8 encounter flown with their common start once (uavsim.encounter.shared_prefix): the
records must be those of flying each design alone, bit for bit."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from experiments import sensor_orientation as so
from uavsim.encounter.closed_loop import run_config
from uavsim.encounter.scenario import config_hash, seed_sequence_for
from uavsim.encounter.shared_prefix import group_key, run_group, shareable
from uavsim.provenance import jsonable
from uavsim.sweep import Grouping, ResultStore, RunSpec, run_sweep

_MEASURED = ("cpu_s", "shared_until_s")
_CFG = so.StudyConfig(n_scenarios=3, duration_s=10.0, time_to_cpa_max_s=8.0, n_obstacles_max=3, workers=1)


@pytest.fixture(scope="module")
def encounters():
    return so.scenarios(_CFG, 0)


def _designs(sc, kind, angles):
    out = []
    for a in angles:
        c = copy.deepcopy(sc)
        c["sensors"] = so.pair(kind, a)
        c["seed_stream"] = c["name"]
        out.append(c)
    return out


def _plain(r):
    """A result as a sweep stores it (non-finite numbers as strings), without the measurements."""
    return json.dumps(jsonable({k: v for k, v in r.items() if k not in _MEASURED}), sort_keys=True)


@pytest.mark.parametrize("kind", [so.SensorSet.TWO_LASERS_ONE_RADAR, so.SensorSet.TWO_LASERS])
def test_group_gives_each_design_its_own_flight_bit_for_bit(encounters, kind):
    forked_mid_flight = 0
    for sc in encounters:
        configs = _designs(sc, kind, [0.0, 12.5, 30.0, 61.3, 90.0])
        assert shareable(configs) is None
        got = run_group(configs)
        alone = [run_config(c, seed_sequence_for(c)) for c in configs]
        assert [_plain(r) for r in got] == [_plain(r) for r in alone]
        shared = [r["shared_until_s"] for r in got]
        assert all(0.0 <= t <= r["sim_time_s"] for t, r in zip(shared, got))
        forked_mid_flight += sum(0.0 < t < r["sim_time_s"] for t, r in zip(shared, got))
        assert all(r["cpu_s"] > 0 for r in got)
    assert forked_mid_flight >= 3   # the forks were exercised, not only whole-flight copies


def test_designs_of_one_encounter_share_their_random_numbers(encounters):
    a, b = _designs(encounters[0], so.SensorSet.TWO_LASERS_ONE_RADAR, [10.0, 40.0])
    qa, qb = seed_sequence_for(a), seed_sequence_for(b)
    assert (qa.entropy, qa.spawn_key) == (qb.entropy, qb.spawn_key)
    for c in (a, b):
        c.pop("seed_stream")
    qa, qb = seed_sequence_for(a), seed_sequence_for(b)
    assert qa.spawn_key != qb.spawn_key    # without a stream: the whole config, as before
    # the empty default leaves every existing config's hash (its cache key and its seeds) as it was
    assert config_hash({**a, "seed_stream": ""}) == config_hash(a)


def test_group_key_and_shareable_refuse_what_cannot_share(encounters):
    a, b = _designs(encounters[0], so.SensorSet.TWO_LASERS_ONE_RADAR, [10.0, 40.0])
    assert group_key(a) == group_key(b) is not None
    other = copy.deepcopy(b)
    other["sensors"][0]["azimuth_deg"] = 5.0    # the radar: not a laser, a different flight from the start
    assert group_key(other) != group_key(a)
    assert group_key({k: v for k, v in a.items() if k != "seed_stream"}) is None
    radars = _designs(encounters[0], so.SensorSet.TWO_RADARS, [10.0])[0]
    assert group_key(radars) is None   # no laser
    pred = [copy.deepcopy(c) for c in (a, b)]
    for c in pred:
        c["planner"]["kind"] = "predictive"
    assert "predictive" in shareable(pred)
    assert shareable([a, other]) is not None


def test_group_that_cannot_share_flies_each_design_alone(encounters):
    a, b = _designs(encounters[1], so.SensorSet.TWO_LASERS_ONE_RADAR, [10.0, 40.0])
    b = copy.deepcopy(b)
    b["sensors"][0]["azimuth_deg"] = 5.0
    got = run_group([a, b])
    assert [_plain(r) for r in got] == [_plain(run_config(c, seed_sequence_for(c))) for c in (a, b)]
    assert [r["shared_until_s"] for r in got] == [0.0, 0.0]


def test_sweep_grouping_records_what_flying_alone_records(tmp_path, encounters):
    runs = [RunSpec(c, {"beta": c["sensors"][1]["azimuth_deg"]}) for sc in encounters[:2]
            for c in _designs(sc, so.SensorSet.TWO_LASERS_ONE_RADAR, [0.0, 25.0, 50.0])]
    grouped, alone = tmp_path / "grouped.jsonl", tmp_path / "alone.jsonl"
    s1 = run_sweep(runs, so.RUN_FN, grouped, backend="serial", progress=False,
                   grouping=Grouping(group_key, so.GROUP_FN))
    s2 = run_sweep(runs, so.RUN_FN, alone, backend="serial", progress=False)
    assert s1.executed == s2.executed == 6
    with ResultStore(grouped) as g, ResultStore(alone) as a:
        assert sorted(g.records) == sorted(a.records) == sorted(r.key for r in runs)
        for k in a.records:
            assert _plain(g.records[k]["result"]) == _plain(a.records[k]["result"])
            assert g.records[k]["label"] == a.records[k]["label"]
    # resumable: nothing flown again
    assert run_sweep(runs, so.RUN_FN, grouped, backend="serial", progress=False,
                     grouping=Grouping(group_key, so.GROUP_FN)).executed == 0


def test_grouping_checks_its_size():
    with pytest.raises(ValueError, match="max_size"):
        Grouping(group_key, so.GROUP_FN, max_size=0)


def test_laser_group_watch_refuses_more_rays_than_the_mask_holds(encounters):
    from sensors.devices.laser_group import LaserGroupHook
    from sensors.devices.mount import Mount
    from uavsim.encounter.closed_loop import build
    from uavsim.encounter.scenario import scenario_from_dict

    c = _designs(encounters[0], so.SensorSet.TWO_LASERS, [20.0])[0]
    _, _, loop, _ = build(scenario_from_dict(c, check_airframe=False), record=False)
    (group,) = [h for h in loop.hooks if isinstance(h, LaserGroupHook)]
    mounts = [[Mount("laser_left", 1.0), Mount("laser_right", -1.0)]] * 31
    with pytest.raises(ValueError, match="at most 30"):
        group.watch_mounts(mounts, lambda t, ks: None)
    group.watch_mounts(mounts[:30], lambda t, ks: None)
    assert group._table.shape == (62, 8) and np.array_equal(group._table[2], group._table[60])


def test_sweep_grouping_on_worker_processes_records_what_serial_records(tmp_path, encounters):
    # the forks happen inside the pool's spawned workers
    runs = [RunSpec(c) for c in _designs(encounters[2], so.SensorSet.TWO_LASERS, [0.0, 20.0, 45.0, 70.0])]
    g = Grouping(group_key, so.GROUP_FN, max_size=2)   # two groups: one per worker
    run_sweep(runs, so.RUN_FN, tmp_path / "pool.jsonl", backend="process", workers=2, progress=False, grouping=g)
    run_sweep(runs, so.RUN_FN, tmp_path / "serial.jsonl", backend="serial", progress=False)
    with ResultStore(tmp_path / "pool.jsonl") as p, ResultStore(tmp_path / "serial.jsonl") as s:
        assert sorted(p.records) == sorted(s.records)
        assert all(_plain(p.records[k]["result"]) == _plain(s.records[k]["result"]) for k in s.records)


def test_cli_sweep_with_common_random_numbers_records_each_point_as_flown_alone(tmp_path, capsys):
    from uavsim.cli import main

    out = tmp_path / "crn.jsonl"
    assert main(["sweep", "standard", "--set", "sensors[1].azimuth_deg=10,40,69.2", "--set", "duration_s=12",
                 "--common-random-numbers", "--backend", "serial", "--no-progress", "--out", str(out)]) == 0
    assert "3 run now" in capsys.readouterr().out
    recs = [json.loads(x) for x in out.read_text().splitlines()]
    assert len(recs) == 3
    with ResultStore(out) as store:
        configs = []
        for r in recs:
            (cfg,) = [c for c in _standard_points(tmp_path) if config_hash(c) == r["key"]]
            configs.append(cfg)
            assert set(store.records[r["key"]]["result"]) == set(run_config(cfg, seed_sequence_for(cfg)))
            assert _plain(store.records[r["key"]]["result"]) == _plain(run_config(cfg, seed_sequence_for(cfg)))
    assert len({c["seed_stream"] for c in configs}) == 1


def _standard_points(tmp_path):
    from uavsim.encounter.scenario import load_scenario, scenario_from_dict, scenario_to_dict
    from uavsim.paths import scenarios_dir
    from uavsim.sweep import grid_runs

    base = scenario_to_dict(load_scenario(scenarios_dir() / "standard.toml"))
    return [scenario_to_dict(scenario_from_dict(r.config)) for r in grid_runs(
        [base], {"sensors[1].azimuth_deg": [10, 40, 69.2], "duration_s": [12]}, common_random_numbers=True)]


def test_without_fork_every_design_flies_alone_with_the_same_records(encounters, monkeypatch):
    import uavsim.encounter.shared_prefix as sp

    configs = _designs(encounters[0], so.SensorSet.TWO_LASERS_ONE_RADAR, [0.0, 45.0, 90.0])
    shared = run_group(configs)
    monkeypatch.setattr(sp, "_CAN_FORK", False)   # another platform (macOS, Windows): no os.fork
    assert group_key(configs[0]) is None and "Linux" in shareable(configs)
    alone = run_group(configs)
    assert [_plain(r) for r in alone] == [_plain(r) for r in shared]
    assert [r["shared_until_s"] for r in alone] == [0.0, 0.0, 0.0]
