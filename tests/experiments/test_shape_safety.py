"""experiments.shape_safety --quick: outputs, the verdicts recomputed from the trials, the checks hold.

Slow (a whole quick study, ~30-50 s): run by ``python -m pytest -m slow``; fit_rays itself is tested in
tests/sensors/shapes/test_safe_fit.py."""

import csv

import numpy as np
import pytest

from experiments.intervals import wilson
from experiments.results import all_verdicts, read_results
from experiments.shape_safety import random_obstacle, run

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("shape_safety")
    run(out, quick=True, seed=0)
    return out


def _trials(out):
    with open(out / "trials.csv") as fh:
        return list(csv.DictReader(fh))


def test_outputs_exist_and_have_the_results_shape(quick):
    doc = read_results(quick)
    assert doc["experiment"] == "shape_safety" and doc["inputs"]["seed"] == 0
    for name in ("trials.csv", "summary.csv", "report.md", "safety.png"):
        assert (quick / name).stat().st_size > 0
    rows = _trials(quick)
    assert len(rows) == 4 * doc["figures"]["n_trials_per_cell"]
    assert abs(doc["figures"]["hits_per_scan_median"] - 200) <= 8
    assert {r["pattern"] for r in rows} == {"azel", "gnomonic"}


def test_verdicts_are_recomputed_from_the_trials(quick):
    rows = _trials(quick)
    checks = {c["name"]: c for c in all_verdicts(read_results(quick))}
    f = lambda r, k: float(r[k])  # noqa: E731
    for view in ("frontal", "oblique"):
        sel = [r for r in rows if r["view"] == view]
        share = np.mean([f(r, "safe_coverage") >= 0.95 for r in sel])
        assert checks[f"{view}: share of fits with coverage >= 0.95"]["value"] == pytest.approx(share)
        k = int(round(share * len(sel)))
        name = f"{view}: the trials do not refute the 0.95 coverage share (upper end of its 95 % Wilson interval)"
        assert checks[name]["value"] == pytest.approx(wilson(k, len(sel))[1])
    o07 = [f(r, "estimate_iou") for r in rows if r["view"] == "oblique" and f(r, "sigma_m") == 0.07]
    assert checks["oblique sigma 0.07 m: median IoU of the estimate"]["value"] == pytest.approx(np.median(o07))
    pen = max(f(r, "miss_penetration_sigmas") for r in rows)
    assert checks["deepest entry of a miss ray into a safe shape"]["value"] == pytest.approx(pen)
    for c in checks.values():
        target = float(c["target"].split()[-1])
        ok = c["value"] >= target if c["target"].startswith(">=") else c["value"] <= target + 1e-6
        assert c["passed"] == ok, c["name"]


def test_the_checks_hold(quick):
    doc = read_results(quick)
    assert doc["checks"] and all(c["passed"] for c in doc["checks"]), doc["checks"]


def test_the_distribution_is_the_documented_one():
    rng = np.random.default_rng(0)
    shapes = [random_obstacle(rng) for _ in range(2000)]
    sizes = np.array([s.sizes_m for s in shapes])
    exps = np.array([[s.p, s.r] for s in shapes])
    assert sizes.min() >= 0.5 and sizes.max() <= 5.0
    assert np.median(sizes) == pytest.approx(np.sqrt(0.5 * 5.0), rel=0.05)  # log-uniform
    assert exps.min() >= 1.0 and exps.max() <= 8.0
    assert all(s.p == s.q for s in shapes)
    aspect = np.maximum(sizes[:, 0], sizes[:, 1]) / np.minimum(sizes[:, 0], sizes[:, 1])
    assert aspect.max() > 7.0


def test_independent_exponents_draw_p_q_r_apart_and_leave_the_default_draws_alone():
    """``--independent-exponents``: p, q, r each uniform in [1, 8] (eq. 4.40's three), not tied; the
    default distribution's draws are the same numbers as before the option (p = q)."""
    a = [random_obstacle(np.random.default_rng(3)) for _ in range(1)][0]
    rng = np.random.default_rng(3)
    lo, hi = np.log(0.5), np.log(5.0)
    sizes = np.exp(rng.uniform(lo, hi, 3))
    p, r = rng.uniform(1.0, 8.0, 2)
    assert (a.a_m, a.b_m, a.c_m, a.p, a.q, a.r) == (*sizes, p, p, r)
    rng = np.random.default_rng(0)
    shapes = [random_obstacle(rng, independent_exponents=True) for _ in range(2000)]
    pq = np.array([[s.p, s.q, s.r] for s in shapes])
    assert pq.min() >= 1.0 and pq.max() <= 8.0
    assert abs(np.corrcoef(pq[:, 0], pq[:, 1])[0, 1]) < 0.1 and np.mean(np.abs(pq[:, 0] - pq[:, 1])) > 1.5
