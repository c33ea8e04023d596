"""uavsim.sweep: bit-identical serial vs parallel, kill-and-resume, torn lines."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from uavsim.sweep import (
    RunSpec,
    grid_runs,
    parse_set_option,
    read_results,
    results_fingerprint,
    run_seed_sequence,
    run_sweep,
)

BASE = {"name": "demo", "seed": 7, "steps": 2000}


def test_grid_and_set_option_parsing():
    assert parse_set_option("aircraft.airspeed_mps=10,12.5") == ("aircraft.airspeed_mps", [10, 12.5])
    assert parse_set_option("tracking.tracker=cmkf,ekf")[1] == ["cmkf", "ekf"]
    assert parse_set_option("obstacles[0].velocity_mps=[0,-10,0];[1,2,3]")[1] == [[0, -10, 0], [1, 2, 3]]
    runs = grid_runs([BASE], {"x": [1, 2, 3]}, repeat=2)
    assert len(runs) == 6 and len({r.key for r in runs}) == 6
    assert {r.config["seed"] for r in runs} == {7, 8}


def test_seed_sequence_from_seed_and_key_only():
    a = run_seed_sequence({**BASE, "x": 1}).generate_state(4)
    assert (a == run_seed_sequence({**BASE, "x": 1}).generate_state(4)).all()
    assert not (a == run_seed_sequence({**BASE, "x": 2}).generate_state(4)).all()  # same seed, other run


def test_serial_and_two_workers_bit_identical(tmp_path):
    runs = grid_runs([BASE], {"x": list(range(8))})
    s = run_sweep(runs, "sweep_helpers:demo_run", tmp_path / "serial.jsonl", backend="serial", progress=False)
    p = run_sweep(runs, "sweep_helpers:demo_run", tmp_path / "par.jsonl", backend="process", workers=2,
                  progress=False)
    assert s.executed == p.executed == 8
    a, b = read_results(tmp_path / "serial.jsonl"), read_results(tmp_path / "par.jsonl")
    assert results_fingerprint(a.values()) == results_fingerprint(b.values())
    # and a second call runs nothing
    again = run_sweep(runs, "sweep_helpers:demo_run", tmp_path / "par.jsonl", backend="process", workers=2,
                      progress=False)
    assert again.executed == 0 and again.already_done == 8


def test_torn_last_line_is_dropped_and_rerun(tmp_path):
    runs = grid_runs([BASE], {"x": [1, 2, 3]})
    out = tmp_path / "r.jsonl"
    run_sweep(runs, "sweep_helpers:demo_run", out, backend="serial", progress=False)
    text = out.read_text().splitlines(keepends=True)
    out.write_text("".join(text[:2]) + text[2][: len(text[2]) // 2])  # a run killed mid-write
    assert len(read_results(out)) == 2
    s = run_sweep(runs, "sweep_helpers:demo_run", out, backend="serial", progress=False)
    assert s.executed == 1 and len(out.read_text().splitlines()) == 3
    assert all(json.loads(line) for line in out.read_text().splitlines())


_SCRIPT = """
import sys, time
sys.path.insert(0, sys.argv[2])   # the tests folder: sweep_helpers
from sweep_helpers import demo_run
from uavsim.sweep import grid_runs, run_sweep

def stalls_after_three(config, seeds):   # the 4th run never finishes: the sweep is killed in it
    if config["x"] >= 3:
        time.sleep(3600)
    return demo_run(config, seeds)

runs = grid_runs([{"name": "demo", "seed": 7, "steps": 2000}], {"x": list(range(10))})
run_sweep(runs, stalls_after_three, sys.argv[1], backend="serial", progress=False)
"""


def test_killed_sweep_resumes_without_redoing_finished_runs(tmp_path):
    """SIGKILL while the 4th run is in progress (deterministic: the run function stalls there), then
    resume on 2 workers: the 3 finished runs are kept, the other 7 run once, results as a fresh sweep."""
    out = tmp_path / "k.jsonl"
    proc = subprocess.Popen([sys.executable, "-c", _SCRIPT, str(out), str(Path(__file__).resolve().parent)],
                            start_new_session=True)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None:
            if out.exists() and out.read_bytes().count(b"\n") >= 3:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep ended by itself"
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    k = len(read_results(out))
    assert k == 3
    runs = grid_runs([{"name": "demo", "seed": 7, "steps": 2000}], {"x": list(range(10))})
    s = run_sweep(runs, "sweep_helpers:demo_run", out, backend="process", workers=2, progress=False)
    assert s.already_done == 3 and s.executed == 7
    lines = out.read_text().splitlines()
    keys = [json.loads(x)["key"] for x in lines]
    assert len(lines) == 10 and len(set(keys)) == 10  # no run written twice
    fresh = tmp_path / "fresh.jsonl"
    run_sweep(runs, "sweep_helpers:demo_run", fresh, backend="serial", progress=False)
    assert results_fingerprint(read_results(out).values()) == results_fingerprint(read_results(fresh).values())


def test_ray_backend_without_ray_is_a_clear_error(tmp_path):
    try:
        import ray  # noqa: F401
        pytest.skip("ray is installed")
    except ImportError:
        pass
    with pytest.raises(RuntimeError, match=r"pip install 'uavsim\[ray\]'"):
        run_sweep([RunSpec({**BASE, "x": 1})], "sweep_helpers:demo_run", tmp_path / "r.jsonl", backend="ray",
                  progress=False)
    with pytest.raises(ValueError, match="backend"):
        run_sweep([], "sweep_helpers:demo_run", tmp_path / "r.jsonl", backend="dask")


def test_uavsim_sweep_cli_grid_resume_and_bad_set(tmp_path, capsys):
    from pathlib import Path

    from uavsim.cli import main

    scen = str(Path(__file__).resolve().parents[1] / "uavsim" / "scenarios" / "head_on.toml")
    out = tmp_path / "s.jsonl"
    args = ["sweep", scen, "--set", "aircraft.airspeed_mps=12,15", "--set", "duration_s=3", "--repeat", "2",
            "--out", str(out), "--backend", "serial", "--no-progress"]
    assert main(args) == 0
    recs = [json.loads(x) for x in out.read_text().splitlines()]
    assert len(recs) == 4
    assert {(r["label"]["aircraft.airspeed_mps"], r["label"]["seed"]) for r in recs} == {(12, 1), (12, 2), (15, 1), (15, 2)}
    assert "4 runs (0 already" in capsys.readouterr().out
    assert main(args) == 0
    assert "4 runs (4 already" in capsys.readouterr().out and len(out.read_text().splitlines()) == 4
    bad = ["sweep", scen, "--set", "aircraft.airspeed_mps=fast", "--out", str(out), "--no-progress"]
    assert main(bad) == 2
    assert "aircraft.airspeed_mps = 'fast': expected a number" in capsys.readouterr().err


def test_progress_bar_reports_counts(tmp_path):
    import io

    from uavsim.sweep import progress_bar

    buf = io.StringIO()
    bar = progress_bar(4, 1, stream=buf)
    for _ in range(3):
        bar.update()
    bar.close()
    text = buf.getvalue()
    assert "1/4" in text and "4/4" in text and "run/s" in text


def test_a_file_that_is_not_a_results_file_is_refused_never_truncated(tmp_path):
    from uavsim.sweep import ResultsFileError

    notes = tmp_path / "notes.md"
    notes.write_text("# my notes\n\nimportant\n")
    runs = grid_runs([BASE], {"x": [1, 2]})
    with pytest.raises(ResultsFileError, match=r"notes\.md, line 1: not a sweep record"):
        run_sweep(runs, "sweep_helpers:demo_run", notes, backend="serial", progress=False)
    assert notes.read_text() == "# my notes\n\nimportant\n"
    lines = tmp_path / "other.jsonl"   # JSON lines, but not records (was KeyError: 'key')
    lines.write_text('{"a": 1}\n')
    with pytest.raises(ResultsFileError, match="line 1"):
        run_sweep(runs, "sweep_helpers:demo_run", lines, backend="serial", progress=False)
    assert lines.read_text() == '{"a": 1}\n'


def test_a_bad_line_in_the_middle_is_refused_and_the_records_after_it_kept(tmp_path):
    from uavsim.sweep import ResultsFileError

    out = tmp_path / "r.jsonl"
    runs = grid_runs([BASE], {"x": [1, 2, 3, 4]})
    run_sweep(runs[:3], "sweep_helpers:demo_run", out, backend="serial", progress=False)
    lines = out.read_text().splitlines()
    out.write_text("\n".join([lines[0], '{"key": "torn', lines[1], lines[2]]) + "\n")
    before = out.read_bytes()
    with pytest.raises(ResultsFileError, match=r"r\.jsonl, line 2"):
        read_results(out, repair=True)
    with pytest.raises(ResultsFileError, match="line 2"):
        run_sweep(runs, "sweep_helpers:demo_run", out, backend="serial", progress=False)
    assert out.read_bytes() == before   # nothing deleted
    # only a torn LAST line (no newline) is dropped, and only it
    out.write_text("\n".join(lines) + "\n" + lines[0][:25])
    assert len(read_results(out, repair=True)) == 3 and out.read_text() == "\n".join(lines) + "\n"


def test_a_second_sweep_on_the_same_file_is_stopped_by_the_lock(tmp_path):
    from uavsim.sweep import ResultsFileLocked, _Appender

    out = tmp_path / "r.jsonl"
    holder = _Appender(out)   # as a running sweep holds it
    try:
        with pytest.raises(ResultsFileLocked, match="another sweep is writing it"):
            run_sweep(grid_runs([BASE], {"x": [1]}), "sweep_helpers:demo_run", out, backend="serial", progress=False)
    finally:
        holder.close()
    s = run_sweep(grid_runs([BASE], {"x": [1]}), "sweep_helpers:demo_run", out, backend="serial", progress=False)
    assert s.executed == 1


def test_a_run_that_raises_stops_the_pool_without_flying_the_queued_runs(tmp_path):
    """The error reaches the caller, the finished runs are kept, and the runs still queued are cancelled
    (before: the pool flew every queued run, unrecorded, before the error surfaced)."""
    log = tmp_path / "started.txt"
    runs = [RunSpec({"x": 0, "fail": True, "log": str(log)}, {"x": 0})]
    runs += [RunSpec({"x": k, "sleep_s": 0.2, "log": str(log)}, {"x": k}) for k in range(1, 40)]
    with pytest.raises(RuntimeError, match="asked to fail"):
        run_sweep(runs, "sweep_helpers:demo_run", tmp_path / "s.jsonl", backend="process", workers=2,
                  progress=False)
    started = log.read_text().split()
    assert len(started) < 20   # most of the 40 never started
    assert len(read_results(tmp_path / "s.jsonl")) <= len(started) - 1   # the failed run left no record


@pytest.mark.slow
def test_worker_pool_kept_across_sweeps_warmed_and_bit_identical(tmp_path):
    """One WorkerPool serves several sweeps (the same warmed processes), and its results are the serial ones."""
    from uavsim.sweep import ResultStore, WorkerPool

    runs = grid_runs([BASE], {"x": list(range(6))})
    run_sweep(runs, "sweep_helpers:demo_run", tmp_path / "serial.jsonl", backend="serial", progress=False)
    with WorkerPool(2, warm_up="sweep_helpers:warm") as pool, ResultStore(tmp_path / "pool.jsonl") as store:
        run_sweep(runs[:3], "sweep_helpers:demo_run", store, pool=pool, progress=False)
        run_sweep(runs, "sweep_helpers:demo_run", store, pool=pool, progress=False)
        pids = grid_runs([BASE], {"x": list(range(10, 16))})
        run_sweep(pids[:3], "sweep_helpers:pid_run", store, pool=pool, progress=False)
        run_sweep(pids[3:], "sweep_helpers:pid_run", store, pool=pool, progress=False)
        got = [store.records[r.key]["result"] for r in pids]
    assert all(g["warmed"] for g in got)   # each worker ran the warm-up once, before its first run
    assert len({g["pid"] for g in got}) <= 2   # the same two processes in both sweeps
    a, b = read_results(tmp_path / "serial.jsonl"), read_results(tmp_path / "pool.jsonl")
    assert results_fingerprint(a.values()) == results_fingerprint([b[r.key] for r in runs])


def test_result_store_serves_repeats_and_a_sweep_flies_each_key_once(tmp_path):
    """A run asked for twice in one sweep, or again in a later one, is flown once (the content cache)."""
    from uavsim.sweep import ResultStore

    log = tmp_path / "started.log"
    runs = grid_runs([{**BASE, "log": str(log)}], {"x": [1, 2, 3]})
    twice = runs + [RunSpec(dict(runs[0].config), {"again": True})]
    with ResultStore(tmp_path / "r.jsonl") as store:
        s = run_sweep(twice, "sweep_helpers:demo_run", store, backend="serial", progress=False)
        assert (s.total, s.executed) == (3, 3)
        s2 = run_sweep(list(reversed(twice)), "sweep_helpers:demo_run", store, backend="serial", progress=False)
        assert (s2.executed, s2.already_done) == (0, 3)
        ordered = store.ordered(twice)
    assert log.read_text().split() == ["1", "2", "3"]
    assert [r["key"] for r in ordered] == [r.key for r in twice]
    # the index holds exactly what the file holds
    assert read_results(tmp_path / "r.jsonl") == {r["key"]: r for r in ordered}


def test_result_store_holds_the_lock(tmp_path):
    from uavsim.sweep import ResultsFileLocked, ResultStore

    with ResultStore(tmp_path / "r.jsonl"):
        with pytest.raises(ResultsFileLocked):
            run_sweep(grid_runs([BASE], {"x": [1]}), "sweep_helpers:demo_run", tmp_path / "r.jsonl",
                      backend="serial", progress=False)


@pytest.mark.slow
def test_encounters_bit_identical_serial_pool_and_from_the_store(tmp_path):
    """Closed-loop encounters (two sensor designs x two seeds of the shipped head-on scenario, 6 s):
    serial, on a warmed WorkerPool kept over two sweeps, and read back from the ResultStore, the
    same records bit for bit."""
    from uavsim.encounter.scenario import load_scenario, scenario_to_dict, set_path
    from uavsim.paths import scenario_path
    from uavsim.sweep import ResultStore, WorkerPool

    base = set_path(scenario_to_dict(load_scenario(scenario_path("head_on"))), "duration_s", 6.0)
    runs = grid_runs([base], {"sensors[0].azimuth_deg": [0.0, 5.0]}, repeat=2)
    fn = "uavsim.encounter.closed_loop:run_config"
    run_sweep(runs, fn, tmp_path / "serial.jsonl", backend="serial", progress=False)
    with WorkerPool(2, warm_up="uavsim.encounter.warm_up:warm_up_process") as pool, \
            ResultStore(tmp_path / "pool.jsonl") as store:
        run_sweep(runs[:1], fn, store, pool=pool, progress=False)
        s = run_sweep(runs + runs, fn, store, pool=pool, progress=False)   # every run asked for twice
        assert (s.total, s.already_done, s.executed) == (4, 1, 3)
        cached = store.ordered(runs)
    a = read_results(tmp_path / "serial.jsonl")
    assert results_fingerprint(a.values()) == results_fingerprint(cached)
    assert results_fingerprint(read_results(tmp_path / "pool.jsonl").values()) == results_fingerprint(cached)
