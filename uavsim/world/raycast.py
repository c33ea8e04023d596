"""A thin layer over MuJoCo's ray casts that never sees the own airframe and
sees moving obstacles where they are at each ray's own time.

Own airframe: every cast passes a ``geomgroup`` mask that leaves out the
airframe's geom groups, and ``bodyexclude`` = the airframe's main body (a
second guard). ``uavsim.world.assembly`` builds the mask and refuses worlds where an
obstacle shares a geom group with the airframe.

Moving obstacles (mocap bodies) are moved by the runner once per physics
step, but a ray cast between steps must see them at the ray's time t.
Their motion is analytic (uavsim.world.obstacles) and translation only, so two
exact methods are used, each where it is cheapest:

- single rays (``ray``; the laser tick, radar line of sight) and nearest
  points (``nearest_points``): the movers sit in their own geom group; one
  mj_ray against the static group, then each mover whose bounding sphere
  the ray can reach before that hit is tested by a *shifted* ray: a ray
  from o against the mover at p(t) is the ray from o - (p(t) - p_now)
  against the mover where the data has it now (mju_rayGeom for primitives,
  mj_rayMesh for meshes); for mj_geomDistance the probe point is shifted
  the same way. Nothing in MjData is written; cost one mj_ray plus a few
  float operations per mover (up to 8 movers; with more, single rays use
  the placement below, whose cost does not grow with their number).
- fans and lidar sweeps (``fan``, ``rays``, ``at_time``/``hold``): the
  movers' ``data.geom_xpos`` (and, for mj_multiRay, which culls each body
  by a bounding sphere about ``data.xipos`` (MuJoCo's engine_ray.c), their
  bodies' ``xipos``) are written for time t, the rays cast, and the old
  values put back: one slice copy per distinct time, cheaper than
  mj_kinematics (all bodies) or per-ray, per-mover Python tests. The mover
  geoms and bodies must be contiguous id blocks (uavsim.world.assembly adds them so).

A miss is reported as distance ``inf`` and geom id -1.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from typing import Callable

import mujoco
import numpy as np

from uavsim.world.raycast_kernels import hold_linear, restore_saved  # noqa: E402

__all__ = ["RayCaster", "group_mask"]

_MESH = int(mujoco.mjtGeom.mjGEOM_MESH)
_SHIFT_MAX = 8   # up to this many movers, single rays test each mover (no MjData writes)










def group_mask(include_groups) -> np.ndarray:
    """mjvOption-style geomgroup mask (6 uint8) with 1 for each group in ``include_groups``."""
    mask = np.zeros(6, dtype=np.uint8)
    for g in include_groups:
        if not 0 <= int(g) < 6:
            raise ValueError(f"group_mask include_groups = {include_groups!r}: groups must be in 0..5")
        mask[int(g)] = 1
    return mask


class RayCaster:
    """Ray casts against a MuJoCo model/data with the airframe excluded.

    Args:
        model, data: the MuJoCo model and data.
        geomgroup: 6-element uint8 mask of geom groups the sensors may see.
        bodyexclude: body id never seen (the airframe's main body), or -1.
        mover_geoms: (start, stop) geom-id range of the moving obstacles' geoms.
        mover_positions: f(t) -> mover geom positions [m]: (stop - start, 3) for a
            scalar t, (n, stop - start, 3) for an array of n times.
        probe_geom: id of a tiny non-colliding sphere geom used as the point
            for ``nearest_point`` (mj_geomDistance needs two geoms), or -1.
        mover_bodies: (start, stop) body-id range of the movers' bodies, one
            geom each, in the same order (mj_multiRay culls whole bodies with
            a bounding sphere about ``data.xipos``, so those move too).
        static_geomgroup: mask of the static geoms only (movers in their own
            group); enables the shifted-ray single casts. None: the movers
            share the static group and single casts place them instead.
        mover_linear: (A, V), each (n_movers, 3), if every mover geom moves as
            A + V t (the same as ``mover_positions``); single rays then
            evaluate it in plain floats.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, geomgroup, bodyexclude: int = -1,
                 mover_geoms: tuple[int, int] = (0, 0),
                 mover_positions: Callable[[np.ndarray], np.ndarray] | None = None,
                 probe_geom: int = -1, mover_bodies: tuple[int, int] | None = None,
                 static_geomgroup=None, mover_linear: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        self.model = model
        self.data = data
        self.geomgroup = np.ascontiguousarray(geomgroup, dtype=np.uint8)
        if self.geomgroup.shape != (6,):
            raise ValueError(f"RayCaster.geomgroup = {geomgroup!r}: must be 6 values (0/1)")
        self.bodyexclude = int(bodyexclude)
        self.mover_start, self.mover_stop = int(mover_geoms[0]), int(mover_geoms[1])
        self.n_movers = self.mover_stop - self.mover_start
        if self.n_movers and mover_positions is None:
            raise ValueError("RayCaster.mover_positions = None: needed when mover_geoms is not empty")
        self._mover_positions = mover_positions
        self.probe_geom = int(probe_geom)
        self._grow(64)
        self._gid1 = np.zeros(1, dtype=np.int32)
        self._fromto = np.zeros(6, dtype=np.float64)
        self._fromto_to = self._fromto[3:]
        self._S = np.zeros((2, self.n_movers, 3))   # saved geom (0) and body (1) positions of the movers
        self._saved = self._S[0]
        self._held = False
        if mover_bodies is None:
            mover_bodies = (0, 0) if not self.n_movers else (
                int(model.geom_bodyid[self.mover_start]), int(model.geom_bodyid[self.mover_stop - 1]) + 1)
        self.body_start, self.body_stop = int(mover_bodies[0]), int(mover_bodies[1])
        if self.body_stop - self.body_start != self.n_movers:
            raise ValueError(f"RayCaster.mover_bodies = {mover_bodies!r}: need one body per mover geom")
        # body inertial-frame positions relative to the geom positions (constant: translation only)
        self._body_off = (data.xipos[self.body_start:self.body_stop]
                          - data.geom_xpos[self.mover_start:self.mover_stop]).copy()
        self._saved_b = self._S[1]
        # for shifted single rays: each mover's type, size, bounding radius, orientation
        self.static_geomgroup = None if static_geomgroup is None else np.ascontiguousarray(static_geomgroup, np.uint8)
        gs = range(self.mover_start, self.mover_stop)
        self._mv = [(g, int(model.geom_type[g]), np.ascontiguousarray(model.geom_size[g]),
                     np.ascontiguousarray(data.geom_xmat[g]), float(model.geom_rbound[g])) for g in gs]
        self._mover_index = {g: j for j, g in enumerate(gs)}
        self._shift = np.zeros(3)
        self._lin = None if mover_linear is None else [
            (ax, ay, az, vx, vy, vz) for (ax, ay, az), (vx, vy, vz) in
            zip(np.asarray(mover_linear[0], float).tolist(), np.asarray(mover_linear[1], float).tolist())]
        # linear movers: (geom, type, size, mat, rbound, a, v) rows for the single-ray loop
        self._mv_lin = None if self._lin is None else [m + l for m, l in zip(self._mv, self._lin)]
        # views of the movers' rows of MjData (its buffers live as long as the data) for hold/release
        self._xp_mv = data.geom_xpos[self.mover_start:self.mover_stop]
        self._xi_mv = data.xipos[self.body_start:self.body_stop]
        self._AV = None if mover_linear is None or not self.n_movers else (
            np.ascontiguousarray(mover_linear[0], dtype=float), np.ascontiguousarray(mover_linear[1], dtype=float))
        self._AVO = None if self._AV is None else np.ascontiguousarray(np.stack(self._AV + (self._body_off,)))

    def linear_mover_spheres(self) -> list[tuple] | None:
        """Each mover's (ax, ay, az, vx, vy, vz, bounding radius) when all movers are straight-line (None
        otherwise): for callers that cull rays against the movers' spheres at a time t (centre a + v t)."""
        if self._mv_lin is None:
            return None
        return [r[5:] + (r[4],) for r in self._mv_lin]

    def hold_parts(self):
        """For a compiled caller that holds the movers itself (``hold_kernel``, then ``mark_held``):
        (geom_xpos rows, xipos rows, saved (2, k, 3), (A, V, body offset) (3, k, 3)) of straight-line
        movers, or None (no movers, other motion, or already held: use ``hold``)."""
        if self._AVO is None or self._held:
            return None
        return self._xp_mv, self._xi_mv, self._S, self._AVO

    def mark_held(self, held: bool) -> None:
        """Record that a ``hold_parts`` caller placed (True) or restored (False) the movers."""
        self._held = held

    def hold(self, t_s: float) -> bool:
        """Place the movers at t_s until ``release()``; casts in between ignore their own t_s.
        Returns False (and does nothing) if already held or there are no movers."""
        if not self.n_movers or self._held:
            return False
        if self._AV is not None:   # straight-line movers: one compiled save-and-place
            hold_linear(self._xp_mv, self._xi_mv, self._saved, self._saved_b, self._AV[0], self._AV[1],
                         self._body_off, float(t_s))
        else:
            self._save()
            self._place_at(t_s)
        self._held = True
        return True

    def release(self) -> None:
        """Put the movers back where they were before ``hold``."""
        if self._held:
            restore_saved(self._xp_mv, self._xi_mv, self._saved, self._saved_b)
            self._held = False

    @contextmanager
    def at_time(self, t_s: float):
        """Hold the movers at time t_s for several casts (``ray``, ``fan``,
        ``nearest_point`` inside the block ignore their own t_s)."""
        if not self.n_movers or self._held:
            yield self
            return
        self._save()
        self._place_at(t_s)
        self._held = True
        try:
            yield self
        finally:
            self._restore()
            self._held = False

    # ---------------------------------------------------------------- buffers
    def _grow(self, n: int) -> None:
        self._cap = n
        self._dist = np.empty(n)
        self._gid = np.empty(n, dtype=np.int32)
        self._gid_views = [self._gid[k:k + 1] for k in range(n)]
        self._vec = np.empty(3 * n)

    # ---------------------------------------------------------------- movers
    def mover_positions(self, times) -> np.ndarray:
        """Mover geom positions (n, n_movers, 3) at the given times."""
        return self._mover_positions(np.atleast_1d(np.asarray(times, dtype=float)))

    def _place_at(self, t_s: float) -> None:
        self._place(self._mover_positions(float(t_s)))

    def _save(self) -> None:
        if self.n_movers:
            self._saved[:] = self.data.geom_xpos[self.mover_start:self.mover_stop]
            self._saved_b[:] = self.data.xipos[self.body_start:self.body_stop]

    def _restore(self) -> None:
        if self.n_movers:
            self.data.geom_xpos[self.mover_start:self.mover_stop] = self._saved
            self.data.xipos[self.body_start:self.body_stop] = self._saved_b

    def _place(self, positions: np.ndarray) -> None:
        self.data.geom_xpos[self.mover_start:self.mover_stop] = positions
        self.data.xipos[self.body_start:self.body_stop] = positions + self._body_off

    # ---------------------------------------------------------------- casts
    def ray(self, origin, direction, t_s: float, unit: bool = False) -> tuple[float, int]:
        """One ray at time t_s: (distance along the unit direction [m] or inf, geom id or -1).

        With the movers in their own geom group (``static_geomgroup``) and at
        most 8 of them: one mj_ray against the static geoms, then each mover
        whose bounding sphere the ray can reach before that hit is tested at
        its position at t_s by a shifted ray (translation only: a ray from o
        against the mover at p(t) is the ray from o - (p(t) - p_now) against
        it where the data has it now), mju_rayGeom for primitives,
        mj_rayMesh for meshes; nothing in MjData is written. With more
        movers their geom_xpos are written for t_s and restored around one
        mj_ray. ``unit=True`` promises a unit float64 direction.
        """
        if unit:
            d = direction
        else:
            d = np.asarray(direction, dtype=float)
            d = d / math.sqrt(d @ d)
        o = origin if isinstance(origin, np.ndarray) else np.asarray(origin, dtype=float)
        if not self.n_movers or self._held:
            dist = mujoco.mj_ray(self.model, self.data, o, d, self.geomgroup, 1, self.bodyexclude, self._gid1)
            return (math.inf, -1) if dist < 0.0 else (float(dist), int(self._gid1[0]))
        if self.static_geomgroup is None or self.n_movers > _SHIFT_MAX:
            # many movers: writing their geom_xpos (all mj_ray reads) is cheaper than testing each
            xp = self.data.geom_xpos
            a, b = self.mover_start, self.mover_stop
            saved = xp[a:b].copy()
            xp[a:b] = self._mover_positions(float(t_s))
            dist = mujoco.mj_ray(self.model, self.data, o, d, self.geomgroup, 1, self.bodyexclude, self._gid1)
            xp[a:b] = saved
            return (math.inf, -1) if dist < 0.0 else (float(dist), int(self._gid1[0]))
        dist = mujoco.mj_ray(self.model, self.data, o, d, self.static_geomgroup, 1, self.bodyexclude, self._gid1)
        best, gbest = (math.inf, -1) if dist < 0.0 else (float(dist), int(self._gid1[0]))
        ox, oy, oz = o.tolist()
        dx, dy, dz = d.tolist()
        xp = self.data.geom_xpos
        if self._mv_lin is not None:
            t = float(t_s)
            rows = self._mv_lin
        else:
            rows = [m + tuple(c) + (0.0, 0.0, 0.0) for m, c in zip(self._mv, self._mover_positions(float(t_s)).tolist())]
            t = 0.0
        for g, gtype, size, mat, rb, ax, ay, az, vx, vy, vz in rows:
            cx, cy, cz = ax + vx * t, ay + vy * t, az + vz * t
            rx, ry, rz = cx - ox, cy - oy, cz - oz
            tca = rx * dx + ry * dy + rz * dz
            if tca + rb < 0.0 or tca - rb > best or rx * rx + ry * ry + rz * rz - tca * tca > rb * rb:
                continue
            if gtype == _MESH:
                now = xp[g]
                sh = self._shift
                sh[0], sh[1], sh[2] = ox - (cx - now[0]), oy - (cy - now[1]), oz - (cz - now[2])
                s_hit = mujoco.mj_rayMesh(self.model, self.data, g, sh, d)
            else:
                s_hit = mujoco.mju_rayGeom(np.array((cx, cy, cz)), mat, size, o, d, gtype)
            if 0.0 <= s_hit < best:
                best, gbest = s_hit, g
        return best, gbest

    def fan(self, origin, directions, t_s: float, cutoff_m: float = mujoco.mjMAXVAL) -> tuple[np.ndarray, np.ndarray]:
        """Rays from one origin at one time (mj_multiRay). ``directions`` (n, 3) must be unit vectors.

        Returns (dist (n,), geom id (n,)) as new arrays; misses and hits
        beyond ``cutoff_m`` are inf / -1.
        """
        dirs = np.asarray(directions, dtype=float)
        n = dirs.shape[0]
        if n > self._cap:
            self._grow(max(n, 2 * self._cap))
        vec = self._vec[:3 * n]
        vec[:] = dirs.reshape(-1)
        dist, gid = self._dist[:n], self._gid[:n]
        hold = self.n_movers and not self._held
        if hold:
            self._save()
            self._place_at(t_s)
        mujoco.mj_multiRay(self.model, self.data, np.asarray(origin, dtype=float), vec, self.geomgroup, 1,
                           self.bodyexclude, gid, dist, None, n, cutoff_m)
        if hold:
            self._restore()
        out_d = dist.copy()
        out_g = gid.copy()
        miss = (out_g < 0) | (out_d > cutoff_m)  # mj_multiRay's cutoff culls geoms by bounds, not hits
        out_d[miss] = np.inf
        out_g[miss] = -1
        return out_d, out_g

    def rays(self, origins, directions, times) -> tuple[np.ndarray, np.ndarray]:
        """Rays with their own origins (n, 3), unit directions (n, 3) and times (n,).

        Each ray sees the movers where they are at its own time. One mj_ray
        per ray (different origins cannot share an mj_multiRay call).
        """
        O = np.asarray(origins, dtype=float)
        D = np.asarray(directions, dtype=float)
        n = O.shape[0]
        if n > self._cap:
            self._grow(max(n, 2 * self._cap))
        dist, views = self._dist, self._gid_views
        m, d, gg, bx = self.model, self.data, self.geomgroup, self.bodyexclude
        ray = mujoco.mj_ray
        if self.n_movers:
            P = self._mover_positions(np.asarray(times, dtype=float))
            xp = d.geom_xpos
            a, b = self.mover_start, self.mover_stop
            saved = xp[a:b].copy()
            for k in range(n):  # mj_ray needs only geom_xpos (no body culling)
                xp[a:b] = P[k]
                dist[k] = ray(m, d, O[k], D[k], gg, 1, bx, views[k])
            xp[a:b] = saved
        else:
            for k in range(n):
                dist[k] = ray(m, d, O[k], D[k], gg, 1, bx, views[k])
        out_d = dist[:n].copy()
        out_g = self._gid[:n].copy()
        out_d[out_g < 0] = np.inf
        return out_d, out_g

    def nearest_points(self, origin, geom_ids, t_s: float, distmax_m: float) -> tuple[np.ndarray, np.ndarray]:
        """``nearest_point`` for several geoms: (distances (n,), points (n, 3)).

        Movers are handled without touching their data: the probe is moved
        by -(p(t) - p_now) and the point shifted back (translation only).
        The distance is measured from ``origin`` to the point (mj_geomDistance
        measures from the probe's 1e-9 m surface)."""
        if self.probe_geom < 0:
            raise ValueError("RayCaster.probe_geom = -1: nearest_points needs a probe geom")
        n = len(geom_ids)
        dist = [0.0] * n
        pts = [None] * n
        xp = self.data.geom_xpos
        pg = self.probe_geom
        old = xp[pg].copy()
        o = np.asarray(origin, dtype=float)
        ox, oy, oz = o.tolist()
        xp[pg] = o
        m, d, dm, gd, ft = self.model, self.data, float(distmax_m), mujoco.mj_geomDistance, self._fromto.reshape(2, 3)
        shift = None
        movers = self._mover_index if self.n_movers and not self._held else {}
        for k, g in enumerate(geom_ids):
            g = int(g)
            j = movers.get(g)
            if j is None:
                dk = gd(m, d, pg, g, dm, ft)
                x, y, z = ft[1].tolist()
            else:   # the mover at p(t): move the probe by -(p(t) - p_now) instead, shift the point back
                if shift is None:
                    shift = (self._mover_positions(float(t_s)) - xp[self.mover_start:self.mover_stop]).tolist()
                sx, sy, sz = shift[j]
                xp[pg] = (ox - sx, oy - sy, oz - sz)
                dk = gd(m, d, pg, g, dm, ft)
                x, y, z = ft[1].tolist()
                x, y, z = x + sx, y + sy, z + sz
                xp[pg] = o
            pts[k] = (x, y, z)
            dist[k] = math.sqrt((x - ox) ** 2 + (y - oy) ** 2 + (z - oz) ** 2) if dk < dm else dk
        xp[pg] = old
        return np.array(dist), np.array(pts, dtype=float).reshape(n, 3)

    def direction_buffer(self, n: int) -> np.ndarray:
        """(n, 3) view of the internal direction buffer, to be filled for ``fan_buffer`` (no copy)."""
        if n > self._cap:
            self._grow(max(n, 2 * self._cap))
        return self._vec[:3 * n].reshape(n, 3)

    def fan_buffer(self, origin: np.ndarray, n: int, t_s: float, cutoff_m: float) -> tuple[np.ndarray, np.ndarray]:
        """``fan`` over the first n unit directions of ``direction_buffer(n)``; returns views
        (distance, geom id) of the internal buffers, valid until the next cast. A miss has geom
        id -1; a hit beyond ``cutoff_m`` is *not* masked (the caller compares the distance)."""
        dist, gid = self._dist[:n], self._gid[:n]
        hold = self.n_movers and not self._held
        if hold:
            self._save()
            self._place_at(t_s)
        mujoco.mj_multiRay(self.model, self.data, origin, self._vec[:3 * n], self.geomgroup, 1,
                           self.bodyexclude, gid, dist, None, n, cutoff_m)
        if hold:
            self._restore()
        return dist, gid

    def fan_list(self, origin: np.ndarray, flat_directions: list, t_s: float) -> tuple[list, list]:
        """``fan`` for a few rays given as a flat list [x0, y0, z0, x1, ...] of unit directions, no cutoff,
        results as lists (distance or inf, geom id or -1): one mj_multiRay without the numpy
        round trips (the radar's line-of-sight rays). ``origin`` must be a float64 (3,) array."""
        n = len(flat_directions) // 3
        if n > self._cap:
            self._grow(max(n, 2 * self._cap))
        self._vec[:3 * n] = flat_directions
        hold = self.n_movers and not self._held
        if hold:
            self._save()
            self._place_at(t_s)
        mujoco.mj_multiRay(self.model, self.data, origin, self._vec[:3 * n], self.geomgroup, 1,
                           self.bodyexclude, self._gid[:n], self._dist[:n], None, n, mujoco.mjMAXVAL)
        if hold:
            self._restore()
        g = self._gid[:n].tolist()
        return [math.inf if gk < 0 else dk for dk, gk in zip(self._dist[:n].tolist(), g)], g

    def nearest_points_list(self, origin: np.ndarray, geom_ids: list, t_s: float, distmax_m: float) -> tuple[list, list]:
        """``nearest_points`` with list results: (distances, [(x, y, z), ...]); ``origin`` a float64 (3,) array."""
        if self.probe_geom < 0:
            raise ValueError("RayCaster.probe_geom = -1: nearest_points needs a probe geom")
        xp = self.data.geom_xpos
        pg = self.probe_geom
        old = xp[pg].copy()
        ox, oy, oz = origin.tolist()
        xp[pg] = origin
        m, d, dm, gd, ft = self.model, self.data, float(distmax_m), mujoco.mj_geomDistance, self._fromto
        to = self._fromto_to
        movers = self._mover_index if self.n_movers and not self._held else None
        shift = None
        dist, pts = [], []
        sqrt = math.sqrt
        for g in geom_ids:
            j = None if movers is None else movers.get(g)
            if j is None:
                dk = gd(m, d, pg, g, dm, ft)
                x, y, z = to.tolist()
            else:   # the mover at p(t): move the probe by -(p(t) - p_now) instead, shift the point back
                if shift is None:
                    shift = (self._mover_positions(float(t_s)) - xp[self.mover_start:self.mover_stop]).tolist()
                sx, sy, sz = shift[j]
                xp[pg] = (ox - sx, oy - sy, oz - sz)
                dk = gd(m, d, pg, g, dm, ft)
                x, y, z = to.tolist()
                x, y, z = x + sx, y + sy, z + sz
                xp[pg] = origin
            pts.append((x, y, z))
            dist.append(sqrt((x - ox) ** 2 + (y - oy) ** 2 + (z - oz) ** 2) if dk < dm else dk)
        xp[pg] = old
        return dist, pts

    def probe_distances(self, geom_ids: list, distmax_m: float, out: np.ndarray, fromto_rows: list) -> None:
        """mj_geomDistance from the probe geom, which the caller has placed, to each geom:
        out[k] its return (>= distmax_m: farther), fromto_rows[k] (6,) its two points; the movers
        where they are now (held). The bare loop of ``nearest_points`` (the radar's hot path)."""
        m, d, pg, gd = self.model, self.data, self.probe_geom, mujoco.mj_geomDistance
        for k, g in enumerate(geom_ids):
            out[k] = gd(m, d, pg, g, distmax_m, fromto_rows[k])

    def nearest_point(self, origin, geom_id: int, t_s: float, distmax_m: float) -> tuple[float, np.ndarray]:
        """Nearest point of geom ``geom_id`` to ``origin`` at time t_s (mj_geomDistance).

        Returns (distance [m], point (3,)); distance >= distmax_m means
        farther than distmax_m (point undefined). Exact for primitives; for
        meshes MuJoCo uses the convex hull (all obstacle meshes here are convex).
        """
        dist, pts = self.nearest_points(origin, [int(geom_id)], t_s, distmax_m)
        return float(dist[0]), pts[0].copy()




