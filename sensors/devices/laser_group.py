"""Single-ray rangefinders sharing one rate on one runner hook, with a compiled pose and an exact cull.

At 388 Hz per LW20/C most laser ticks see nothing. ``LaserGroupHook.tick``
makes one compiled call (``sensors.devices.laser_kernel.laser_tick_geometry``)
that interpolates the body pose at the tick time as
``Runner.pose_floats_at`` does, forms each laser's origin p + R o and
boresight R b and culls the rays that can reach no geom (exact: mj_ray culls
by the same bounding spheres, and boxes are tested as boxes); then one ``RayCaster.ray`` per remaining
laser at the tick time, and a Detection only on a hit in
[min_range_m, max_range_m], drawn by that laser's own
``Rangefinder.detection_from_range`` (its own Generator, as ``measure``).
It gives the detections of ``SensorHook`` + ``Rangefinder.measure`` for each
member (tests/sensors/devices/test_laser_group.py).

``miss_sink`` (default None: nothing is kept): a callable
``sink(sensor_id, t_s (n,), origins (n, 3), directions (n, 3))`` given each
ray cast that found no return within max_range_m (the safe shape fitter's
free space, ``uavsim.encounter.ray_fitting``); it draws nothing, so the
detections are the same with or without it. Rays the cull drops are given
too: they reach no geom within max_range_m, so they are exact misses, and
a near miss is free space just beside an obstacle (for a ball, its bounding
sphere is the ball). The compiled loop runs such ticks itself with a sink
too: it writes each one's rays as a row (``quiet_test``'s ``miss_rows``),
which ``give_miss_rows`` hands to the sink as ``tick`` would, in the same
order: to ``miss_block_sink(member ids, rows)`` if set (the rows as the
kernel wrote them, decoded by the sink when it needs them), else to
``miss_sink`` with one sensor id per ray (a sequence).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from sensors.detection import Detection
from sensors.devices.base import SensorHook
from sensors.devices.laser_kernel import CULL_EPS_M, laser_tick_geometry
from sensors.devices.mount import mount_offset
from sensors.devices.rangefinder import Rangefinder
from sensors.frames import SensorPose

__all__ = ["LaserGroupHook", "is_simple_laser", "cull_geometry", "miss_rows_as_rays"]

_CULL_MAX_SPHERES = 1024  # above this many geoms the laser rays go straight to the ray cast
_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


def miss_rows_as_rays(member_ids, rows: np.ndarray) -> tuple[list, np.ndarray, np.ndarray, np.ndarray]:
    """The compiled loop's miss rows of a laser group (k, 1 + 6 m: a tick's time, then each member's ray
    origin (3) [m] and direction (3)) as the arguments one sink call would get: a sensor id per ray, times
    (k m,), origins (k m, 3), directions (k m, 3), in ``LaserGroupHook.tick``'s order (tick, then member)."""
    k, m = len(rows), len(member_ids)
    rays = rows[:, 1:].reshape(k * m, 6)
    return list(member_ids) * k, np.repeat(rows[:, 0], m), rays[:, :3].copy(), rays[:, 3:].copy()


def is_simple_laser(sensor: Any) -> bool:
    """A single-ray rangefinder without latency (``LaserGroupHook`` applies)."""
    return isinstance(sensor, Rangefinder) and sensor.single_ray and sensor.config.latency_s == 0.0


def cull_geometry(world) -> tuple[bool, list, list, list | None, list]:
    """What a laser ray can hit, for the exact cull of ``laser_kernel.segment_may_hit``.

    (cull possible, planes [(c, n)], static bounding spheres [(c, r + eps)],
    linear movers [(a, v, r + eps)] or None, static boxes [(c, R row-major, half sizes + eps)]).
    The geoms are those the raycaster sees (its static group, without the airframe body); movers are
    the raycaster's straight-line movers (any other motion: no cull). mj_ray
    culls by the same ``geom_rbound`` spheres and tests a box exactly, so a ray that enters none of
    the spheres and boxes within max_range_m, and crosses no plane, is a miss.
    """
    rc, model, data = world.raycaster, world.model, world.data
    mask = rc.static_geomgroup if rc.static_geomgroup is not None else rc.geomgroup
    planes, spheres, boxes = [], [], []
    for g in range(model.ngeom):
        grp = int(model.geom_group[g])
        if grp > 5 or not mask[grp] or int(model.geom_bodyid[g]) == rc.bodyexclude or rc.mover_start <= g < rc.mover_stop:
            continue
        c = tuple(float(v) for v in data.geom_xpos[g])
        if int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_PLANE):
            planes.append(c + tuple(float(v) for v in data.geom_xmat[g].reshape(3, 3)[:, 2]))
        elif int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_HFIELD) or not model.geom_rbound[g] > 0:
            return False, [], [], None, []
        elif int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_BOX):
            boxes.append(c + tuple(float(v) for v in data.geom_xmat[g]) +
                         tuple(float(v) + CULL_EPS_M for v in model.geom_size[g]))
        else:
            spheres.append(c + (float(model.geom_rbound[g]) + CULL_EPS_M,))
    linear = rc.linear_mover_spheres() if rc.n_movers else None
    if rc.n_movers and (rc.static_geomgroup is None or linear is None):
        return False, [], [], None, []
    movers = [r[:6] + (r[6] + CULL_EPS_M,) for r in linear] if rc.n_movers else None
    if len(spheres) + len(boxes) + (len(movers) if movers else 0) > _CULL_MAX_SPHERES:
        return False, [], [], None, []  # very many geoms: the cull loop would cost more than mj_ray's own culling
    return True, planes, spheres, movers, boxes


class LaserGroupHook:
    """Single-ray rangefinders without latency at one rate (e.g. the two LW20/C) on one runner hook.

    ``tick(t_s, runner)`` returns the tick's detections of all members (no
    latency: all due at once); calling the hook ``hook(t_s, runner)`` queues
    them on the members instead (``hooks[i].deliver``), as ``SensorGroupHook``.
    The runner must give ``step_endpoints()`` and ``pose_floats_at(t_s)``
    (``uavsim.flight.runner.Runner``).
    """

    def __init__(self, sensors, world) -> None:
        sensors = list(sensors)
        bad = [s.sensor_id for s in sensors if not is_simple_laser(s)]
        if bad or not sensors:
            raise ValueError(f"LaserGroupHook sensors = {bad or sensors!r}: must be single-ray rangefinders "
                             "without latency (at least one)")
        rates = {float(s.config.rate_hz) for s in sensors}
        if len(rates) != 1:
            raise ValueError(f"LaserGroupHook rate_hz = {sorted(rates)}: members must share one rate")
        self.rate_hz = rates.pop()
        self.world = world
        self.hooks = [SensorHook(s, world) for s in sensors]
        self.name = "+".join(h.sensor.sensor_id for h in self.hooks)
        self._member_ids = tuple(h.sensor.sensor_id for h in self.hooks)
        self._table = np.array([self._row(h, h.offset_m, h.R_body_sensor) for h in self.hooks]).reshape(-1, 8)
        self._members = [(h, h.sensor, float(h.sensor.config.min_range_m), float(h.sensor.config.max_range_m))
                         for h in self.hooks]
        cull, planes, spheres, movers, boxes = cull_geometry(world)
        self._cull = cull
        self._planes = np.array(planes, dtype=float).reshape(-1, 6)
        self._spheres = np.array(spheres, dtype=float).reshape(-1, 4)
        self._boxes = np.array(boxes, dtype=float).reshape(-1, 15)
        self._movers = np.array(movers or [], dtype=float).reshape(-1, 7)
        self._rot, self._rays = np.empty(9), np.empty((len(self.hooks), 6))
        self._ray = world.raycaster.ray
        self.miss_sink = None  # sink(sensor_id, t (n,), origins (n, 3), directions (n, 3)) of the misses cast
        self.miss_block_sink = None  # sink(member ids, rows (k, 1 + 6 m)) of the compiled loop's quiet ticks
        self.watch = None   # set by ``watch_mounts``
        self._quiet = None

    def _row(self, hook: SensorHook, offset_m: np.ndarray, R_body_sensor: np.ndarray) -> np.ndarray:
        cfg = hook.sensor.config
        return np.array([*offset_m, *R_body_sensor[:, 0], float(cfg.min_range_m), float(cfg.max_range_m)])

    def watch_mounts(self, mounts: list[list], on_reach) -> None:
        """Also cull the rays of other mounts of the members, without casting them: ``mounts[k]`` is one
        Mount per member (design k). At the first tick where a ray of design k may reach a geom (the exact
        cull of ``tick``), ``on_reach(t_s, ks)`` is called with the designs reaching, before the members are
        measured; they are no longer watched (``unwatch``). ``on_reach`` may ``remount`` the members. The
        watched rows ride in the laser table (the compiled loop's quiet test sees them), so a tick where only
        a watched ray may hit also comes here. ``uavsim.encounter.shared_prefix`` uses it to fork a flight
        for each design just before the design could first see anything."""
        n = len(self.hooks)
        if len(mounts) * n + n > 63:
            raise ValueError(f"LaserGroupHook.watch_mounts: {len(mounts)} designs of {n} lasers: at most "
                             f"{63 // n - 1} (one bit per ray in the cull's mask)")
        rows = [self._table[:n]]
        for k, ms in enumerate(mounts):
            if len(ms) != n:
                raise ValueError(f"LaserGroupHook.watch_mounts mounts[{k}] has {len(ms)} mounts: must be {n}")
            for h, m in zip(self.hooks, ms):
                off, R = mount_offset(self.world, m)
                rows.append(self._row(h, off, R)[None])
        self._table = np.concatenate(rows)
        self._rays = np.empty((len(self._table), 6))
        if self._quiet is not None:   # before the flight starts: the compiled loop reads the table at its start
            self._quiet["lasers"] = self._table
        self.watch = {"designs": list(range(len(mounts))), "on_reach": on_reach}

    def unwatch(self, k: int) -> None:
        """Stop watching design k: its rows take the first member's row (they cull as it does, so the
        compiled loop stops no more often than without them; the table keeps its shape, which the compiled
        loop holds)."""
        n = len(self.hooks)
        self.watch["designs"].remove(k)
        self._table[n + n * k:n + n * (k + 1)] = self._table[0]

    def stop_watching(self) -> None:
        """No design watched (``unwatch`` of every one)."""
        n = len(self.hooks)
        self._table[n:] = self._table[0]
        self.watch = None

    def remount(self, mounts: list) -> None:
        """Point the members along other mounts (one Mount per member; ``SensorHook.remount``), in place in
        the laser table."""
        for n, (h, m) in enumerate(zip(self.hooks, mounts)):
            h.remount(m)
            self._table[n] = self._row(h, h.offset_m, h.R_body_sensor)

    def _reached(self, t_s: float, mask: int) -> bool:
        """Call ``on_reach`` for the watched designs whose rays may reach at this tick; whether there were any."""
        w, n = self.watch, len(self.hooks)
        ks = [k for k in w["designs"] if (mask >> (n + n * k)) & ((1 << n) - 1)]
        if not ks:
            return False
        for k in ks:
            self.unwatch(k)
        w["on_reach"](t_s, ks)
        return True

    def tick(self, t_s: float, runner) -> list[Detection]:
        """Measure every member at ``t_s`` (inside the runner's last physics step); the detections."""
        t0, t1, prev_q, cur_q = runner.step_endpoints()
        rot, rays = self._rot, self._rays
        mask = laser_tick_geometry(t_s, t0, t1, prev_q, cur_q, self._table, self._cull, self._planes,
                                   self._spheres, self._boxes, self._movers, rot, rays)
        if self.watch is not None and mask > 0 and self._reached(t_s, mask):
            # on_reach may have remounted the members (a forked flight): measure them as they are now
            mask = laser_tick_geometry(t_s, t0, t1, prev_q, cur_q, self._table, self._cull, self._planes,
                                       self._spheres, self._boxes, self._movers, rot, rays)
        if mask > 0:
            mask &= (1 << len(self.hooks)) - 1   # the members' rays (watched rows come after them)
        sink = self.miss_sink
        if mask <= 0:
            if mask < 0:
                runner.pose_floats_at(t_s)  # raises: t_s outside the last physics step
            for n, h in enumerate(self.hooks):
                h.n_measurements += 1
                if sink is not None:
                    sink(h.sensor.sensor_id, np.array([t_s]), rays[n, :3].copy()[None], rays[n, 3:].copy()[None])
            return []
        world, ray = self.world, self._ray
        out: list[Detection] = []
        for n, (hook, sen, rmin, rmax) in enumerate(self._members):
            hook.n_measurements += 1
            if not mask >> n & 1:   # no geom's bounding sphere or plane within reach: a miss (exact)
                if sink is not None:
                    sink(sen.sensor_id, np.array([t_s]), rays[n, :3].copy()[None], rays[n, 3:].copy()[None])
                continue
            o, d = rays[n, :3].copy(), rays[n, 3:]
            dist, gid = ray(o, d, t_s, unit=True)
            if not (rmin <= dist <= rmax):
                if dist > rmax and sink is not None:
                    sink(sen.sensor_id, np.array([t_s]), o[None], d[None].copy())
                continue
            pose = SensorPose(o, rot.reshape(3, 3) @ hook.R_body_sensor, _ZERO3)
            out.extend(sen.detection_from_range(t_s, dist, gid, pose, world))
        return out

    def quiet_test(self) -> dict:
        """What the compiled physics loop needs to run a tick that sees nothing without calling ``tick``
        (``uavsim.flight.compiled_loop``): the laser table, the cull geometry, and ``skipped(k)``, which
        counts k such ticks as ``tick`` would (each member's ``n_measurements``). With a miss sink (set
        before this call) also ``members`` and ``miss_rows``: ``give_miss_rows``."""
        def skipped(k: int) -> None:
            for h in self.hooks:
                h.n_measurements += k
        self._quiet = {"lasers": self._table, "cull": self._cull, "planes": self._planes, "spheres": self._spheres,
                       "boxes": self._boxes, "movers": self._movers, "skipped": skipped}
        if self.miss_sink is not None:
            self._quiet["members"], self._quiet["miss_rows"] = len(self.hooks), self.give_miss_rows
        return self._quiet

    def give_miss_rows(self, rows: np.ndarray) -> None:
        """Hand the sink the misses of ticks that saw nothing, run by the compiled loop: ``rows`` (k, 1 + 6 m),
        a tick each, in time order: its time [s], then each member's ray origin (3) [m] and direction (3),
        as ``laser_tick_geometry`` gives them. One call: the rows themselves to ``miss_block_sink``, else
        ``miss_sink`` with one sensor id per ray, in ``tick``'s order (tick by tick, member by member)."""
        if len(rows) == 0:
            return
        if self.miss_block_sink is not None:
            self.miss_block_sink(self._member_ids, rows)
        else:
            self.miss_sink(*miss_rows_as_rays(self._member_ids, rows))

    def __call__(self, t_s: float, runner) -> None:
        for d in self.tick(t_s, runner):
            next(h for h in self.hooks if h.sensor.sensor_id == d.sensor_id).pending.append(d)

