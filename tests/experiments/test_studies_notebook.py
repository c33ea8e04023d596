"""experiments/notebooks/sweep.ipynb runs end to end at a tiny size.

The notebook's code cells are executed in order in one namespace with
``exec`` (papermill's convention: the cell tagged ``parameters`` is followed
by an injected cell of overrides). No Jupyter kernel is needed, so the test
suite gains no dependency (nbformat / nbclient / ipykernel are not installed);
the price is that the cells must be plain Python, which this test checks.
"""

from __future__ import annotations

import json
from pathlib import Path

import experiments

NOTEBOOK = Path(experiments.__file__).parent / "notebooks" / "sweep.ipynb"


def notebook_code_cells(path: Path) -> list[tuple[list[str], str]]:
    nb = json.loads(path.read_text())
    assert nb["nbformat"] == 4
    return [(c.get("metadata", {}).get("tags", []), "".join(c["source"])) for c in nb["cells"] if c["cell_type"] == "code"]


def execute_notebook(path: Path, overrides: dict) -> dict:
    namespace: dict = {"__name__": "__notebook__"}
    injected = False
    for tags, src in notebook_code_cells(path):
        for line in src.splitlines():
            assert not line.lstrip().startswith(("%", "!")), f"IPython magic in {path.name}: {line}"
        exec(compile(src, f"{path.name}", "exec"), namespace)
        if "parameters" in tags:
            namespace.update(overrides)
            injected = True
    assert injected, "no cell tagged 'parameters'"
    return namespace


def test_sweep_notebook_tiny(tmp_path, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.chdir(tmp_path)
    ns = execute_notebook(NOTEBOOK, {"SPEEDS_MPS": [15.0], "BANK_LIMITS_DEG": [30.0, 45.0], "DURATION_S": 3.0,
                                     "WORKERS": 1, "RESULTS_FILE": str(tmp_path / "s.jsonl"),
                                     "FIGURE_DIR": str(tmp_path)})
    assert len(ns["records"]) == 2 and ns["summary"].executed == 2
    assert {r["bank_max_deg"] for r in ns["rows"]} == {30.0, 45.0}
    assert all(r["verdict"] == "avoided" for r in ns["rows"])  # 3 s: the obstacle is still 225 m away
    assert ns["grid"].shape == (2, 1)
    for name in ("sweep_separation.png", "sweep_fitness.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    # resumable: executing again flies nothing
    ns2 = execute_notebook(NOTEBOOK, {"SPEEDS_MPS": [15.0], "BANK_LIMITS_DEG": [30.0, 45.0], "DURATION_S": 3.0,
                                      "WORKERS": 1, "RESULTS_FILE": str(tmp_path / "s.jsonl"),
                                      "FIGURE_DIR": str(tmp_path)})
    assert ns2["summary"].executed == 0 and ns2["rows"] == ns["rows"]
