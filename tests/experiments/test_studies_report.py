"""experiments.report: markdown tables, CSV and PNG outputs."""

from __future__ import annotations

import csv

import pytest

from experiments.report import (
    Report,
    format_value,
    markdown_table,
    plot_convergence,
    plot_series,
    plot_trajectories,
    write_csv,
)
from experiments.results import Check, read_results


def test_format_value():
    assert [format_value(v) for v in (746.67, 0.0165, 1625.0, 34.6, None, True, 3, "x")] == [
        "746.67", "0.0165", "1625", "34.6", "-", "yes", "3", "x"]


def test_markdown_table_and_csv(tmp_path):
    rows = [{"speed_m_s": 8, "thesis_deg_s": 87.0, "ours_deg_s": 61.25}, {"speed_m_s": 9, "thesis_deg_s": 96.0}]
    md = markdown_table(rows, headers=["V (m/s)", "thesis", "3-D"])
    assert md.splitlines() == ["| V (m/s) | thesis | 3-D |", "|---|---|---|", "| 8 | 87 | 61.25 |", "| 9 | 96 | - |"]
    p = write_csv(tmp_path / "t.csv", rows)
    got = list(csv.DictReader(p.open()))
    assert got[0] == {"speed_m_s": "8", "thesis_deg_s": "87.0", "ours_deg_s": "61.25"} and got[1]["ours_deg_s"] == ""
    with pytest.raises(ValueError, match="markdown_table.headers"):
        markdown_table(rows, headers=["a"])
    with pytest.raises(ValueError, match="write_csv.rows"):
        write_csv(tmp_path / "e.csv", [])


def test_plots_are_png(tmp_path):
    hist = [{"generation": g, "best_fitness": 10.0 - g, "mean_fitness": 12.0 - g} for g in range(4)]
    paths = [
        plot_series(tmp_path / "a.png", {"thesis": ([8, 9], [87, 96])}, "V", "omega"),
        plot_convergence(tmp_path / "b.png", {"GA": hist, "DE": hist}),
        plot_trajectories(tmp_path / "c.png", {"run": [(0, 0), (1, 1)]}, [(0.5, 0.5, 0.2, "obstacle")]),
    ]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 2000


def test_report_text(tmp_path):
    r = Report("Turn capability").paragraph("Beside Table 7.1.").table([{"a": 1.5}], caption="Table 7.1")
    r.image("bank.png", "bank").checks([Check("bank below 60 deg", 51.0, "< 60", "deg", True)])
    text = r.write(tmp_path).read_text()
    assert text.startswith("# Turn capability\n\nBeside Table 7.1.")
    assert "**Table 7.1**" in text and "![bank](bank.png)" in text
    assert "| bank below 60 deg | 51 | < 60 | deg | yes |" in text


def test_wilson_interval_matches_the_closed_form_and_its_limits():
    from experiments.intervals import wilson

    lo, hi = wilson(8, 50)   # the chapter-8 radar failures: 16 % [8, 29]
    assert lo == pytest.approx(0.0834, abs=5e-4) and hi == pytest.approx(0.2852, abs=5e-4)
    assert wilson(0, 50)[0] == 0.0 and wilson(0, 50)[1] == pytest.approx(0.0713, abs=5e-4)   # [0, 7] %
    assert wilson(50, 50)[1] == 1.0
    assert wilson(5, 10, 0.99)[1] - wilson(5, 10, 0.99)[0] > wilson(5, 10)[1] - wilson(5, 10)[0]
    with pytest.raises(ValueError, match="0 <= k <= n"):
        wilson(3, 2)


def test_exact_mcnemar_matches_the_binomial_closed_form():
    from experiments.intervals import mcnemar_exact

    assert mcnemar_exact(0, 5) == pytest.approx(2 / 32)          # 2 P[X <= 0], X ~ B(5, 1/2)
    assert mcnemar_exact(1, 9) == pytest.approx(2 * 11 / 1024)   # 2 (1 + 10) / 2^10
    assert mcnemar_exact(7, 2) == mcnemar_exact(2, 7) == pytest.approx(2 * (1 + 9 + 36) / 512)
    assert mcnemar_exact(3, 3) == 1.0 and mcnemar_exact(0, 0) == 1.0 and mcnemar_exact(1, 0) == 1.0
    with pytest.raises(ValueError, match="only_b"):
        mcnemar_exact(1, -1)


def test_a_study_exits_1_on_a_failed_check_and_never_on_a_finding(tmp_path, capsys):
    from experiments.report import finish
    from experiments.results import Check, Finding, verdicts, write_results

    ok = [Check("mass is positive", 4.0, "> 0", "kg", True), Finding("3-D agrees with Table 8.1", 0.0, "== 1", "", False)]
    write_results(tmp_path, "demo", {"seed": 0}, {}, ok)
    doc = read_results(tmp_path)
    assert [c["name"] for c in doc["checks"]] == ["mass is positive"] and doc["findings"][0]["agrees"] is False
    assert finish(verdicts(ok), tmp_path) == 0
    out = capsys.readouterr().out
    assert "PASS  mass is positive" in out and "differs  3-D agrees with Table 8.1" in out
    assert finish(verdicts(ok + [Check("NEES inside its bounds", 9.0, "<= 7", "", False)])) == 1
    assert "FAIL  NEES inside its bounds" in capsys.readouterr().out
