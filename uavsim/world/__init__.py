"""Worlds: obstacle truths (shapes and motions, analytic at any time) and the MuJoCo world assembled
from them with the airframe (dm_control.mjcf).

The public names are importable from here (``from uavsim.world import build_world, Obstacle``); they
are loaded on first use, so importing ``uavsim.world.obstacles`` alone stays light."""

from __future__ import annotations

import importlib

_EXPORTS = {
    "World": "assembly", "build_world": "assembly", "world_mjcf": "assembly", "load_obstacles": "assembly",
    "write_world": "assembly", "TRUTH_TEXT_NAME": "assembly",
    "Obstacle": "obstacles", "Shape": "obstacles", "Static": "obstacles", "Linear": "obstacles",
    "Waypoints": "obstacles", "MotionTable": "obstacles",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
