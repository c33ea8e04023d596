"""What this installation is: package versions, provenance of results, and the fast paths' states.

``provenance()`` is stamped into every result (``metrics.json``, a study's
``results.json``, each sweep record): bit-identical results are promised
for the same code and the same versions of the numeric stack, so a result
says which made it. ``uavsim info`` prints it with each fast path's state
(``uavsim.fastpath``), running the self-checks that have not run yet.
"""

from __future__ import annotations

import functools
import importlib.metadata
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import uavsim

# distributions whose versions decide the numbers (and the viewer's): name in the result -> PyPI name
PACKAGES = {"mujoco": "mujoco", "dm_control": "dm-control", "numpy": "numpy", "scipy": "scipy",
            "numba": "numba", "llvmlite": "llvmlite", "filterpy": "filterpy", "trimesh": "trimesh",
            "meshcat": "meshcat"}

# the modules that own fast paths (importing one registers its family and, unless lazy, checks it)
FASTPATH_MODULES = ("uavsim.flight.aero_kernel", "uavsim.flight.contact_gate", "uavsim.encounter.laser_kernel", "sensors.raycast",
                    "sensors.tracking.kernels", "sensors.devices.mjc", "sensors.devices.radar",
                    "sensors.shapes.fitting")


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
    from uavsim import fastpath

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
    import math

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


def _radar_probe() -> None:
    """One radar update on a small world (a box ahead), so the radar's lazy self-check runs."""
    import numpy as np

    from sensors.devices.presets import make_sensor, preset
    from sensors.frames import SensorPose
    from uavsim.world.obstacles import Obstacle, Shape, Static
    from uavsim.world.assembly import build_world

    world = build_world([Obstacle("probe_box", Shape.BOX, (2.0, 2.0, 2.0), Static((40.0, 1.0, 50.0)))],
                        initial_position_m=(0.0, 0.0, 50.0))
    radar = make_sensor(preset("usharp_patch", noise=False))
    radar.measure(0.0, SensorPose(np.array([0.0, 0.0, 50.0]), np.eye(3)), world)


def check_fast_paths() -> tuple[list[Any], float, dict[str, int]]:
    """Import every module that owns a fast path and run the self-checks not yet run:
    (the fast paths, seconds it took, numba cache hits/misses over their kernels)."""
    import importlib

    from uavsim import fastpath

    t0 = time.perf_counter()
    for name in FASTPATH_MODULES:
        importlib.import_module(name)
    for fp in fastpath.families():
        if fp.state is None and fp.name != "radar":
            fp.is_on()
    if fastpath.get("radar").state is None:
        _radar_probe()
    return fastpath.families(), time.perf_counter() - t0, fastpath.numba_cache_state()


def report() -> str:
    """The text of ``uavsim info``."""
    prov = _static_provenance()
    lines = [f"uavsim {prov['uavsim']}" + (f" (git {prov['git_commit']})" if prov["git_commit"] else "")
             + f" from {Path(uavsim.__file__).resolve().parent}", f"platform  {prov['platform']}, "
             f"{os.cpu_count()} cores", ""]
    lines += [f"  {k:<11}{v or 'not installed'}" for k, v in prov["packages"].items()]
    fams, secs, cache = check_fast_paths()
    n = cache["hits"] + cache["misses"]
    if cache["misses"] == 0:
        warm = f"warm ({cache['hits']} compiled kernels loaded from numba's on-disk cache)"
    else:
        warm = (f"cold: {cache['misses']} of {n} kernel signatures compiled now; later starts load them "
                f"from the cache")
    lines += ["", f"numba cache  {warm}; self-checks took {secs:.1f} s", "", "fast paths (uavsim.fastpath):"]
    width = max(len(fp.name) for fp in fams) + 2
    for fp in fams:
        lines.append(f"  {fp.name:<{width}}{fp.state or 'not checked'}")
        lines.append(f"  {'':<{width}}  {fp.what}; reference: {fp.reference}")
    lines.append("")
    lines.append("set UAVSIM_NO_FASTPATH=name[,name...] (or all) to use the references")
    return "\n".join(lines)


def main() -> int:
    print(report())
    return 0


if __name__ == "__main__":
    sys.exit(main())
