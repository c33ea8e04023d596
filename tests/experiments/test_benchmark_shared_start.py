"""experiments.benchmark_shared_start at its quick size."""


def test_quick_benchmark_shares_part_of_each_flight_and_keeps_every_record(capsys):
    from experiments.benchmark_shared_start import main, measure

    assert main(["--quick"]) == 0
    assert "records identical" in capsys.readouterr().out
    m = measure(1, 3, duration_s=10.0)
    assert m["records_identical"] and m["designs"] == 3
    assert 0.0 < m["mean_share_of_flight_shared"] <= 1.0 and m["cpu_s_per_design_grouped"] > 0.0
