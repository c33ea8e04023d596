"""experiments.benchmark_planner at a tiny size."""


def test_benchmark_runs_at_tiny_size_through_the_field_path():
    from experiments.benchmark_planner import time_planning_step

    out = time_planning_step(n_obstacles=20, repeats=2)
    assert out["n_obstacles"] == 20 and out["threats"] >= 3 and out["engaged"] >= 3
    assert out["step_median_us"] > 0.0
