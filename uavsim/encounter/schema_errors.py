"""A pydantic ValidationError of the scenario schema as a ScenarioError in the project's format: the key's
full path, the value, and what is allowed (``obstacles[2].shape.a_m = 'big': expected a number``)."""

from __future__ import annotations

import typing
from typing import Any

from pydantic import BaseModel, ValidationError

from uavsim.encounter.schema import Scenario, ScenarioError, Vec3


def _path(loc: tuple) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (("." if out else "") + str(part))
    return out


def _model_at(loc: tuple) -> type[BaseModel] | None:
    """The model class that holds the key at ``loc`` (None if loc leaves the models)."""
    cls: Any = Scenario
    for part in loc:
        if isinstance(part, int):
            continue
        field = cls.model_fields.get(part)
        if field is None:
            return None
        tp = field.annotation
        for _ in range(3):   # unwrap tuple[X, ...] and X | None
            args = [a for a in typing.get_args(tp) if a is not type(None) and a is not Ellipsis]
            if isinstance(tp, type) and issubclass(tp, BaseModel):
                break
            tp = args[0] if args else tp
        if not (isinstance(tp, type) and issubclass(tp, BaseModel)):
            return None
        cls = tp
    return cls


_EXPECTED = {"float_type": "expected a number", "float_parsing": "expected a number", "int_type": "expected an integer",
             "int_parsing": "expected an integer", "int_from_float": "expected an integer",
             "bool_type": "expected true or false", "bool_parsing": "expected true or false",
             "string_type": "expected a string", "finite_number": "expected a finite number",
             "model_type": "expected a table", "model_attributes_type": "expected a table",
             "dict_type": "expected a table", "tuple_type": "expected a list", "list_type": "expected a list"}


def _is_vec3_index(loc: tuple) -> bool:
    """loc ends in an index into a fixed 3-vector (``..._m[2]`` of a Vec3, not ``obstacles[2]``)."""
    if len(loc) < 2 or not isinstance(loc[-1], int):
        return False
    names = [p for p in loc if not isinstance(p, int)]
    cls = _model_at(tuple(p for p in loc[:-1] if not isinstance(p, int))[:-1]) if names else None
    field = cls.model_fields.get(names[-1]) if cls is not None else None
    if field is None:
        return False
    tp = field.annotation
    return tp == Vec3 or (typing.get_origin(tp) is tuple and typing.get_args(tp)[:1] == (Vec3,) and
                          sum(isinstance(p, int) for p in loc[loc.index(names[-1]):]) == 2)


def _value_at(data: Any, loc: tuple) -> Any:
    for part in loc:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def translate(exc: ValidationError, data: Any = None, prefix: str = "") -> ScenarioError:
    """The first error of a pydantic ValidationError as a ScenarioError in the project's format (``data``:
    the validated input, for the values of list errors; ``prefix``: the path of a nested config)."""
    err = exc.errors(include_url=False)[0]
    loc, kind, ctx, value = tuple(err["loc"]), err["type"], err.get("ctx") or {}, err.get("input")
    path = _path(loc)
    if prefix:
        return ScenarioError(f"{prefix}{'.' if path and not path.startswith('[') else ''}{path}"
                             + str(translate(exc, data))[len(path):])
    if kind == "value_error":   # our own cross-checks: their message already names the key
        inner = ctx.get("error")
        return inner if isinstance(inner, ScenarioError) else ScenarioError(f"{path or 'scenario'}: {inner}")
    if kind == "extra_forbidden":
        cls = _model_at(loc[:-1])
        where = _path(loc[:-1]) or "the top level"
        allowed = ", ".join(sorted(cls.model_fields)) if cls is not None else "?"
        return ScenarioError(f"{path}: unknown key (allowed in {where}: {allowed})")
    if kind == "missing":
        if _is_vec3_index(loc):
            return ScenarioError(f"{_path(loc[:-1])} = {_value_at(data, loc[:-1])!r}: expected a list of 3 numbers, "
                                 f"got {loc[-1]}")
        return ScenarioError(f"{path}: missing required key")
    if kind in ("too_short", "too_long"):
        n, got = ctx.get("min_length", ctx.get("max_length")), ctx.get("actual_length")
        if kind == "too_long" and _is_vec3_index(loc + (0,)):
            return ScenarioError(f"{path} = {value!r}: expected a list of 3 numbers, got {got}")
        if kind == "too_short":
            return ScenarioError(f"{path} = {_value_at(data, loc)!r}: expected at least {n} items, got {got}")
        return ScenarioError(f"{path}: {got} items: at most {n} allowed")
    if kind == "literal_error":
        return ScenarioError(f"{path} = {value!r}: must be one of {ctx.get('expected', '').replace(chr(39), '')}"
                             .replace(" or ", ", "))
    bounds = {"greater_than_equal": (">=", "ge"), "greater_than": (">", "gt"), "less_than_equal": ("<=", "le"),
              "less_than": ("<", "lt")}
    if kind in bounds:
        op, key = bounds[kind]
        return ScenarioError(f"{path} = {value!r}: must be {op} {ctx[key]:g}")
    if kind in _EXPECTED:
        return ScenarioError(f"{path} = {value!r}: {_EXPECTED[kind]}")
    return ScenarioError(f"{path} = {value!r}: {err['msg']}")
