"""What the planner knows of the obstacles at a planning step (``[perception] mode``).

- ``sensors``: every confirmed track becomes an ObstacleState: centre = the
  track's shape fit carried along by the track velocity (the track position
  before a fit), bounding radius = the fit's but never less than
  ``shape_fitting.prior_radius_m`` (also used before a fit: fits on a few
  returns of one face come out undersized).
- ``oracle``: every true obstacle within ``perception.range_m`` of the
  aircraft (surface distance: centre distance minus its bounding radius), at
  its true position and velocity, with the bounding radius of its true shape.
- ``oracle_detected``: the same truth, for each obstacle only from the time a
  sensor first detected it.

In every mode the zones come from ``planners.zones.ZonePolicy`` and every
obstacle is ``ObstacleKind.MOVING`` (a track cannot tell a static obstacle from
a slow one; the oracle modes keep the planner's inputs of the same form), so
the planner is the same and only its knowledge changes. Ids: track ids, or
the obstacle's index in the scenario for the oracle modes.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planners.obstacle import ObstacleKind, ObstacleSet, ObstacleState
from planners.zones import ZonePolicy

__all__ = ["track_obstacles", "truth_obstacles"]


def track_obstacles(tracks, fits: dict[int, Any], prior_radius_m: float, policy: ZonePolicy, t_s: float,
                    v_own: np.ndarray, rows: list | None = None, with_covariance: bool = False) -> ObstacleSet:
    """``sensors`` mode: the tracks (and their fits: ``center_m``, ``t_ref_s``, ``bounding_radius_m``) as
    obstacles at ``t_s``; ``rows`` (if given) gets one track-log row per obstacle; ``with_covariance``: each
    with its track's 6x6 state covariance (the predictive planners' margins).

    A fit that carries its own ``velocity_mps`` and ``track_id`` (a ray fit shared by the tracks of one
    obstacle, ``uavsim.encounter.ray_fitting``) is one obstacle moving with that velocity, given once, under
    its own track's id where that track is live (else the first of the tracks sharing it)."""
    tracks = _one_per_fit(tracks, fits)
    if not with_covariance:
        return _moving_set(tracks, fits, prior_radius_m, policy, t_s, v_own, rows)
    states = []
    for tr in tracks:
        v = _velocity(tr, fits)
        centre, radius, fitted = _centre_radius(tr, fits, prior_radius_m, t_s)
        states.append(ObstacleState(tr.track_id, centre, v, policy.zones(radius, v_own, v), ObstacleKind.MOVING,
                                    covariance=tr.covariance))
        if rows is not None:
            rows.append(_log_row(t_s, tr, centre.tolist(), v.tolist(), radius, fitted))
    return ObstacleSet.from_states(states)


def _centre_radius(tr, fits: dict[int, Any], prior_radius_m: float, t_s: float) -> tuple[np.ndarray, float, bool]:
    """A track's obstacle centre at t_s [m], its radius [m] and whether a fit gave them: the fit's centre
    moved with the fit's velocity (``_velocity``) and its bounding radius (at least the prior), else the
    track itself."""
    v = _velocity(tr, fits)
    fit = fits.get(tr.track_id)
    if fit is not None:
        return fit.center_m + v * (t_s - fit.t_ref_s), max(fit.bounding_radius_m, prior_radius_m), True
    return tr.position_m + v * (t_s - tr.t_s), prior_radius_m, False


def _velocity(tr, fits: dict[int, Any]) -> np.ndarray:
    """The obstacle velocity of a track [m/s]: its fit's own (``velocity_mps``) if the fit has one, else the
    track's."""
    v = getattr(fits.get(tr.track_id), "velocity_mps", None)
    return tr.velocity_mps if v is None else v


def _one_per_fit(tracks, fits: dict[int, Any]) -> list:
    """The tracks to give the planner: all, except that the tracks sharing one fit with a ``track_id``
    count once (its own track if live, else the first of them)."""
    shared: dict[int, list] = {}
    for tr in tracks:
        fit = fits.get(tr.track_id)
        if getattr(fit, "track_id", None) is not None:
            shared.setdefault(id(fit), []).append(tr)
    if not shared:
        return tracks if isinstance(tracks, list) else list(tracks)
    keep = set()
    for group in shared.values():
        owner = fits[group[0].track_id].track_id
        keep.add(id(next((tr for tr in group if tr.track_id == owner), group[0])))
    return [tr for tr in tracks if getattr(fits.get(tr.track_id), "track_id", None) is None or id(tr) in keep]


def _log_row(t_s: float, tr, c: list, w: list, radius: float, fitted: bool) -> tuple:
    """One track-log row: time, id, centre, velocity, radius, fitted, position sigma (trace of P) [m]."""
    cov = tr.covariance
    return (t_s, tr.track_id, *c, *w, radius, fitted, math.sqrt(cov[0, 0] + cov[1, 1] + cov[2, 2]))


def _moving_set(tracks, fits: dict[int, Any], prior_radius_m: float, policy: ZonePolicy, t_s: float,
                v_own: np.ndarray, rows: list | None) -> ObstacleSet:
    """``track_obstacles`` without covariances: the same arithmetic per track, the set built from
    rows of floats (``ObstacleSet.from_moving``) instead of one checked ObstacleState per track."""
    ids, P, W, Z = [], [], [], []
    zones_xyz = getattr(policy, "zones_xyz", None)
    own = (v_own.tolist() if zones_xyz is not None and type(v_own) is np.ndarray and v_own.shape == (3,)
           and v_own.dtype == np.float64 else None)
    tf = float(t_s)
    for tr in tracks:
        st = tr.state
        if own is not None and type(st) is np.ndarray and st.shape == (6,) and st.dtype == np.float64:
            # the same arithmetic in floats (element by element, as numpy's): centre + v dt
            x, y, z, wx, wy, wz = st.tolist()
            fit = fits.get(tr.track_id)
            cm = None if fit is None else fit.center_m
            fv = getattr(fit, "velocity_mps", None)
            if fv is not None:   # a shared ray fit: the obstacle moves with the fit's velocity
                wx, wy, wz = (float(u) for u in fv)
            if fit is None:
                dt = tf - float(tr.t_s)
                c, radius, fitted = [x + wx * dt, y + wy * dt, z + wz * dt], prior_radius_m, False
            elif type(cm) is np.ndarray and cm.shape == (3,) and cm.dtype == np.float64:
                dt = tf - float(fit.t_ref_s)
                cx, cy, cz = cm.tolist()
                c, radius, fitted = [cx + wx * dt, cy + wy * dt, cz + wz * dt], \
                    max(fit.bounding_radius_m, prior_radius_m), True
            else:
                centre, radius, fitted = _centre_radius(tr, fits, prior_radius_m, t_s)
                c = centre.tolist()
            w = [wx, wy, wz]
            zones = zones_xyz(radius, own[0], own[1], own[2], wx, wy, wz)
        else:
            v = _velocity(tr, fits)
            centre, radius, fitted = _centre_radius(tr, fits, prior_radius_m, t_s)
            c, w = centre.tolist(), v.tolist()
            zones = policy.zones(radius, v_own, v)
        ids.append(tr.track_id)
        P.append(c)
        W.append(w)
        Z.append(zones)
        if rows is not None:
            rows.append(_log_row(t_s, tr, c, w, radius, fitted))
    return ObstacleSet.from_moving(ids, P, W, Z)


def truth_obstacles(world, t_s: float, p_own: np.ndarray, v_own: np.ndarray, range_m: float, policy: ZonePolicy,
                    known: np.ndarray | None = None, rows: list | None = None) -> ObstacleSet:
    """``oracle`` modes: the true obstacles within ``range_m`` [m] (surface distance) of ``p_own`` at ``t_s``;
    ``known`` (bool per obstacle) keeps only those (``oracle_detected``)."""
    n = len(world.obstacles)
    if n == 0:
        return ObstacleSet.from_states([])
    pos, vel = world.motion.positions(t_s), world.motion.velocities(t_s)
    radius = world.bounding_radius_m
    near = np.linalg.norm(pos - np.asarray(p_own, dtype=float), axis=1) - radius <= range_m
    if known is not None:
        near &= known
    states = []
    for i in np.flatnonzero(near).tolist():
        c, v, r = pos[i].copy(), vel[i].copy(), float(radius[i])
        states.append(ObstacleState(i, c, v, policy.zones(r, v_own, v), ObstacleKind.MOVING))
        if rows is not None:
            rows.append((t_s, i, *c.tolist(), *v.tolist(), r, True, 0.0))
    return ObstacleSet.from_states(states)
