"""The results.json every experiment writes, in one shape other programs read.

Shape (flight-core issue)::

    {"experiment": str,
     "provenance": {"uavsim", "git_commit", "packages", "platform", "fast_paths", "config_hash", "seed"},
     "inputs": {... including "seed" and "versions"},
     "figures": {name: number | list | dict},
     "checks": [{"name": str, "value": number, "target": str, "unit": str, "passed": bool}],
     "findings": [{"name": str, "value": number, "target": str, "unit": str, "agrees": bool}]}

``checks`` must hold (a failed one is a defect); ``findings`` compare the 3-D results with the thesis
or a measured target (agree or differ).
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
    """One verdict against a reference or a target. A *check* (``finding`` False) is correctness: it
    must hold, and a failed one is a defect (the study exits non-zero). A *finding* is a result compared
    with the thesis or a measured target (``passed`` = agrees): reported beside the checks, never a failure."""

    name: str
    value: float
    target: str
    unit: str
    passed: bool
    finding: bool = False

    def as_dict(self) -> dict[str, Any]:
        value = float(self.value)
        return {
            "name": self.name,
            "value": value if math.isfinite(value) else str(value),
            "target": self.target,
            "unit": self.unit,
            ("agrees" if self.finding else "passed"): bool(self.passed),
        }


def Finding(name: str, value: float, target: str, unit: str, agrees: bool) -> Check:
    """A result compared with the thesis or a measured target (see ``Check``)."""
    return Check(name, value, target, unit, agrees, finding=True)


def verdicts(checks: list[Check]) -> dict[str, list[dict[str, Any]]]:
    """``{"checks": [...], "findings": [...]}``: a study's verdicts as results.json holds them."""
    return {"checks": [c.as_dict() for c in checks if not c.finding],
            "findings": [c.as_dict() for c in checks if c.finding]}


def all_verdicts(doc: dict[str, Any]) -> list[dict[str, Any]]:
    """The checks and the findings of a results document in one list, each with ``passed`` (a finding's
    ``agrees``) and ``finding``."""
    return ([{**c, "finding": False} for c in doc.get("checks", [])]
            + [{**f, "passed": f["agrees"], "finding": True} for f in doc.get("findings", [])])


def failed_checks(doc: dict[str, Any]) -> list[dict[str, Any]]:
    """The checks of a results document that failed (findings never fail)."""
    return [c for c in doc.get("checks", []) if not c.get("passed", False)]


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
        **verdicts(checks),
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
