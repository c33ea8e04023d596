"""The results.json every experiment writes, in one shape other programs read.

Shape (flight-core issue)::

    {"experiment": str,
     "provenance": {"uavsim", "git_commit", "packages", "platform", "fast_paths", "config_hash", "seed"},
     "inputs": {... including "seed" and "versions"},
     "figures": {name: number | list | dict},
     "checks": [{"name": str, "value": number, "target": str, "unit": str, "passed": bool}]}
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uavsim.encounter.scenario import config_hash
from uavsim.provenance import jsonable as _jsonable
from uavsim.provenance import package_versions, provenance


@dataclass(frozen=True)
class Check:
    """One pass/fail verdict against a reference or an acceptance target."""

    name: str
    value: float
    target: str
    unit: str
    passed: bool

    def as_dict(self) -> dict[str, Any]:
        value = float(self.value)
        return {
            "name": self.name,
            "value": value if math.isfinite(value) else str(value),
            "target": self.target,
            "unit": self.unit,
            "passed": bool(self.passed),
        }


def write_results(
    out_dir: str | Path,
    experiment: str,
    inputs: dict[str, Any],
    figures: dict[str, Any],
    checks: list[Check],
) -> Path:
    """Write ``out_dir/results.json`` and return its path.

    ``inputs`` must hold the seed (``"seed"``); package versions are added, and the provenance
    (``uavsim.provenance.provenance``: versions, project version and git commit, fast paths, the hash of
    the inputs and the seed).
    """
    if "seed" not in inputs:
        raise ValueError("write_results: inputs must contain 'seed'")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    inputs_doc = _jsonable({**inputs, "versions": package_versions()})
    doc = {
        "experiment": experiment,
        "provenance": provenance(config_hash(_jsonable(inputs)), inputs["seed"]),
        "inputs": inputs_doc,
        "figures": _jsonable(figures),
        "checks": [c.as_dict() for c in checks],
    }
    path = out / "results.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(_jsonable(doc), indent=2, sort_keys=False, allow_nan=False) + "\n")
    tmp.replace(path)
    return path


def read_results(path: str | Path) -> dict[str, Any]:
    """Read a results.json (a file or the folder holding it)."""
    p = Path(path)
    if p.is_dir():
        p = p / "results.json"
    return json.loads(p.read_text())
