"""What made a result: package versions, the project version and git commit, the fast paths' states,
the config hash and the seed (``provenance``), stamped into every result file; and ``jsonable``, the
strict-JSON form every result file is written in.

Bit-identical results are promised for the same code, seed and versions of the numeric stack, so a
result says which made it. Imports nothing of the project but ``uavsim.fastpath``.
"""

from __future__ import annotations

import functools
import importlib.metadata
import math
import platform
import subprocess
from pathlib import Path
from typing import Any

import uavsim
from uavsim import fastpath

# distributions whose versions decide the numbers (and the viewer's): name in the result -> PyPI name
PACKAGES = {"mujoco": "mujoco", "dm_control": "dm-control", "numpy": "numpy", "scipy": "scipy",
            "numba": "numba", "llvmlite": "llvmlite", "filterpy": "filterpy", "trimesh": "trimesh",
            "meshcat": "meshcat"}

def package_versions() -> dict[str, str | None]:
    """Installed version of each package of ``PACKAGES`` (None if not installed)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for key, dist in PACKAGES.items():
        try:
            out[key] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[key] = None
    return out


@functools.lru_cache(maxsize=1)
def git_commit() -> str | None:
    """The commit of the checkout the code runs from (with ``+dirty`` for uncommitted changes), or None
    (an installed copy, or no git)."""
    root = Path(uavsim.__file__).resolve().parent.parent
    if not (root / ".git").exists():
        return None
    try:
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return rev + ("+dirty" if dirty else "")


@functools.lru_cache(maxsize=1)
def _static_provenance() -> dict[str, Any]:
    return {"uavsim": uavsim.__version__, "git_commit": git_commit(), "packages": package_versions(),
            "platform": f"{platform.system()} {platform.machine()}"}


def provenance(config_hash: str | None = None, seed: int | None = None) -> dict[str, Any]:
    """What made a result: the project version (and git commit from a checkout), the package versions,
    the fast paths' states as decided in this process, and the run's config hash and seed."""
    out = dict(_static_provenance())
    out["fast_paths"] = {fp.name: fp.state or "not used" for fp in fastpath.families()}
    if config_hash is not None:
        out["config_hash"] = config_hash
    if seed is not None:
        out["seed"] = int(seed)
    return out


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars/arrays as lists and numbers, tuples as lists, and non-finite floats
    as the strings "nan", "inf", "-inf" (strict JSON has no NaN or Infinity tokens)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if hasattr(obj, "tolist"):
        return jsonable(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    return obj


def versions_differ(a: dict[str, Any] | None, b: dict[str, Any] | None) -> list[str]:
    """The packages (and the project version) whose versions differ between two provenances."""
    if not a or not b:
        return []
    keys = ["uavsim"] + sorted(set(a.get("packages", {})) | set(b.get("packages", {})))
    pa, pb = {"uavsim": a.get("uavsim"), **a.get("packages", {})}, {"uavsim": b.get("uavsim"), **b.get("packages", {})}
    return [f"{k} {pa.get(k)} -> {pb.get(k)}" for k in keys if pa.get(k) != pb.get(k)]
