"""The building blocks of the scenario schema: strict number types, fields with bounds, the error type."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from uavsim.encounter.schema_types import Bool, Int, Num, Str, Vec3  # noqa: F401 (re-exported)


class ScenarioError(ValueError):
    """A scenario value that cannot be used; the message names its key path."""




def F(default: Any = ..., *, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
      hi_open: bool = False, min_items: int | None = None, max_items: int | None = None,
      doc: str | None = None, added: str | None = None, was: Any = None) -> Any:
    """A field with its bounds: ``lo`` / ``hi`` (exclusive with ``lo_open`` / ``hi_open``), list lengths.

    ``added``: the version that added the key; at its default it stays out of the config hash
    (``uavsim.encounter.schema_added``), so scenarios that do not use it keep their seeds. ``was``: for an
    added key whose default changed later, the value that does what the format did before the key
    existed: that value, not the default, stays out of the hash (the old configs keep their seeds and
    cache keys; the new default gets its own)."""
    kw: dict[str, Any] = {}
    if added is not None:
        kw["json_schema_extra"] = {"added": added} if was is None else {"added": added, "was": was}
    if lo is not None:
        kw["gt" if lo_open else "ge"] = lo
    if hi is not None:
        kw["lt" if hi_open else "le"] = hi
    if min_items is not None:
        kw["min_length"] = min_items
    if max_items is not None:
        kw["max_length"] = max_items
    return Field(default, description=doc, **kw)


def Table(cls: type, added: str | None = None) -> Any:
    """A sub-table of the scenario with all its defaults (``added``: as in ``F``)."""
    return Field(default_factory=cls, json_schema_extra={"added": added} if added else None)


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=False)


MAX_DURATION_S = 3600.0   # a run's logs are held in memory (50 Hz rows): an hour is ~20 MB
MAX_OBSTACLES = 1000      # per-obstacle work every radar update; the benchmarks go to 200
MAX_SCENARIO_BYTES = 4_000_000   # 1000 obstacles of a few hundred bytes each, with room to spare
MAX_COORDINATE_M = 1e6    # positions within 1000 km of the origin (double precision to well below a mm)
MAX_WIND_FRACTION = 0.9   # |wind| below 0.9 airspeed: the aircraft can make headway against it


def _err(path: str, value: Any, what: str) -> ScenarioError:
    return ScenarioError(f"{path} = {value!r}: {what}")
