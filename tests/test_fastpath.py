"""Fast paths (uavsim.fastpath): decided by their self-checks, falling back with one warning, the same
results either way; and the provenance every result carries (uavsim.provenance)."""

import importlib
import json
import os
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

from uavsim import fastpath
from uavsim.info import FASTPATH_MODULES, check_fast_paths
from uavsim.provenance import provenance, versions_differ

ROOT = Path(__file__).resolve().parents[1]


def _families():
    check_fast_paths()
    return {fp.name: fp for fp in fastpath.families()}


def test_every_fast_path_is_registered_and_decided():
    fams = _families()
    assert {"flight", "contact_gate", "laser", "raycast", "tracking", "tracking_rows", "fitting", "radar", "mujoco_c_calls",
            "compiled_loop", "rays", "metrics"} <= set(fams)
    for fp in fams.values():
        assert fp.state == "on" or fp.state.startswith("off: "), (fp.name, fp.state)


@pytest.mark.parametrize("module", [m for m in FASTPATH_MODULES if m not in ("sensors.devices.mjc",
                                                                               "sensors.devices.radar",
                                                                               "uavsim.flight.compiled_loop")])
def test_compiled_kernels_equal_their_python_source(module):
    """Whichever path is active: each numba family's probe gives the same outputs compiled and run as
    Python (the comparison its self-check makes), and the bindings are restored afterwards."""
    mod = importlib.import_module(module)
    fp = getattr(mod, "FAST", None) or mod._FAST
    scope = [m for m in (module, "sensors.shapes.fit_kernel", "sensors.shapes.fit_solver", "sensors.shapes.fit_problem")
             if m in sys.modules]
    before = {m: dict(vars(sys.modules[m])) for m in scope}
    compiled, python = fastpath.run_both(fp.kernels, scope, mod._probe)
    assert fastpath.compare(fp.name, compiled, python, rtol=1e-9, atol=1e-9) is None
    for m in scope:   # run_both put the kernels back
        for k in fp.kernels:
            names = [a for a, v in before[m].items() if v is k]
            assert all(getattr(sys.modules[m], a) is k for a in names)


def _scratch_module(tmp_path, name, source):
    path = tmp_path / f"{name}.py"
    path.write_text(textwrap.dedent(source))
    sys.path.insert(0, str(tmp_path))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(tmp_path))


def test_a_kernel_that_disagrees_with_its_source_falls_back_with_one_warning(tmp_path):
    """Integer overflow: compiled int64 arithmetic wraps where Python's does not: the self-check sees
    the disagreement, warns once, and the callers get the Python source."""
    src = """
        import numba
        import sys

        @numba.njit
        def scale(x):
            return x * 4611686018427387904   # 2**62

        def probe():
            return sys.modules[__name__].scale(3)
    """
    mod = _scratch_module(tmp_path, "fp_overflow_kernels", src)
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        fp = fastpath.kernel_family("test_overflow", "a test kernel", [mod.__name__], mod.probe)
        fp.is_on()
    msgs = [str(w.message) for w in got if issubclass(w.category, fastpath.FastPathWarning)]
    assert fp.state.startswith("off: ") and "differs" in fp.state
    assert len(msgs) == 1 and "test_overflow" in msgs[0] and "differs" in msgs[0]
    assert mod.scale(3) == 3 * 2 ** 62   # now the Python source: exact
    fastpath._REGISTRY.pop("test_overflow")


def test_a_kernel_that_no_longer_compiles_falls_back(tmp_path):
    src = """
        import numba
        import sys

        @numba.njit
        def label(x):
            return object() if x > 0 else None   # an untyped builtin: not compilable

        def probe():
            return sys.modules[__name__].label(2.0)
    """
    mod = _scratch_module(tmp_path, "fp_broken_kernels", src)
    with pytest.warns(fastpath.FastPathWarning, match="self-check raised"):
        fp = fastpath.kernel_family("test_broken", "a test kernel", [mod.__name__], mod.probe)
    assert fp.state.startswith("off: self-check raised")
    assert mod.label(2.0) is not None
    fastpath._REGISTRY.pop("test_broken")


def test_a_check_with_nothing_to_compare_stays_open():
    calls = []

    def check():
        calls.append(1)
        return fastpath.UNDECIDED if len(calls) < 3 else None

    fp = fastpath.register("test_open", "a test path", "a reference", check, lazy=True)
    assert fp.state is None
    assert not fp.is_on() and fp.state is None
    assert not fp.is_on()
    assert fp.is_on() and fp.state == "on" and len(calls) == 3
    fastpath._REGISTRY.pop("test_open")


def _uavsim(*args, env=None, cwd=None):
    e = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-m", "uavsim.cli", *args], capture_output=True, text=True, env=e,
                          cwd=cwd or ROOT, timeout=600)


def test_everything_off_flies_the_references_and_says_so(tmp_path):
    """UAVSIM_NO_FASTPATH=all: `uavsim info` shows every fast path off, and an encounter flies on the
    references (Python sources, the bindings, the radar's plain-float update): the same verdict, the
    same flight to 1e-9 without shape fitting, and metrics.json says which paths were off."""
    env = {"UAVSIM_NO_FASTPATH": "all"}
    info = _uavsim("info", env=env)
    assert info.returncode == 0, info.stderr
    assert info.stdout.count("off: turned off by UAVSIM_NO_FASTPATH") >= 8, info.stdout
    runs = {}
    for fit in ("true", "false"):
        for label, e in (("off", env), ("on", {})):
            r = _uavsim("run", "head_on", "--set", "duration_s=14", "--set", f"shape_fitting.enabled={fit}",
                        "--out", str(tmp_path / f"{label}{fit}"), env=e)
            assert r.returncode == 0, r.stderr
            runs[label, fit] = json.loads((tmp_path / f"{label}{fit}" / "metrics.json").read_text())
    # every path the flight used is off ("not used": registered, e.g. the rays fitter's, never needed here)
    used = [v for v in runs["off", "true"]["provenance"]["fast_paths"].values() if v != "not used"]
    assert set(used) == {"off: turned off by UAVSIM_NO_FASTPATH"} and len(used) >= 8
    assert "on" in runs["on", "true"]["provenance"]["fast_paths"].values()
    assert runs["off", "true"]["verdict"] == runs["on", "true"]["verdict"] == "AVOIDED"
    # Without the fitter (chaotically sensitive to rounding, README "Noticed") the flights agree exactly
    off, on = runs["off", "false"], runs["on", "false"]
    assert off["n_detections"] == on["n_detections"] and off["n_tracks"] == on["n_tracks"]
    for k in ("min_separation_m", "max_path_deviation_m", "mean_path_deviation_m", "max_bank_deg"):
        assert off["metrics"][k] == pytest.approx(on["metrics"][k], rel=1e-9, abs=1e-9), k


def test_metrics_json_names_the_versions_that_made_it(tmp_path):
    r = _uavsim("run", "head_on", "--set", "duration_s=2", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "metrics.json").read_text())
    prov = doc["provenance"]
    assert prov["packages"]["mujoco"] == mujoco.__version__
    assert prov["packages"]["numpy"] == np.__version__
    assert prov["seed"] == doc["seed"] and len(prov["config_hash"]) == 16
    assert prov["uavsim"] and "python" in prov["packages"]


def test_sweep_records_carry_provenance_and_a_resume_under_other_versions_warns(tmp_path):
    from uavsim.sweep import VersionsChangedWarning, grid_runs, read_results, run_sweep

    out = tmp_path / "s.jsonl"
    runs = grid_runs([{"name": "demo", "seed": 1, "steps": 50}], {"x": [1, 2, 3]})
    run_sweep(runs[:2], "sweep_helpers:demo_run", out, backend="serial", progress=False)
    recs = read_results(out)
    assert all(r["provenance"]["packages"]["mujoco"] == mujoco.__version__ for r in recs.values())
    assert all(r["provenance"]["config_hash"] == k for k, r in recs.items())
    # a record made under another numpy: the resume says so and keeps each record's versions
    lines = out.read_text().splitlines()
    first = json.loads(lines[0])
    first["provenance"]["packages"]["numpy"] = "1.0.0"
    out.write_text("\n".join([json.dumps(first)] + lines[1:]) + "\n")
    with pytest.warns(VersionsChangedWarning, match=r"numpy 1\.0\.0 -> "):
        run_sweep(runs, "sweep_helpers:demo_run", out, backend="serial", progress=False)
    recs = read_results(out)
    assert len(recs) == 3 and recs[first["key"]]["provenance"]["packages"]["numpy"] == "1.0.0"


def test_versions_differ_lists_each_changed_package():
    a = provenance()
    b = json.loads(json.dumps(a))
    assert versions_differ(a, b) == []
    b["packages"]["scipy"] = "0.1"
    assert versions_differ(a, b) == [f"scipy {a['packages']['scipy']} -> 0.1"]
