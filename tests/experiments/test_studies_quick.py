"""The studies' --quick versions, end to end on the closed loop (slow: minutes of flight)."""

from __future__ import annotations

import csv
import json
import math

import pytest

from experiments import thesis_tables as tt
from experiments.results import all_verdicts, read_results

pytestmark = pytest.mark.slow


def _checks(out):
    return {c["name"]: c for c in all_verdicts(read_results(out))}


def test_turn_capability_quick(tmp_path):
    from experiments.turn_capability import run

    res = run(tmp_path, quick=True)
    doc = read_results(tmp_path)
    assert doc["experiment"] == "turn_capability" and doc["inputs"]["seed"] == 0
    failed = [c["name"] for c in doc["checks"] if not c["passed"]]
    assert not failed, failed
    rows = {r["speed_m_s"]: r for r in doc["figures"]["rows"]}
    assert set(rows) == {8.0, 15.0}
    thesis = {float(r.speed_m_s): r for r in tt.TABLE_7_1}
    for v, r in rows.items():
        assert r["thesis_omega_deg_s"] == thesis[v].angular_velocity_deg_s
        assert r["airframe_status"] in ("found", "below_range")
        bank = r["airframe_bank_deg"]
        assert 2.0 <= bank <= r["bank_ceiling_deg"]
        assert r["airframe_omega_deg_s"] == pytest.approx(math.degrees(9.81 * math.tan(math.radians(bank)) / v))
        assert r["airframe_max_bank_used_deg"] <= bank + 1.0  # the autopilot respects the limit
    report = (tmp_path / "report.md").read_text()
    assert "Table 7.1" in report and "| 8 | 87 | 51.1 |" in report and "| 15 | 168 | 77.4 |" in report
    with open(tmp_path / "turn_capability.csv") as fh:
        assert len(list(csv.DictReader(fh))) == 2
    for png in ("turn_rate_vs_speed.png", "bank_vs_speed.png"):
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG"
    # resumable and deterministic: a second run flies nothing new and finds the same
    again = run(tmp_path, quick=True)
    assert again["figures"]["airframe_encounters_flown"] == 0
    assert again["figures"]["rows"] == json.loads(json.dumps(res["figures"]["rows"]))


def test_sensor_orientation_tiny(tmp_path):
    from experiments.sensor_orientation import QUICK, run

    res = run(tmp_path, quick=True, sets=("two_lasers_one_radar",), free=True, config=QUICK)
    checks = _checks(tmp_path)
    projection = "one full optimisation of one set, projected on 2 idle workers (all designs distinct)"
    failed = [n for n, c in checks.items() if not c["passed"] and n != projection]
    assert not failed, failed
    assert projection in checks and checks[projection]["value"] > 0
    (study,) = res["figures"]["studies"]
    assert study["table"] == "8.3" and 0.0 <= study["optimum_deg"] <= 90.0
    labels = [r["configuration"] for r in study["rows"]]
    assert labels[0] == "one radar" and any("69.2" in lab for lab in labels)
    thesis_rows = [r for r in study["rows"] if r["fitness_thesis"] is not None]
    assert [r["fitness_thesis"] for r in thesis_rows] == [1625, 1660, 304]
    for r in study["rows"]:
        assert r["fitness_3d"] >= 0 and 0.0 <= r["failure_pct_3d"] <= 100.0
    hist = study["optimisation"]["history"]
    assert len(hist) == QUICK.generations + 1
    # paired on the same encounters: the discordant counts add up to each configuration's collisions
    rows_by = {r["configuration"]: r for r in study["rows"]}
    assert study["paired"] and study["paired"][0]["a"] == study["rows"][-1]["configuration"]
    for p in study["paired"]:
        for side, only in (("a", "only_a"), ("b", "only_b")):
            assert p[only] + p["both"] == round(rows_by[p[side]]["failure_pct_3d"] * QUICK.n_scenarios / 100)
        assert 0.0 < p["p_value"] <= 1.0
    free = res["figures"]["free"]
    assert free["de"]["n_evaluations"] <= free["ga"]["n_evaluations"]
    report = (tmp_path / "report.md").read_text()
    assert "Thesis Table 8.3 beside the 3-D result" in report and "| one radar | 1625 |" in report
    for png in ("convergence_two_lasers_one_radar.png", "convergence_free.png"):
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "table_8_3_two_lasers_one_radar.csv").exists()
    assert res["figures"]["cpu_s_per_encounter"] > 0


def test_sensor_orientation_cost_measurement(tmp_path):
    from experiments.sensor_orientation import StudyConfig, measure_cost

    cfg = StudyConfig(n_scenarios=2, duration_s=10.0, time_to_cpa_max_s=8.0, n_obstacles_max=2, workers=1)
    doc = measure_cost(tmp_path, workers=1, config=cfg)
    assert doc["n_encounters"] == 2 and doc["cpu_s_min"] > 0
    assert doc["cpu_s_per_simulated_s"] == pytest.approx(doc["cpu_s_mean"] / 10.0)
    assert doc["projected_full_optimisation_s"] == pytest.approx(
        doc["cpu_s_per_simulated_s"] * 24.0 * doc["full_designs_upper_bound"] * 50 / 2)
    assert doc["projected_full_optimisation_plateau_s"] == pytest.approx(
        doc["cpu_s_per_simulated_s"] * 24.0 * doc["full_designs_plateau"] * 50 / 2)
    assert json.loads((tmp_path / "cost.json").read_text())["n_encounters"] == 2


def test_sensor_orientation_thesis_configurations_tiny(tmp_path):
    from experiments.sensor_orientation import StudyConfig, run_baselines

    cfg = StudyConfig(n_scenarios=2, duration_s=10.0, time_to_cpa_max_s=8.0, n_obstacles_max=2, workers=2)
    res = run_baselines(tmp_path, config=cfg)
    tables = {t["table"]: t["rows"] for t in res["figures"]["tables"]}
    assert [r["fitness_thesis"] for r in tables["8.1"]] == [1625, 1051, 746]
    assert [r["fitness_thesis"] for r in tables["8.2"]] == [1753, 348]
    assert [r["fitness_thesis"] for r in tables["8.3"]] == [1625, 1660, 304]
    # the single forward radar is one configuration: the same 3-D numbers in Tables 8.1 and 8.3
    assert tables["8.1"][0]["fitness_3d"] == tables["8.3"][0]["fitness_3d"]
    assert res["figures"]["encounters_flown"] == 2 * 7  # 8 rows, the forward radar shared by 8.1 and 8.3
    assert len(res["checks"]) + len(res["findings"]) == 3 and len(res["findings"]) == 3   # all three: Table order
    assert all(isinstance(c["agrees"], bool) for c in res["findings"])
    report = (tmp_path / "report.md").read_text()
    for n in ("8.1", "8.2", "8.3"):
        assert f"Thesis Table {n} beside the 3-D result" in report
