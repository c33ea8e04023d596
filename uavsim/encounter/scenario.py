"""Closed-loop encounter scenarios: TOML files read into the validated, frozen configs of
``uavsim.encounter.schema``; plain-data editing (dotted paths), hashing, seeds and a TOML writer.

A scenario holds only values (inert configuration); ``uavsim.encounter.closed_loop``
turns it into a running simulation. Every key is checked once, on load:
an unknown key, a wrong type or a value out of range raises
:class:`ScenarioError` (a ``ValueError``) whose message starts with the
key's full path, e.g.::

    obstacles[2].shape.a_m = 'big': expected a number

Layout of a scenario file (all lengths in metres, world frame x east,
y north, z up; angles in degrees at this boundary, ``_deg`` suffix)::

    name = "head_on"
    seed = 1
    duration_s = 30.0
    waypoints = [[0, 0, 100], [0, 600, 100]]   # the global path

    [aircraft]            # airframe, start state, limits
    [zones]               # R_c / R_s / R_a margins around the true shapes
    [[sensors]]           # preset + mount site + azimuth/elevation
    [tracking]            # tracker and fusion choice
    [shape_fitting]
    [planner]
    [[obstacles]]         # true shape and straight-line motion
    [obstacles.shape]
    [simulation]          # physics step, control and log rates

Zones (thesis 6.3.1, eq. 6.6, eq. 8.1). The thesis models every obstacle
as a sphere whose radius *is* R_c, with R_s and R_a larger radii about the
same centre. Here the true obstacle has a shape (sphere, ellipsoid,
superellipsoid of thesis eq. 4.40, box), so the zones are the shape
inflated by a margin: the aircraft reference point is inside the collision
zone when its distance to the true surface is <= ``zones.collision_margin_m``
(half the wing span is the natural value), inside the safety zone when
<= ``zones.safety_margin_m``, inside the action zone when
<= ``zones.action_margin_m``. For a sphere of radius r this is the thesis's
R_c = r + collision margin, R_s = r + safety margin, R_a = r + action margin.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
import tomllib
import typing
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from pydantic import ValidationError

from uavsim.encounter.schema import (  # noqa: F401 (the configs are part of this module's API)
    FUSIONS,
    MAX_COORDINATE_M,
    MAX_DURATION_S,
    MAX_OBSTACLES,
    MAX_SCENARIO_BYTES,
    MAX_WIND_FRACTION,
    MOTION_KINDS,
    PLANNER_KINDS,
    SHAPE_KINDS,
    TRACKERS,
    AircraftConfig,
    ObstacleConfig,
    PlannerConfig,
    Scenario,
    ScenarioError,
    SensorConfig,
    ShapeConfig,
    ShapeFittingConfig,
    SimulationConfig,
    TrackingConfig,
    ZonesConfig,
    _err,
    scenario_json_schema,
)
from uavsim.encounter.schema_added import strip_added_defaults
from uavsim.encounter.schema_errors import translate
from uavsim.flight.airframe import airframe_xml_path


def check_mounts(s: Scenario, site_names: typing.Iterable[str]) -> None:
    """Refuse a sensor whose ``mount`` is not a site of the airframe model."""
    sites = set(site_names)
    for i, sen in enumerate(s.sensors):
        if sen.mount not in sites:
            raise _err(
                f"sensors[{i}].mount", sen.mount,
                f"no such mount site on airframe {s.aircraft.airframe!r} "
                f"(sites: {', '.join(sorted(sites)) or 'none'})",
            )


def airframe_sites(airframe: str) -> list[str]:
    """Site names of ``models/aircraft/<airframe>/<airframe>.xml`` (via MuJoCo)."""

    try:
        path = airframe_xml_path(airframe)
    except (FileNotFoundError, ValueError) as exc:
        raise ScenarioError(f"aircraft.airframe = {airframe!r}: no such airframe model ({exc})") from exc
    model = mujoco.MjModel.from_xml_path(str(path))
    return [model.site(i).name for i in range(model.nsite)]


# --------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------


def scenario_from_dict(data: dict[str, Any], *, check_airframe: bool = True) -> Scenario:
    """Build and validate a Scenario from plain data (a parsed TOML document).

    ``check_airframe`` also loads the airframe model and refuses sensors on
    missing mounts.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"scenario = {type(data).__name__}: expected a table")
    for key, most in (("obstacles", MAX_OBSTACLES), ("sensors", 32), ("waypoints", 1000)):
        items = data.get(key)
        if isinstance(items, (list, tuple)) and len(items) > most:   # before any item is validated
            raise ScenarioError(f"{key}: {len(items)} items: at most {most} allowed")
    s = config_from_dict(Scenario, data)
    if check_airframe and s.sensors:
        check_mounts(s, airframe_sites(s.aircraft.airframe))
    return s


def config_from_dict(cls: type, data: Any, path: str = "") -> Any:
    """A config of the schema (``Scenario``, ``ObstacleConfig``, ...) from plain data; ScenarioError naming
    the key path (``path``: where ``data`` sits in a scenario) on a bad value."""
    try:
        return cls.model_validate(data)
    except ValidationError as exc:
        raise translate(exc, data, path) from None


def load_scenario(path: str | Path, *, check_airframe: bool = True) -> Scenario:
    """Read a scenario TOML file; errors name the file and the key path."""
    p = Path(path)
    if p.is_dir():
        raise ScenarioError(f"scenario {p}: is a folder; give a scenario TOML file")
    if not p.is_file():
        raise ScenarioError(f"scenario {p}: no such file")
    size = p.stat().st_size
    if size > MAX_SCENARIO_BYTES:
        raise ScenarioError(f"scenario {p}: {size / 1e6:.1f} MB: at most {MAX_SCENARIO_BYTES / 1e6:g} MB "
                            f"(a scenario holds at most {MAX_OBSTACLES} obstacles)")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"scenario {p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: not valid TOML ({exc})") from exc
    except RecursionError:
        raise ScenarioError(f"scenario {p}: nested too deeply to be a scenario") from None
    try:
        return scenario_from_dict(data, check_airframe=check_airframe)
    except ScenarioError as exc:
        raise ScenarioError(f"{p}: {exc}") from None


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """Plain-data form (lists, no None) that ``scenario_from_dict`` reads back."""

    def conv(x: Any) -> Any:
        if isinstance(x, dict):
            return {k: conv(v) for k, v in x.items() if v is not None}
        if isinstance(x, (tuple, list)):
            return [conv(v) for v in x]
        return x

    return conv(s.model_dump())


_PATH_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def _parse_path(path: str) -> list[str | int]:
    parts: list[str | int] = []
    for chunk in path.split("."):
        pos = 0
        for m in _PATH_TOKEN.finditer(chunk):
            if m.start() != pos:
                raise ScenarioError(f"{path}: not a scenario field path (e.g. obstacles[0].shape.a_m)")
            parts.append(m.group(1) if m.group(1) else int(m.group(2)))
            pos = m.end()
        if pos != len(chunk) or not chunk:
            raise ScenarioError(f"{path}: not a scenario field path (e.g. obstacles[0].shape.a_m)")
    return parts


def set_path(data: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """Return a deep copy of plain scenario data with the dotted ``path`` set.

    ``path`` looks like ``aircraft.airspeed_mps`` or ``sensors[1].azimuth_deg``.
    The result is plain data: pass it to ``scenario_from_dict`` to validate.
    """
    out = copy.deepcopy(data)
    parts = _parse_path(path)
    node: Any = out
    for i, key in enumerate(parts[:-1]):
        nxt = parts[i + 1]
        if isinstance(key, int):
            if not isinstance(node, list) or key >= len(node):
                raise ScenarioError(f"{path}: index [{key}] out of range")
            node = node[key]
        else:
            if not isinstance(node, dict):
                raise ScenarioError(f"{path}: {key} is not inside a table")
            node = node.setdefault(key, [] if isinstance(nxt, int) else {})
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise ScenarioError(f"{path}: index [{last}] out of range")
        node[last] = value
    else:
        if not isinstance(node, dict):
            raise ScenarioError(f"{path}: {last} is not inside a table")
        node[last] = value
    return out


def with_value(s: Scenario, path: str, value: Any, *, check_airframe: bool = False) -> Scenario:
    """A copy of ``s`` with one dotted field path changed and re-validated."""
    return scenario_from_dict(set_path(scenario_to_dict(s), path, value), check_airframe=check_airframe)


def canonical_json(data: Any) -> str:
    """Stable JSON text of plain data (sorted keys, repr floats)."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def config_hash(data: dict[str, Any]) -> str:
    """SHA-256 (hex, 16 chars) of the canonical JSON of a resolved scenario, without the keys added
    to the format since its first release that hold their defaults (``schema_added``)."""
    return hashlib.sha256(canonical_json(strip_added_defaults(data, Scenario)).encode()).hexdigest()[:16]


def seed_sequence_for(data: dict[str, Any]) -> np.random.SeedSequence:
    """SeedSequence of one run: entropy = its ``seed``, spawn key = two 32-bit words of its config hash.

    Depends on nothing but the run's full config (seed included), so a run
    draws the same numbers alone, in a sweep, serially or on any worker. A sensor's
    ``imperfect`` table with ``enabled = false`` is left out of the hash: the off switch is the
    perfect sensor, seeds included (the run without the table, bit for bit).

    With a non-empty ``seed_stream`` the spawn key is that of the stream's name instead (common random
    numbers): the runs of one encounter that differ in their sensors' angles then draw the same radar
    noise, the same turbulence and the same fitter subsamples, so their differences are the designs'
    (``uavsim.encounter.shared_prefix`` also relies on it to fly their common start once).
    """
    stream = data.get("seed_stream") or ""
    if stream:
        digest = hashlib.sha256(("seed_stream:" + str(stream)).encode()).hexdigest()[:16]
    else:
        digest = config_hash(_without_disabled_imperfect(data))
    words = tuple(int(digest[i:i + 8], 16) for i in range(0, 16, 8))
    return np.random.SeedSequence(entropy=int(data.get("seed", 0)), spawn_key=words)


def _without_disabled_imperfect(data: dict[str, Any]) -> dict[str, Any]:
    sensors = data.get("sensors")
    if not isinstance(sensors, list) or not any(
            isinstance(x, dict) and isinstance(x.get("imperfect"), dict) and x["imperfect"].get("enabled") is False
            for x in sensors):
        return data
    out = dict(data)
    out["sensors"] = [{k: v for k, v in x.items() if k != "imperfect"}
                      if isinstance(x, dict) and isinstance(x.get("imperfect"), dict)
                      and x["imperfect"].get("enabled") is False else x for x in sensors]
    return out


def seed_sequence(s: Scenario) -> np.random.SeedSequence:
    """The scenario's SeedSequence (``seed_sequence_for`` of its resolved data); spawn it per component."""
    return seed_sequence_for(scenario_to_dict(s))


def initial_course_rad(s: Scenario) -> float:
    """Start course: ``aircraft.start_course_deg`` or towards waypoint 1 (clockwise from north)."""
    if s.aircraft.start_course_deg is not None:
        return math.radians(s.aircraft.start_course_deg)
    p0 = np.asarray(s.aircraft.start_position_m)
    for w in s.waypoints:
        d = np.asarray(w) - p0
        if math.hypot(d[0], d[1]) > 1e-6:
            return math.atan2(d[0], d[1])
    return 0.0


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ScenarioError(f"dump_toml: {v!r} cannot be written")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ScenarioError(f"dump_toml: value {v!r} of type {type(v).__name__} cannot be written")


def dump_toml(data: dict[str, Any]) -> str:
    """TOML text of plain scenario data (tables and arrays of tables; tomllib reads it back)."""
    lines: list[str] = []

    def is_table_array(v: Any) -> bool:
        return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, dict) for x in v)

    def emit(table: dict[str, Any], prefix: str) -> None:
        scalars = [(k, v) for k, v in table.items() if not isinstance(v, dict) and not is_table_array(v)]
        for k, v in scalars:
            lines.append(f"{k} = {_toml_value(v)}")
        for k, v in table.items():
            name = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                lines.append("")
                lines.append(f"[{name}]")
                emit(v, name)
            elif is_table_array(v):
                for item in v:
                    lines.append("")
                    lines.append(f"[[{name}]]")
                    emit(item, name)

    emit(data, "")
    return "\n".join(lines).strip() + "\n"
