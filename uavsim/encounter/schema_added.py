"""Keys added to the scenario format after its first release, and the config hash's view of them.

A run's seeds come from the hash of its full resolved config
(``uavsim.encounter.scenario.seed_sequence_for``). A key declared with
``added=<version>`` (``schema.F`` / ``schema.Table``) is left out of that hash
while it holds its default, so adding a key to the format changes neither the
seeds nor the results of any scenario that leaves it alone: shipped scenarios
and earlier sweeps reproduce bit for bit. A key whose default changed later
(``was=``: ``shape_fitting.fitter``, "points" -> "rays") is left out while it
holds the value that does what the format did before it (``was``).
"""

from __future__ import annotations

import typing
from typing import Any

from pydantic import BaseModel


def _plain(x: Any) -> Any:
    """The plain-data form ``scenario_to_dict`` gives (dicts, lists, no None)."""
    if isinstance(x, BaseModel):
        x = x.model_dump()
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items() if v is not None}
    if isinstance(x, (tuple, list)):
        return [_plain(v) for v in x]
    return x


def _submodel(annotation: Any) -> type[BaseModel] | None:
    """The model class of a sub-table field (``X`` or ``tuple[X, ...]``), else None."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        sub = _submodel(arg)
        if sub is not None:
            return sub
    return None


def strip_added_defaults(data: Any, model: type[BaseModel]) -> Any:
    """``data`` (plain scenario data of ``model``) without the added keys that hold their defaults."""
    if not isinstance(data, dict):
        return data
    out = {}
    for key, value in data.items():
        f = model.model_fields.get(key)
        if f is None:
            out[key] = value
            continue
        extra = f.json_schema_extra if isinstance(f.json_schema_extra, dict) else {}
        if "added" in extra and value == (extra["was"] if "was" in extra else
                                          _plain(f.get_default(call_default_factory=True))):
            continue
        sub = _submodel(f.annotation)
        if sub is not None and isinstance(value, dict):
            value = strip_added_defaults(value, sub)
        elif sub is not None and isinstance(value, list):
            value = [strip_added_defaults(v, sub) for v in value]
        out[key] = value
    return out
