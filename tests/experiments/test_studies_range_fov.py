"""Thesis 7.4 and 7.5 in 3-D: the --quick range and FOV studies end to end (slow).

Needs uavsim.encounter.scenario.SensorConfig.max_range_m / fov_h_deg (sensor-overrides.patch).
"""

from __future__ import annotations

import pytest

from experiments.results import all_verdicts, read_results

pytestmark = pytest.mark.slow


def test_range_study_quick(tmp_path):
    from experiments.range_study import run

    run(tmp_path, quick=True)
    doc = read_results(tmp_path)
    rows = {(r["speed_m_s"], r["range_m"]): r for r in doc["figures"]["rows"]}
    assert set(rows) == {(8.0, 10.0), (8.0, 120.0), (15.0, 10.0), (15.0, 120.0)}
    checks = {c["name"]: c for c in all_verdicts(doc)}
    assert checks["3-D: the 120 m radar (uSharp Patch) avoids R_s at 8 and 15 m/s (thesis 7.4 conclusion)"]["passed"]
    assert checks["3-D: first detection of the 120 m radar within one scan of 120 m"]["passed"]
    for v in (8.0, 15.0):
        assert rows[(v, 10.0)]["airframe_first_detection_m"] <= 11.0  # the range override took effect
    report = (tmp_path / "report.md").read_text()
    assert "Thesis 7.4 verdicts beside the point-mass and 3-D results" in report
    for png in ("trajectories_8mps.png", "trajectories_15mps.png", "separation_vs_range.png"):
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG"


def test_fov_study_quick(tmp_path):
    from experiments.fov_study import run

    run(tmp_path, quick=True)
    doc = read_results(tmp_path)
    rows = {r["fov_deg"]: r for r in doc["figures"]["rows"]}
    assert set(rows) == {0.0, 30.0, 35.0}
    assert [r["thesis_rs_breached"] for r in doc["figures"]["rows"]] == [True, True, False]
    assert rows[0.0]["lidar_timing"] == "fixed laser"
    assert len(doc["checks"]) == 0 and len(doc["findings"]) == 2   # the 3-D outcome and the thesis comparison
    assert all(isinstance(c["passed"], bool) for c in doc["checks"])
    assert all(isinstance(f["agrees"], bool) for f in doc["findings"])
    assert "Thesis 7.5 verdicts beside the 3-D results" in (tmp_path / "report.md").read_text()
    assert (tmp_path / "trajectories_8mps_thesis.png").read_bytes()[:4] == b"\x89PNG"


def test_range_study_under_conditions_keeps_the_perfect_rows(tmp_path):
    """--conditions adds rows per condition; the perfect rows (and the thesis's checks) are the study's own."""
    from experiments.range_study import run

    plain, cond = tmp_path / "plain", tmp_path / "cond"
    run(plain, quick=True)
    run(cond, quick=True, conditions=("cluttered_moderate",))
    a, b = read_results(plain), read_results(cond)
    assert a["figures"]["rows"] == b["figures"]["rows"]
    rows = b["figures"]["condition_rows"]
    assert [(r["condition"], r["speed_mps"], r["range_m"]) for r in rows] == [
        (c, v, r) for c in ("perfect", "cluttered_moderate") for v in (8.0, 15.0) for r in (10.0, 120.0)]
    assert all(r["encounters"] == 1 for r in rows)
    assert any("cluttered sensors, moderate turbulence" in f["name"] for f in b["findings"])
    assert (cond / "range_conditions.png").read_bytes()[:4] == b"\x89PNG"
    assert "Under imperfect sensors and turbulence" in (cond / "report.md").read_text()
