"""Input checks shared by the planners modules (one error format everywhere).

Errors read "Owner.field = value: must be ...", as the developers' guide asks.
"""

from __future__ import annotations

import math

import numpy as np

_F64 = np.dtype(np.float64)
_isfinite = math.isfinite


def finite_vector(owner: str, name: str, value, length: int = 3) -> np.ndarray:
    """``value`` as a float array of shape (length,) with finite entries.

    A float64 ndarray of shape (3,) with finite entries is returned as is
    after a check on plain floats (the planners' hot path).
    """
    if type(value) is np.ndarray and value.shape == (3,) and length == 3 and (value.dtype is _F64 or value.dtype == _F64):
        x, y, z = value.tolist()
        if _isfinite(x) and _isfinite(y) and _isfinite(z):
            return value
    arr = np.asarray(value, dtype=float)
    if arr.shape != (length,):
        raise ValueError(f"{owner}.{name} = {value!r}: must have shape ({length},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{owner}.{name} = {value!r}: must be finite")
    return arr


def finite_rows(owner: str, name: str, value, width: int = 3) -> np.ndarray:
    """``value`` as a float array of shape (width,) or (N, width), finite."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim not in (1, 2) or arr.shape[-1] != width:
        raise ValueError(f"{owner}.{name} = {value!r}: must have shape ({width},) or (N, {width}), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{owner}.{name} = {value!r}: must be finite")
    return arr


def finite_number(owner: str, name: str, value, *, minimum: float | None = None,
                  strict: bool = False, maximum: float | None = None, strict_max: bool = False) -> float:
    """``value`` as a finite float, optionally bounded below (``strict``: >) and above (<=; ``strict_max``: <)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}.{name} = {value!r}: must be a number") from None
    if not math.isfinite(x):
        raise ValueError(f"{owner}.{name} = {value!r}: must be finite")
    if minimum is not None:
        if strict and not x > minimum:
            raise ValueError(f"{owner}.{name} = {value!r}: must be > {minimum}")
        if not strict and not x >= minimum:
            raise ValueError(f"{owner}.{name} = {value!r}: must be >= {minimum}")
    if maximum is not None and not (x < maximum if strict_max else x <= maximum):
        raise ValueError(f"{owner}.{name} = {value!r}: must be {'<' if strict_max else '<='} {maximum}")
    return x
