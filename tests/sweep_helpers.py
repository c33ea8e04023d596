"""A cheap deterministic run function for the sweep tests (a seeded random walk); importable by spawned
workers, which inherit the test folder on sys.path."""

from __future__ import annotations

import time
from typing import Any

import numpy as np


def demo_run(config: dict[str, Any], seeds: np.random.SeedSequence) -> dict[str, Any]:
    """A cheap deterministic run function for testing sweeps (a seeded random walk).

    ``config["sleep_s"]`` (optional) makes each run take that long; ``config["log"]`` (a path) gets one
    line per run started; ``config["fail"]`` makes the run raise.
    """
    if config.get("log"):   # one line per run started (what a test counts)
        with open(config["log"], "a") as fh:
            fh.write(f"{config.get('x')}\n")
    if config.get("fail"):
        raise RuntimeError(f"demo_run x = {config.get('x')!r}: asked to fail")
    rng = np.random.default_rng(seeds)
    walk = np.cumsum(rng.normal(size=int(config.get("steps", 1000))))
    if config.get("sleep_s"):
        time.sleep(float(config["sleep_s"]))
    return {"final": float(walk[-1]), "max": float(np.max(walk)), "x": config.get("x")}


WARMED: list[int] = []   # pids that ran warm() in this process (a worker's own copy)


def warm() -> None:
    """A WorkerPool warm-up: remembers that this process ran it."""
    import os

    WARMED.append(os.getpid())


def pid_run(config: dict[str, Any], seeds: np.random.SeedSequence) -> dict[str, Any]:
    """The worker's pid and whether its warm-up ran before this run (for the pool tests)."""
    import os

    return {"pid": os.getpid(), "warmed": WARMED == [os.getpid()], "x": config.get("x")}
