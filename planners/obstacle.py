"""Plain obstacle states the planner reads (numpy only).

Trackers and the shape fitter (package ``sensors``) produce richer objects;
the integration layer maps them into these. An ``ObstacleState`` is one
obstacle as the planner sees it at one time; an ``ObstacleSet`` is the same
data stacked into arrays, which is what one vectorised planning step uses.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from planners.zones import SafetyZones
from uavsim.checks import finite_vector


class ObstacleKind(enum.Enum):
    """How the obstacle is known and whether it moves (thesis 6.3.3 treats static ones apart)."""

    STATIC = "static"
    MOVING = "moving"
    COOPERATIVE = "cooperative"  # broadcasts its own state (ADS-B); avoided like a moving one


@dataclass(frozen=True, eq=False, init=False)
class ObstacleState:
    """One obstacle: world position [m], velocity [m/s], safety zones, kind, track id, optional covariance.

    ``zones.collision_radius_m`` is R_c of thesis 6.3.1: the obstacle's
    bounding radius plus the own aircraft's size (see planners.zones).
    Every field is checked on construction (a hand-written ``__init__``:
    the planning hook builds one per track and tick). ``covariance`` is the
    track's 6x6 state covariance of (position, velocity) [m^2, m^2/s,
    m^2/s^2] or None (truth, or a planner that does not use it).
    """

    track_id: int
    position_m: np.ndarray
    velocity_mps: np.ndarray
    zones: SafetyZones
    kind: ObstacleKind = ObstacleKind.MOVING
    covariance: np.ndarray | None = None

    def __init__(self, track_id: int, position_m, velocity_mps, zones: SafetyZones,
                 kind: ObstacleKind = ObstacleKind.MOVING, covariance=None) -> None:
        d = self.__dict__
        d["covariance"] = None if covariance is None else check_covariance("ObstacleState", "covariance", covariance)
        d["track_id"] = track_id
        d["position_m"] = finite_vector("ObstacleState", "position_m", position_m)
        d["velocity_mps"] = v = finite_vector("ObstacleState", "velocity_mps", velocity_mps)
        d["zones"] = zones
        d["kind"] = kind
        if not isinstance(zones, SafetyZones):
            raise ValueError(f"ObstacleState.zones = {zones!r}: must be a SafetyZones")
        if not isinstance(kind, ObstacleKind):
            raise ValueError(f"ObstacleState.kind = {kind!r}: must be an ObstacleKind")
        if kind is ObstacleKind.STATIC and np.any(v != 0.0):
            raise ValueError(f"ObstacleState.velocity_mps = {v!r}: must be zero for a STATIC obstacle")
        if type(track_id) is not int and (isinstance(track_id, bool) or not isinstance(track_id, (int, np.integer))):
            raise ValueError(f"ObstacleState.track_id = {track_id!r}: must be an int")


@dataclass(frozen=True, eq=False)
class ObstacleSet:
    """N obstacles as arrays (what one planning step consumes).

    Attributes:
        track_id: (N,) int.
        position_m, velocity_mps: (N, 3) world frame.
        collision_radius_m, safety_radius_m, action_radius_m, detection_radius_m: (N,) [m].
        static: (N,) bool, True for ObstacleKind.STATIC.
        covariance: (N, 6, 6) state covariances of (position, velocity) [m^2, m^2/s, m^2/s^2], or None
            (no obstacle carries one; rows of obstacles without one are zero). Read by the predictive
            planners only.
    """

    track_id: np.ndarray
    position_m: np.ndarray
    velocity_mps: np.ndarray
    collision_radius_m: np.ndarray
    safety_radius_m: np.ndarray
    action_radius_m: np.ndarray
    detection_radius_m: np.ndarray
    static: np.ndarray = field(default=None)  # type: ignore[assignment]
    covariance: np.ndarray | None = None

    def __post_init__(self) -> None:
        ids = np.asarray(self.track_id)
        if ids.ndim != 1 or (ids.size and not np.issubdtype(ids.dtype, np.integer)):
            raise ValueError(f"ObstacleSet.track_id = {self.track_id!r}: must be a 1-D int array")
        n = ids.shape[0]
        if n > 1 and np.unique(ids).shape[0] != n:
            raise ValueError(f"ObstacleSet.track_id = {self.track_id!r}: must be unique")
        object.__setattr__(self, "track_id", ids.astype(np.int64, copy=False))
        for name in ("position_m", "velocity_mps"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if n == 0 and arr.size == 0:
                arr = arr.reshape(0, 3)
            if arr.shape != (n, 3):
                raise ValueError(f"ObstacleSet.{name} has shape {arr.shape}: must be ({n}, 3)")
            object.__setattr__(self, name, arr)
        if not (np.isfinite(self.position_m).all() and np.isfinite(self.velocity_mps).all()):
            for name in ("position_m", "velocity_mps"):
                if not np.isfinite(getattr(self, name)).all():
                    raise ValueError(f"ObstacleSet.{name} = {getattr(self, name)!r}: must be finite")
        names = ("collision_radius_m", "safety_radius_m", "action_radius_m", "detection_radius_m")
        radii = [np.asarray(getattr(self, name), dtype=float).reshape(-1) for name in names]
        for name, arr in zip(names, radii):
            if arr.shape != (n,):
                raise ValueError(f"ObstacleSet.{name} has shape {arr.shape}: must be ({n},)")
            object.__setattr__(self, name, arr)
        stacked = np.stack(radii)
        if not (stacked >= 0.0).all() or not np.isfinite(stacked).all():  # NaN fails >= 0
            for name, arr in zip(names, radii):
                if not (np.isfinite(arr) & (arr >= 0.0)).all():
                    raise ValueError(f"ObstacleSet.{name} = {arr!r}: must be finite and >= 0 m")
        rc, rs, ra, _ = radii
        if (rs < rc).any():
            raise ValueError(f"ObstacleSet.safety_radius_m = {rs!r}: must be >= collision_radius_m = {rc!r}")
        if (ra <= rs).any():
            raise ValueError(f"ObstacleSet.action_radius_m = {ra!r}: must be > safety_radius_m = {rs!r}")
        static = np.zeros(n, dtype=bool) if self.static is None else np.asarray(self.static, dtype=bool).reshape(-1)
        if static.shape != (n,):
            raise ValueError(f"ObstacleSet.static has shape {static.shape}: must be ({n},)")
        object.__setattr__(self, "static", static)
        if self.covariance is not None:
            c = np.asarray(self.covariance, dtype=float)
            if c.shape != (n, 6, 6):
                raise ValueError(f"ObstacleSet.covariance has shape {c.shape}: must be ({n}, 6, 6) or None")
            for i in range(n):
                check_covariance("ObstacleSet", f"covariance[{i}]", c[i])
            object.__setattr__(self, "covariance", c)

    def __len__(self) -> int:
        d = self.__dict__
        ids = d.get("track_id")
        return int(ids.shape[0]) if ids is not None else len(d["_lists"][0])

    def __getstate__(self) -> dict:
        # a pickle or copy holds the arrays (made now if need be), not the lists
        d = {name: getattr(self, name) for name in _LAZY}
        d["static"] = self.static
        d["covariance"] = self.covariance
        return d

    def __getattr__(self, name: str):
        # only reached for a field missing from the instance: the arrays of a set built by
        # from_states, made on first access from its lists
        d = self.__dict__
        if name in _LAZY and "_lists" in d and "track_id" not in d:
            ids, P, W, rc, rs, ra, rd, _ = d["_lists"]
            n = len(ids)
            flat = []
            for row in P:
                flat += row
            for row in W:
                flat += row
            a = _read_only(np.array(flat + rc + rs + ra + rd))  # one buffer; the fields are views of it
            d.update(track_id=_read_only(np.array(ids, dtype=np.int64)), position_m=a[:3 * n].reshape(n, 3),
                     velocity_mps=a[3 * n:6 * n].reshape(n, 3), collision_radius_m=a[6 * n:7 * n],
                     safety_radius_m=a[7 * n:8 * n], action_radius_m=a[8 * n:9 * n], detection_radius_m=a[9 * n:])
            return d[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @classmethod
    def _trusted(cls, track_id, position_m, velocity_mps, collision_radius_m, safety_radius_m,
                 action_radius_m, detection_radius_m, static, covariance=None) -> "ObstacleSet":
        """An ObstacleSet from arrays already of the right dtype, shape and values (no checks)."""
        obj = object.__new__(cls)
        obj.__dict__.update(track_id=track_id, position_m=position_m, velocity_mps=velocity_mps,
                            collision_radius_m=collision_radius_m, safety_radius_m=safety_radius_m,
                            action_radius_m=action_radius_m, detection_radius_m=detection_radius_m,
                            static=static, covariance=covariance)
        return obj

    @classmethod
    def empty(cls) -> "ObstacleSet":
        return cls._trusted(_EMPTY_IDS, _EMPTY_ROWS, _EMPTY_ROWS, _EMPTY, _EMPTY, _EMPTY, _EMPTY, _EMPTY_BOOL)

    @classmethod
    def from_states(cls, states) -> "ObstacleSet":
        """Stack a sequence of :class:`ObstacleState` into arrays.

        Each state was checked when it was built, so only the uniqueness of
        the track ids is checked here.
        """
        states = list(states)
        if not states:
            return cls.empty()
        for i, s in enumerate(states):
            if not isinstance(s, ObstacleState):
                raise ValueError(f"ObstacleSet.states[{i}] = {s!r}: must be an ObstacleState")
        ids = [s.track_id for s in states]
        if len(set(ids)) != len(ids):
            raise ValueError(f"ObstacleSet.track_id = {ids!r}: must be unique")
        P = [s.position_m.tolist() for s in states]
        W = [s.velocity_mps.tolist() for s in states]
        zs = [s.zones for s in states]
        kinds = [s.kind is ObstacleKind.STATIC for s in states]
        any_static = True in kinds
        obj = object.__new__(cls)
        covs = [s.covariance for s in states]
        if any(c is not None for c in covs):
            obj.__dict__["covariance"] = _read_only(np.stack([np.zeros((6, 6)) if c is None else c for c in covs]))
        else:
            obj.__dict__["covariance"] = None
        # the arrays are made on first access (__getattr__) from these lists; they are read-only,
        # so the lists cannot go stale
        obj.__dict__.update(static=_read_only(np.array(kinds)) if any_static else _no_static(len(ids)), _lists=(
            [int(i) for i in ids], P, W, [z.collision_radius_m for z in zs], [z.safety_radius_m for z in zs],
            [z.action_radius_m for z in zs], [z.detection_radius_m for z in zs], any_static))
        return obj

    @classmethod
    def from_moving(cls, ids: list[int], positions: list[list[float]], velocities: list[list[float]],
                    zones: list[SafetyZones]) -> "ObstacleSet":
        """``from_states`` of MOVING obstacles without covariance, given as rows of plain floats
        (positions and velocities [m, m/s] as 3-lists, what ``ObstacleState(...).position_m.tolist()``
        would hold): the same set, without building the states. Rows that are not finite, zones that
        are not SafetyZones or repeated ids go through ``from_states`` (whose checks name them)."""
        n = len(ids)
        if not n:
            return cls.empty()
        total = 0.0
        for row in positions:
            total += row[0] + row[1] + row[2]
        for row in velocities:
            total += row[0] + row[1] + row[2]
        if (not math.isfinite(total) or len(set(ids)) != n or len(positions) != n or len(velocities) != n
                or len(zones) != n or not all(type(z) is SafetyZones for z in zones)
                or not all(type(i) is int for i in ids)):
            return cls.from_states([ObstacleState(i, p, v, z, ObstacleKind.MOVING)
                                    for i, p, v, z in zip(ids, positions, velocities, zones)])
        obj = object.__new__(cls)
        obj.__dict__.update(covariance=None, static=_no_static(n), _lists=(
            list(ids), positions, velocities, [z.collision_radius_m for z in zones],
            [z.safety_radius_m for z in zones], [z.action_radius_m for z in zones],
            [z.detection_radius_m for z in zones], False))
        return obj

    def lists(self) -> tuple:
        """The fields as plain Python lists (the planners' hot path reads these).

        Returns (track_id, position_m rows, velocity_mps rows, collision, safety,
        action, detection radii, any static); kept when built by :meth:`from_states`
        (whose arrays are then made only when first read).
        """
        cached = self.__dict__.get("_lists")
        if cached is not None:
            return cached
        return (self.track_id.tolist(), self.position_m.tolist(), self.velocity_mps.tolist(),
                self.collision_radius_m.tolist(), self.safety_radius_m.tolist(), self.action_radius_m.tolist(),
                self.detection_radius_m.tolist(), True in self.static.tolist())


def check_covariance(owner: str, name: str, value) -> np.ndarray:
    """``value`` as a finite symmetric 6x6 array with a non-negative diagonal (a copy)."""
    c = np.array(value, dtype=float)
    if c.shape != (6, 6):
        raise ValueError(f"{owner}.{name} has shape {c.shape}: must be (6, 6)")
    if not np.isfinite(c).all() or not (np.diag(c) >= 0.0).all():
        raise ValueError(f"{owner}.{name} = {c!r}: must be finite with a non-negative diagonal")
    if not np.allclose(c, c.T, rtol=1e-9, atol=1e-12 * max(1.0, float(np.max(np.abs(c))))):
        raise ValueError(f"{owner}.{name} = {c!r}: must be symmetric")
    return c


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


_EMPTY_IDS = _read_only(np.zeros(0, dtype=np.int64))
_EMPTY_ROWS = _read_only(np.zeros((0, 3)))
_EMPTY = _read_only(np.zeros(0))
_EMPTY_BOOL = _read_only(np.zeros(0, dtype=bool))
_LAZY = frozenset(("track_id", "position_m", "velocity_mps", "collision_radius_m", "safety_radius_m",
                   "action_radius_m", "detection_radius_m"))
_NO_STATIC: dict[int, np.ndarray] = {}


def _no_static(n: int) -> np.ndarray:
    """A read-only all-False (n,) bool array, shared between sets of the same size."""
    a = _NO_STATIC.get(n)
    if a is None:
        a = _read_only(np.zeros(n, dtype=bool))
        if n <= 64:
            _NO_STATIC[n] = a
    return a
