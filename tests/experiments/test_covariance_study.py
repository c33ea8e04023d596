import json

import numpy as np

from experiments import covariance_study as cs
from experiments.results import all_verdicts


def test_quick_study_writes_results_and_meets_nominal_checks(tmp_path):
    res = cs.run(tmp_path, quick=True, seed=7)
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["experiment"] == "covariance_study" and doc["inputs"]["seed"] == 7
    for case in ("nominal", "stress"):
        for v in cs.VARIANTS:
            assert f"{case}/{v}" in doc["figures"]
    nominal = [c for c in doc["checks"] if c["name"].startswith("nominal")]
    assert nominal and all(c["passed"] for c in nominal), nominal
    assert (tmp_path / "report.md").exists()
    for f in doc["figures"]["plots"]:
        assert (tmp_path / f).stat().st_size > 1000
    fig = doc["figures"]
    # The control group is inconsistent; at 0.05 rad the 1998 covariance is far off while the
    # decorrelated covariance stays close to a filter given the true-position covariance.
    assert not fig["nominal/identity"]["consistent"]
    assert fig["stress/unbiased"]["anees_mean_after_1s"] > 2 * fig["stress/oracle_truth_cov"]["anees_mean_after_1s"]
    assert abs(fig["stress/decorrelated"]["anees_mean_after_1s"] / fig["stress/oracle_truth_cov"]["anees_mean_after_1s"] - 1) < 0.2
    # The recommended line-of-sight EKF: close to the oracle's NEES and better than the oracle's range
    # error (it uses the precise range directly), while the plain EKF is far off at 0.05 rad.
    assert cs.RECOMMENDED == "los_ekf"
    oracle = fig["stress/oracle_truth_cov"]
    assert abs(fig["stress/los_ekf"]["anees_mean_after_1s"] / oracle["anees_mean_after_1s"] - 1) < 0.1
    assert fig["stress/los_ekf"]["rmse_x_m"] < oracle["rmse_x_m"]
    assert fig["stress/ekf"]["anees_mean_after_1s"] > 2 * oracle["anees_mean_after_1s"]
    stress = {c["name"]: c for c in all_verdicts(doc) if c["name"].startswith("stress")}
    assert len(stress) == 2 and all(isinstance(c["passed"], bool) for c in stress.values())
    assert res["inputs"]["n_runs"] == 25


def test_same_seed_bit_identical(tmp_path):
    a = cs.run(tmp_path / "a", quick=True, seed=3)
    b = cs.run(tmp_path / "b", quick=True, seed=3)
    assert json.dumps(a["figures"], default=str) == json.dumps(b["figures"], default=str)
    assert np.isfinite(a["figures"]["nominal/decorrelated"]["rmse_x_m"])


def test_consistent_off_axis_at_large_angular_noise_where_the_ekf_is_not():
    # 200 seeded runs, target 30 m left and 10 m up of the boresight at 86 m, crossing; sigma_angle = 0.05 rad.
    from experiments import covariance_study as cs
    from sensors.consistency import average_bounds, nees
    from sensors.tracking import kalman

    n_runs, n_scans, dt = 200, cs.N_SCANS, 1.0 / cs.RATE_HZ
    rng = np.random.default_rng(77)
    L = np.linalg.cholesky(kalman.process_noise(dt, cs.Q_PSD))
    truth = np.zeros((n_runs, n_scans, 6))
    truth[:, 0] = [80.0, 30.0, 10.0, -10.0, -5.0, 0.0]
    w = rng.standard_normal((n_runs, n_scans, 6)) @ L.T
    for k in range(1, n_scans):
        truth[:, k] = truth[:, k - 1] @ kalman.transition(dt).T + w[:, k]
    sensor = np.zeros((n_scans, 3))
    sensor[:, 0] = cs.AIRCRAFT_SPEED_MPS * np.arange(n_scans) * dt
    sigmas = np.array([cs.RADAR_ACCURACY_M / 3.0, 0.05, 0.05])
    meas = cs.measure(rng, truth, sensor, sigmas)
    after = np.arange(n_scans) * dt > 1.0
    lo, hi = average_bounds(6, n_runs)
    anees = {}
    for v in ("los_ekf", "ekf"):
        X, PP = cs.run_variant(v, meas, sensor, sigmas, dt, cs.Q_PSD)
        anees[v] = nees(truth, X, PP).mean(axis=0)[after].mean()
    assert lo <= anees["los_ekf"] <= hi, anees
    assert anees["ekf"] > 1.5 * hi, anees
