"""Sensing and air conditions the closed-loop studies are rerun under (issue 17, item 5).

A condition is an overlay on a scenario's plain data (``apply``): the sensors' detection models
(``[sensors.imperfect]``, sensors.devices.detection_model), the tracker that goes with them, and
the air (``[wind]``, uavsim.flight.wind). ``perfect`` changes nothing: the thesis's sensors
(P_D = 1, no false alarm, no latency) in still air, i.e. the shipped study bit for bit.

- ``imperfect``: every sensor with its preset's documented model
  (sensors.devices.presets.imperfect_defaults): radar P_D from the radar equation with Swerling 1
  fluctuation (P_D 0.9 for 1 m^2 at 120 m, the obstacle's RCS its projected area), lasers from
  range and reflectivity 0.2, P_FA 1e-6 per range cell, one measurement period of latency,
  dropouts 1 per 120 s (0.2 s mean).
- ``cluttered``: ``imperfect`` with the clutter raised to ``CLUTTER_PER_S`` = 4.5 false alarms a
  second per sensor (0.05 per scan for the 90 Hz radar; a sensor's per-scan figure is this over
  its measurement rate) and a dropout every 10 s (0.3 s mean), so that misses and lies matter
  within one encounter.
- With either, the tracker confirms by score (the SPRT of sensors.tracking.score), its P_D and
  clutter taken from the radar's model (uavsim.encounter.components.tracker_for): the tracker
  a user would pair with sensors that lie.
- ``light`` / ``moderate``: Dryden turbulence of MIL-F-8785C at that intensity (W20 = 15 / 30 kt),
  rotational terms on, perfect sensors.
- ``imperfect_light`` ... ``cluttered_moderate``: both.

Every overlay adds keys only: the seeds of a condition are the hash of its resolved config, so a
condition's runs are keyed and resumed like any other sweep run.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Condition:
    """One overlay: ``imperfect`` keys for every sensor (None: perfect sensors) and a turbulence level."""

    name: str
    imperfect: dict[str, Any] | None = None
    turbulence: str = "none"

    @property
    def label(self) -> str:
        sens = "perfect sensors" if self.imperfect is None else (
            "cluttered sensors" if "false_alarms_per_s" in self.imperfect else "imperfect sensors")
        air = "still air" if self.turbulence == "none" else f"{self.turbulence} turbulence"
        return f"{sens}, {air}"


CLUTTER_PER_S = 4.5
CLUTTERED = {"enabled": True, "false_alarms_per_s": CLUTTER_PER_S, "dropout_rate_per_s": 0.1,
             "dropout_mean_duration_s": 0.3}
CONDITIONS: dict[str, Condition] = {c.name: c for c in (
    Condition("perfect"),
    Condition("imperfect", {"enabled": True}),
    Condition("cluttered", CLUTTERED),
    Condition("light", None, "light"),
    Condition("moderate", None, "moderate"),
    Condition("imperfect_light", {"enabled": True}, "light"),
    Condition("imperfect_moderate", {"enabled": True}, "moderate"),
    Condition("cluttered_moderate", CLUTTERED, "moderate"),
)}
STUDY_CONDITIONS = ("perfect", "imperfect", "cluttered", "moderate", "imperfect_moderate", "cluttered_moderate")


def condition(name: str) -> Condition:
    """The named condition; a clear error naming the allowed ones otherwise."""
    if name not in CONDITIONS:
        raise ValueError(f"condition = {name!r}: must be one of {sorted(CONDITIONS)}")
    return CONDITIONS[name]


def parse_conditions(text: str) -> tuple[str, ...]:
    """A comma-separated list of condition names (a study's ``--conditions``), each checked."""
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    if not names:
        raise ValueError(f"--conditions = {text!r}: give at least one of {sorted(CONDITIONS)}")
    for n in names:
        condition(n)
    if len(set(names)) != len(names):
        raise ValueError(f"--conditions = {text!r}: a condition is named twice")
    return names


def _imperfect_keys(sensor: dict[str, Any], keys: dict[str, Any]) -> dict[str, Any]:
    """The ``[sensors.imperfect]`` table of one scenario sensor: a rate per second becomes the
    per-scan figure at the sensor's measurement rate (its ``rate_hz``, else its preset's)."""
    out = dict(keys)
    if "false_alarms_per_s" in out:
        from sensors.devices.presets import preset

        rate = float(sensor.get("rate_hz") or preset(sensor["preset"]).rate_hz)
        out["false_alarms_per_scan"] = out.pop("false_alarms_per_s") / rate
    return out


def apply(config: dict[str, Any], name: str) -> dict[str, Any]:
    """A copy of the scenario data ``config`` under condition ``name`` (module docstring)."""
    c = condition(name)
    out = copy.deepcopy(config)
    if c.imperfect is not None:
        for sensor in out.get("sensors", []):
            sensor["imperfect"] = _imperfect_keys(sensor, c.imperfect)
        out.setdefault("tracking", {})["confirmation"] = "score"
    if c.turbulence != "none":
        out["wind"] = {**(out.get("wind") or {}), "turbulence": c.turbulence}
    return out
