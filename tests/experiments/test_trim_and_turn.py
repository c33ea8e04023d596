"""The issue's acceptance criteria: level trim, steady turns, course changes (experiments.trim_and_turn --quick)."""

import json

import pytest

from experiments.trim_and_turn import run


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("trim_and_turn")
    return out, run(out, quick=True)


def test_every_acceptance_check_passes(results):
    _, doc = results
    failed = [c for c in doc["checks"] if not c["passed"]]
    assert failed == []
    names = " ".join(c["name"] for c in doc["checks"])
    for case in ("trim_8", "trim_10", "trim_12", "trim_15", "turn_10_20", "turn_10_30", "turn_10_45",
                 "turn_15_20", "turn_15_30", "turn_15_45", "course_8_30", "course_8_45", "course_15_30", "course_15_45"):
        assert case + ":" in names
    assert len(doc["checks"]) == 4 * 3 + 6 * 4 + 4 * 3


def test_outputs_written(results):
    out, doc = results
    assert json.loads((out / "results.json").read_text())["experiment"] == "trim_and_turn"
    assert doc["inputs"]["seed"] == 0 and "mujoco" in doc["inputs"]["versions"]
    for f in ("table.csv", "table.md", "ground_tracks.png", "bank.png", "altitude.png",
              "turn_15_45/trajectory.csv", "course_8_30/trajectory.csv", "trim_12/trajectory.csv"):
        assert (out / f).stat().st_size > 100, f


@pytest.mark.slow
def test_full_length_acceptance(tmp_path):
    """The full windows (60 s trim, 40 s turns) -- CI's slow step."""
    doc = run(tmp_path, quick=False)
    assert [c for c in doc["checks"] if not c["passed"]] == []
