"""``uavsim info``: the versions, numba's cache and each fast path's state (running the self-checks
not yet run). The provenance stamped into results is ``uavsim.provenance``."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

import uavsim
from uavsim.provenance import _static_provenance

# the modules that own fast paths (importing one registers its family and, unless lazy, checks it)
FASTPATH_MODULES = ("uavsim.flight.aero_kernel", "uavsim.flight.turbulence", "uavsim.flight.contact_gate",
                    "uavsim.flight.body_rays", "uavsim.flight.compiled_loop",
                    "uavsim.world.raycast_kernels", "uavsim.encounter.metrics_kernels",
                    "sensors.tracking.kernels", "sensors.tracking.rows_kernels", "sensors.devices.mjc",
                    "sensors.devices.radar",
                    "sensors.devices.detection_kernels",
                    "sensors.shapes.fitting", "sensors.shapes.rays_kernel")


def _radar_probe() -> None:
    """One radar update on a small world (a box ahead), so the radar's lazy self-check runs."""
    import numpy as np

    from sensors.devices.presets import make_sensor, preset
    from sensors.frames import SensorPose
    from uavsim.world.assembly import build_world
    from uavsim.world.obstacles import Obstacle, Shape, Static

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
