"""experiments.shape_fitting --quick: outputs, verdicts consistent with the trials, the verdicts themselves.

Slow (a whole study): run by ``python -m pytest -m slow``; the fitter itself is tested in test_fitting.py."""

import csv
import math

import numpy as np
import pytest

from experiments.intervals import wilson
from experiments.results import all_verdicts, read_results
from experiments.shape_fitting import run

pytestmark = pytest.mark.slow   # the fixture runs the whole --quick study (~20-60 s): CI's second step

FRONTAL = "frontal: fraction of trials with coverage >= 0.95 and volume <= 2x true"


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("shape_fitting")
    run(out, quick=True, seed=0)
    return out


def _trials(out):
    with open(out / "trials.csv") as fh:
        return list(csv.DictReader(fh))


def test_outputs_exist_and_have_the_results_shape(quick):
    doc = read_results(quick)
    assert doc["experiment"] == "shape_fitting" and doc["inputs"]["seed"] == 0
    for name in ("trials.csv", "summary.csv", "report.md", "iou_distributions.png",
                 "cross_section_oblique_box.png", "cross_section_frontal_cylinder.png"):
        assert (quick / name).stat().st_size > 0
    rows = _trials(quick)
    assert len(rows) == 8 * doc["figures"]["n_trials_per_cell"]
    assert abs(doc["figures"]["returns_per_scan_median"] - 200) <= 6


def test_verdicts_are_recomputed_from_the_trials(quick):
    rows = _trials(quick)
    checks = {c["name"]: c for c in all_verdicts(read_results(quick))}
    f = lambda r, k: float(r[k])  # noqa: E731
    obl07 = [f(r, "fit_iou") for r in rows if r["view"] == "oblique" and f(r, "sigma_m") == 0.07]
    fr = [r for r in rows if r["view"] == "frontal"]
    safe = np.mean([(f(r, "fit_coverage") >= 0.95) and (f(r, "fit_volume_ratio") <= 2.0) for r in fr])
    warm = [f(r, "fit_time_warm_ms") for r in rows]
    assert checks["oblique sigma 0.07 m: median IoU"]["value"] == pytest.approx(np.median(obl07))
    assert checks[FRONTAL]["value"] == pytest.approx(safe)
    assert checks["warm-started fit time, median"]["value"] == pytest.approx(np.median(warm))
    for c in checks.values():
        target = float(c["target"].split()[-1])
        ok = c["value"] >= target if c["target"].startswith(">=") else c["value"] <= target
        assert c["passed"] == ok, c["name"]
    # the fitter beats the thesis baseline where the baseline has something to say
    base07 = [f(r, "base_iou") for r in rows if r["view"] == "oblique" and f(r, "sigma_m") == 0.07]
    assert np.median(obl07) > np.median(base07) + 0.05


def _names():
    return ["oblique sigma 0.07 m: median IoU", "oblique sigma 0.07 m: fraction of trials with IoU > 0.8",
            "oblique sigma 0.2 m: median IoU", "oblique sigma 0.2 m: fraction of trials with IoU > 0.8",
            FRONTAL, "frontal, after a second view 30 deg apart: median IoU"]


@pytest.mark.parametrize("name", _names())
def test_quick_verdicts(quick, name):
    """The acceptance verdicts on the quick run (6 trials per cell). Timing is not asserted (benchmarks print it)."""
    check = {c["name"]: c for c in all_verdicts(read_results(quick))}[name]
    if name == FRONTAL:
        # 24 frontal trials in the quick run (one trial is 0.042 of the fraction): the quick run can only
        # show that its sample does not refute the 0.95 target, i.e. that the target lies below the upper
        # end of the sample's 95 % Wilson interval; the full run (160 trials) is what measures it.
        n = sum(1 for r in _trials(quick) if r["view"] == "frontal")
        k = round(check["value"] * n)
        assert wilson(k, n)[1] >= 0.95, f"{name}: {k}/{n} refutes the 0.95 target"
    else:
        assert check["passed"], f"{name}: {check['value']} (target {check['target']})"
    assert math.isfinite(check["value"])
