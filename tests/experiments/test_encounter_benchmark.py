"""experiments.benchmark_closed_loop at its quick size: structure of the figures (no timing assertions)."""

import json

import pytest


@pytest.mark.slow
def test_benchmark_quick_writes_stage_costs(tmp_path):
    from experiments.benchmark_closed_loop import STANDARD, run, with_obstacles
    from uavsim.encounter.scenario import load_scenario

    res = run(tmp_path, quick=True)
    std = res["standard"]
    assert std["sim_time_s"] == pytest.approx(10.0)
    for stage in ("physics (mj_step + runner loop)", "aerodynamics", "sensor radar_nose",
                  "sensor laser_left+laser_right", "tracking", "fitting", "planning"):
        assert stage in std["stages"] and std["stages"][stage]["calls"] > 0
    assert "fitting" not in res["no_fitting"]["stages"]
    assert res["rays_fitter"]["stages"]["fitting"]["calls"] > 0   # the default fitter's row beside the points one
    assert std["rtf_cpu"] > 0 and std["rtf_cpu_median"] > 0 and len(std["rtf_all"]) == std["repeats"]
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["checks"][0]["name"].startswith("standard encounter real-time factor")
    assert len(with_obstacles(load_scenario(STANDARD), 50).obstacles) == 50
    pair = res["paired_jsbsim"]
    if pair is not None:   # with JSBSim installed: each round's ratio is its two figures' quotient
        assert len(pair["ratios"]) == 2
        for q, e, j in zip(pair["ratios"], pair["encounter_rtf_cpu"], pair["jsbsim_rtf_cpu"]):
            assert q == pytest.approx(e / j) and e > 0 and j > 0
        assert doc["checks"][1]["value"] == pytest.approx(pair["median"])
