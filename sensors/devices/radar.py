"""Radar (Aerotenna uSharp Patch / uSharp 360, Ainstein SRD-D1): one detection per visible object.

Per update at time t, for each obstacle whose bounding sphere reaches into
[min_range, max_range] and the FOV:

1. Geometry first: the obstacle's nearest surface point to the sensor
   (``mj_geomDistance`` against a probe point; exact for primitives; for
   meshes MuJoCo uses the convex hull, which for the superellipsoid meshes
   here is within the mesh's chord error of the mesh, and the range reported
   is the ray's hit on the mesh in that direction). A radar's range gate
   reports the nearest reflector, so this is the point to report.
2. If that point is inside the FOV and range and a ray to it hits that
   obstacle first (clear line of sight), it is the detection: one
   mj_geomDistance and one ray per obstacle, exact (the line-of-sight
   rays of one update are cast together in one mj_multiRay).
3. Otherwise (nearest point occluded or outside the FOV) ray fans over
   the obstacle's angular window (bounding sphere) clipped to the FOV,
   refined around the best ray down to ``fan_step_deg``, find the nearest
   visible point of that obstacle, if any; its angular error is at most
   ``fan_step_deg`` (a local refinement: of two separate visible parts it
   may keep the one the coarse fan found nearer).

Why not always a fan: the fan's range and angle are quantised by its step,
which at radar distances is coarser than the radar's own angular sigma
(0.07 deg for the uSharp Patch), and a fine fan over every object costs
thousands of rays per update; the geometric point is exact and costs a
distance query and one ray. The fan is kept for the partly hidden or partly outside cases where
the nearest point is not what the radar sees.

Detection: (range, azimuth, elevation) in sensor axes with the thesis noise
(thesis 4.2.3 and 7.3 are 2-D, range and bearing; in 3-D the elevation gets
the same angular sigma as the azimuth, independently);
``range_rate_mps`` = (v_obstacle - v_sensor) . u (u the unit line of sight;
positive opening) for devices that give it (``gives_range_rate``), with
Gaussian noise of 3 sigma = ``range_rate_accuracy_mps``.

Cost: per-world constants and work arrays are built on the first update;
the per-obstacle loops (culling, line of sight, the check of its ray, the
fan's windows and its best rays, noise, compaction) are compiled kernels
(sensors.devices.radar_kernels), and in the common case (straight-line or
no movers) one kernel call does steps 1-2 with MuJoCo's C functions called
directly (sensors.devices.mjc; ``compiled_calls = False`` makes the same
calls through the Python bindings). Noise is drawn ahead in batches from
the radar's own Generator (the same sequence of normals). ``measure_reference``
is the plain-float definition the tests compare with.
``experiments.benchmark_sensors`` times an update against a bare replay of
its MuJoCo calls. The radar sees
obstacles only (ground returns are clutter the device filters; the ground
still blocks the line of sight).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from sensors.detection import Detection, Frame
from sensors.devices import mjc
from sensors.devices import radar_kernels as _k
from sensors.devices.base import RangeSensorConfig, check_positive, fast_detections
from sensors.devices.noise import require_rng
from sensors.frames import SensorPose, direction_from_angles
from uavsim import fastpath

__all__ = ["RadarConfig", "Radar"]


@dataclass(frozen=True, kw_only=True)
class RadarConfig(RangeSensorConfig):
    """Radar. Attributes beyond RangeSensorConfig:

    gives_range_rate: the device reports Doppler range rate.
    range_rate_accuracy_mps: its 3-sigma error [m/s].
    fan_step_deg: angular step of the fallback fan [deg].
    """

    gives_range_rate: bool = False
    range_rate_accuracy_mps: float = 0.3
    fan_step_deg: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("RadarConfig", "range_rate_accuracy_mps", self.range_rate_accuracy_mps, "m/s")
        check_positive("RadarConfig", "fan_step_deg", self.fan_step_deg, "deg")


_G9 = np.linspace(0.0, 1.0, 9)


def _in_fov(az, el, half_h, half_v) -> np.ndarray:
    return (np.abs(az) <= half_h + 1e-12) & (np.abs(el) <= half_v + 1e-12)


class Radar:
    """The radar model. ``rng`` is required when noise is on."""

    def __init__(self, config: RadarConfig, rng: np.random.Generator | None = None) -> None:
        self.config = config
        self.rng = require_rng("Radar", config.noise, rng)
        self._half_h = math.radians(config.fov_h_deg) / 2.0
        self._half_v = math.radians(config.fov_v_deg) / 2.0
        self._rr_sigma = config.range_rate_accuracy_mps / 3.0
        self.n_fallback = 0  # how many detections needed the fan (diagnostics)
        self._wcache = None
        self._bufs: tuple | None = None
        self._pool, self._pool_i = np.zeros(0), 0   # standard normals drawn ahead (``_normals``)
        # steps 1-2 in one compiled call with MuJoCo's C functions (False: through the Python bindings)
        self.compiled_calls = mjc.available()
        self._cbufs = self._fused = None
        self._sig = np.array([config.sigma_range_m, config.sigma_angle_rad, config.sigma_angle_rad])
        self._cov = np.diag(self._sig ** 2)
        if config.fov_h_deg < 180.0 and config.fov_v_deg < 180.0:
            # angle from the boresight of the FOV's corner (az = half_h, el = half_v)
            self._cone = math.acos(math.cos(self._half_h) * math.cos(self._half_v))
        else:
            self._cone = None

    def __getstate__(self) -> dict:
        """Copies and pickles drop the per-world caches (they hold views of, and the addresses of,
        this world's MjData; a copy rebuilds them for its own world)."""
        state = self.__dict__.copy()
        state["_wcache"] = state["_bufs"] = state["_cbufs"] = state["_fused"] = None
        return state

    @property
    def sensor_id(self) -> str:
        return self.config.name

    def candidates(self, t_s: float, pose: SensorPose, world) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Obstacle indices whose bounding sphere may reach into the range interval and the FOV
        (a cone about the boresight through the FOV's corners: a superset), with all centres
        and velocities at t_s."""
        pos, vel = world.obstacle_states(t_s)
        if len(pos) <= 32:   # few obstacles: plain floats are cheaper than numpy's per-call overhead
            return np.array(self._candidates_small(pos, pose, world.bounding_radius_m.tolist()), dtype=int), pos, vel
        return self._candidates_np(pos, pose, world.bounding_radius_m), pos, vel

    def _candidates_np(self, pos, pose, rb) -> np.ndarray:
        cfg = self.config
        rel = pos - pose.position_m
        d = np.sqrt(np.einsum("ij,ij->i", rel, rel))
        ok = (d - rb <= cfg.max_range_m) & (d + rb >= cfg.min_range_m)
        if self._cone is not None:
            ds = np.maximum(d, 1e-12)
            ang = np.arccos(np.clip((rel @ pose.rotation[:, 0]) / ds, -1.0, 1.0))
            margin = np.arcsin(np.minimum(rb / ds, 1.0))
            ok &= (d <= rb) | (ang <= self._cone + margin)
        return np.flatnonzero(ok)

    def _candidates_small(self, pos, pose, rb_all) -> list[int]:
        cfg = self.config
        px, py, pz = pose.position_m.tolist()
        bx, by, bz = pose.rotation[:, 0].tolist()
        rmin, rmax, cone = cfg.min_range_m, cfg.max_range_m, self._cone
        out = []
        for i, ((cx, cy, cz), rb) in enumerate(zip(pos.tolist(), rb_all)):
            rx, ry, rz = cx - px, cy - py, cz - pz
            d = math.sqrt(rx * rx + ry * ry + rz * rz)
            if d - rb > rmax or d + rb < rmin:
                continue
            if cone is not None and d > rb:
                c = max(-1.0, min(1.0, (rx * bx + ry * by + rz * bz) / d))
                if math.acos(c) > cone + math.asin(min(rb / d, 1.0)):
                    continue
            out.append(i)
        return out

    def _fan_points(self, t_s, pose, world, obstacles: np.ndarray, centres: np.ndarray) -> dict:
        """Nearest visible points of several obstacles by ray fans over their angular windows.

        Per obstacle: a 9 x 9 fan over the window of its bounding sphere
        (clipped to the FOV), then 9 x 9 fans around the best ray, each a
        quarter of the previous window, until the spacing is <= ``fan_step_deg``
        (angular error <= fan_step_deg). All obstacles' fans of one stage go
        into one mj_multiRay call. Returns {position in ``obstacles``: (range, unit direction in sensor axes)}.
        """
        cfg = self.config
        R, p0 = pose.rotation, pose.position_m
        x, y, z = ((centres - p0) @ R).T
        rho = np.hypot(x, y)
        r_c = np.hypot(rho, z)
        az_c = np.arctan2(y, x)
        el_c = np.arctan2(z, rho)
        rb = world.bounding_radius_m[obstacles]
        outside = r_c > rb
        half = np.where(outside, np.arcsin(np.clip(rb / np.maximum(r_c, 1e-12), 0.0, 1.0)), math.pi)
        az_half = np.where(outside, np.minimum(
            half / np.maximum(np.cos(np.minimum(np.abs(el_c) + half, math.pi / 2 - 1e-3)), 1e-3), math.pi), math.pi)
        S = np.empty((9, len(obstacles)))   # the fan state, see _fan_stages
        S[0] = az_c - az_half
        S[1] = np.maximum(el_c - half, -self._half_v)
        S[2] = az_c + az_half
        S[3] = np.minimum(el_c + half, self._half_v)
        if cfg.fov_h_deg < 360.0:
            np.maximum(S[0], -self._half_h, out=S[0])
            np.minimum(S[2], self._half_h, out=S[2])
        S[4] = np.inf
        S[5:7] = 0.0
        S[7] = world.obstacle_geom_ids[obstacles]
        S[8] = np.arange(len(obstacles))
        S = S[:, (S[0] <= S[2]) & (S[1] <= S[3])]
        held = world.raycaster.hold(t_s)   # one placement of the movers for all stages
        try:
            return self._fan_stages(t_s, pose, world, S)
        finally:
            if held:
                world.raycaster.release()

    def _fan_stages(self, t_s, pose, world, S) -> dict:
        # S: the state of the live obstacles only, one row per quantity (lo az, lo el, hi az, hi el,
        # best range, best az, best el, geom id, position in the obstacle list), so that dropping
        # obstacles is one compression
        cfg = self.config
        RT = pose.rotation.T
        p0, rc = pose.position_m, world.raycaster
        step_min = math.radians(cfg.fan_step_deg)
        rmin, rmax, hh, hv = cfg.min_range_m, cfg.max_range_m, self._half_h, self._half_v
        clip_h = cfg.fov_h_deg < 360.0
        out_d, out_a, out_e, out_j = [], [], [], []
        for _ in range(16):
            k = S.shape[1]
            if not k:
                break
            L, W = S[0:2], S[2:4] - S[0:2]
            grid = L[:, :, None] + W[:, :, None] * _G9              # (2, k, 9): az of column j, el of row i
            c, sn = np.cos(grid), np.sin(grid)
            local = np.empty((k, 9, 9, 3))                          # [obstacle, el i, az j]
            np.multiply(c[1][:, :, None], c[0][:, None, :], out=local[..., 0])
            np.multiply(c[1][:, :, None], sn[0][:, None, :], out=local[..., 1])
            local[..., 2] = sn[1][:, :, None]
            np.matmul(local.reshape(-1, 3), RT, out=rc.direction_buffer(81 * k))
            dist, gid = rc.fan_buffer(p0, 81 * k, t_s, rmax)
            dist = dist.reshape(k, 81)
            dm = np.where((gid.reshape(k, 81) == S[7][:, None]) & (dist >= rmin) & (dist <= rmax), dist, np.inf)
            kk = dm.argmin(axis=1)
            flat = np.arange(0, 9 * k, 9)
            dk = dm.ravel()[flat * 9 + kk]
            better = dk < S[4]
            S[4] = np.where(better, dk, S[4])
            S[5] = np.where(better, grid[0].ravel()[flat + kk % 9], S[5])
            S[6] = np.where(better, grid[1].ravel()[flat + kk // 9], S[6])
            W = W / 8.0
            found = np.isfinite(S[4])                               # nothing of it visible: drop
            done = found & (np.maximum(W[0], W[1]) <= step_min)     # fine enough: keep its best ray
            if done.any():
                out_d += S[4, done].tolist()
                out_a += S[5, done].tolist()
                out_e += S[6, done].tolist()
                out_j += S[8, done].tolist()
            keep = found & ~done
            if not keep.all():
                S, W = S[:, keep], W[:, keep]
            if not S.shape[1]:
                break
            S[0:2] = S[5:7] - W
            S[2:4] = S[5:7] + W
            np.maximum(S[1], -hv, out=S[1])
            np.minimum(S[3], hv, out=S[3])
            if clip_h:
                np.maximum(S[0], -hh, out=S[0])
                np.minimum(S[2], hh, out=S[2])
        if S.shape[1]:   # the 16-stage cap (not reached at any practical fan_step_deg)
            f = np.isfinite(S[4])
            out_d += S[4, f].tolist()
            out_a += S[5, f].tolist()
            out_e += S[6, f].tolist()
            out_j += S[8, f].tolist()
        if not out_j:
            return {}
        dirs = direction_from_angles(np.array(out_a), np.array(out_e)).tolist()
        return {int(j): (d, tuple(u)) for j, d, u in zip(out_j, out_d, dirs)}

    def _world_data(self, world) -> tuple[list, list, list]:
        """Per-world constants, computed once: obstacle geom ids, line-of-sight tolerances
        (1e-6 m, plus the chord error for meshes) and bounding radii, as lists."""
        c = self._wcache
        if c is None or c[0] is not world:
            chord = getattr(world, "chord_error_m", None)
            n = len(world.obstacle_geom_ids)
            tol = [1e-6] * n if chord is None else (np.asarray(chord, dtype=float) + 1e-6).tolist()
            c = self._wcache = (world, world.obstacle_geom_ids.tolist(), tol, world.bounding_radius_m.tolist())
        return c[1], c[2], c[3]

    def _buffers(self, world):
        """Per-world constants and work arrays of the compiled update (built once per world;
        layout in sensors.devices.radar_kernels)."""
        b = self._bufs
        if b is not None and b[0] is world:
            return b
        cfg, motion, n = self.config, world.motion, len(world.obstacle_geom_ids)
        A = np.asarray(motion.positions(0.0), dtype=float).reshape(n, 3)
        V = np.asarray(motion.velocities(0.0), dtype=float).reshape(n, 3)
        # straight lines (and static): p(t) = A + V t bit for bit, checked like uavsim.encounter.closed_loop's mover update
        linear = all(np.array_equal(A + V * t, motion.positions(t)) for t in (0.37, 12.5, 1e3))
        chord = getattr(world, "chord_error_m", None)
        m = max(n, 1)
        O = np.zeros((n, 11))
        O[:, 0:3], O[:, 6] = A, world.bounding_radius_m
        O[:, 3:6] = V if linear else 0.0
        O[:, 7] = 1e-6 if chord is None else np.asarray(chord, dtype=float) + 1e-6
        I = np.zeros((5, m), np.int64)
        I[4, :n] = world.obstacle_geom_ids
        F = np.zeros((m, 17))
        par = np.array([cfg.min_range_m, cfg.max_range_m, -1.0 if self._cone is None else self._cone,
                        self._half_h + 1e-12, self._half_v + 1e-12, cfg.max_range_m + 1.0,
                        math.radians(cfg.fan_step_deg), float(cfg.fov_h_deg < 360.0), self._half_h, self._half_v,
                        mujoco.mjMAXVAL])
        rc = world.raycaster
        no_movers = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((2, 0, 3)), np.zeros((3, 0, 3)))
        b = self._bufs = (world, linear, O, I, F, [F[k, 1:7] for k in range(m)], F[:, 0], par,
                          world.data.geom_xpos[rc.probe_geom], np.zeros(3), np.zeros(3 * m), V, no_movers,
                          np.zeros((9, m)), np.zeros((m, 4)))
        self._cbufs = self._fused = None
        if mjc.available():   # the buffers of update (sensors.devices.mjc)
            ia = np.array(mjc.addresses() + (world.model._address, world.data._address, rc.probe_geom,
                                             rc.bodyexclude), dtype=np.int64)
            self._cbufs = (ia, np.zeros(3), np.zeros(3 * m), np.zeros(m), np.zeros(m, np.int32),
                           np.ascontiguousarray(rc.geomgroup, dtype=np.uint8))
            parts = rc.hold_parts()
            if linear and (parts is not None or not rc.n_movers):
                # everything measure's fast path reads, in one tuple (see measure)
                self._fused = (world, rc, ia, O, I, F, par, b[8], b[9], parts is not None) + (
                    parts if parts is not None else no_movers) + self._cbufs[1:] + (np.zeros((m, 3)),
                                                                                    np.zeros(m, np.int64), b[10])
        return b

    def _fan_fallback(self, t, p0, R, rc, O, I, F, par, n_c, S_fan, res) -> None:
        """Step 3 for the candidates with status 2 (as ``_fan_stages``, compiled), movers held."""
        k = _k.fan_init(n_c, O, I, p0, R, par, S_fan)
        n_res = 0
        for stage in range(16):
            if not k:
                break
            _k.fan_dirs(S_fan, k, R, rc.direction_buffer(81 * k).reshape(-1))
            dist, gid = rc.fan_buffer(p0, 81 * k, t, par[1])
            k, n_res = _k.fan_update(S_fan, k, dist, gid, par, res, n_res, stage == 15)
        _k.fan_finish(res, n_res, I, F)
        self.n_fallback += n_res

    def _ready(self, k: int) -> tuple[np.ndarray, int]:
        """(pool, i): the next k standard normals of ``rng`` are pool[i:i + k] (not consumed)."""
        if self._pool_i + k > len(self._pool):
            self._pool = np.concatenate([self._pool[self._pool_i:], self.rng.standard_normal(max(768, k))])
            self._pool_i = 0
        return self._pool, self._pool_i

    def _normals(self, k: int) -> np.ndarray:
        """The next k standard normals of ``rng``, drawn ahead in batches of 768 (the same sequence
        as k-sized draws: numpy's Generator draws each normal on its own)."""
        i, pool = self._pool_i, self._pool
        if i + k > len(pool):
            pool = self._pool = np.concatenate([pool[i:], self.rng.standard_normal(max(768, k))])
            i = 0
        self._pool_i = i + k
        return pool[i:i + k]

    def measure(self, t_s: float, pose: SensorPose, world) -> list[Detection]:
        """One update (see the module docstring): the per-obstacle loops compiled
        (sensors.devices.radar_kernels), with MuJoCo's C functions called from the kernel
        (``compiled_calls``) or through the bindings between kernels; the same results as
        ``measure_reference`` (the same random draws, geometry to rounding)."""
        if _FAST.state != "on":
            if _FAST.state is None:
                self._self_check(t_s, pose, world)
            if _FAST.state != "on" and _FAST.state != "checking":
                return self.measure_reference(t_s, pose, world)
        fz = self._fused
        if fz is None or fz[0] is not world:
            if self._bufs is None or self._bufs[0] is not world:
                self._buffers(world)   # a new world: build its buffers (and the fast path's tuple)
            fz = self._fused
        if fz is None or not self.compiled_calls or fz[1]._held:
            return self._measure(t_s, pose, world)
        # the common case in one kernel call: straight-line movers (or none), not held by a caller
        _, rc, ia, O, I, F, par, probe, probe_saved, own, xp, xi, S, AVO, pc, vec, dist, gid, gg, vb, tb, z0 = fz
        cfg = self.config
        t = float(t_s)
        p0, R = pose.position_m, pose.rotation
        noise = cfg.noise
        if noise:
            if self._pool_i + 3 * len(O) > len(self._pool):
                self._ready(3 * len(O))
            pool, i0 = self._pool, self._pool_i
        else:
            pool, i0 = z0, 0
        n_c, n_los, n_fan = _k.update(ia, t, O, I, F, par, p0, R, probe, probe_saved, own, xp, xi, S, AVO, pc, vec,
                                      dist, gid, gg, pool, i0, self._sig, noise, vb, tb)
        if n_fan:   # the movers are still held (own): the fan, then the general tail
            rc._held = rc._held or own
            try:
                self._fan_fallback(t, p0, R, rc, O, I, F, par, n_c, self._bufs[13], self._bufs[14])
            finally:
                if own:
                    rc.release()
            return self._tail(t, pose, world, n_c, 0, True, None, None)
        if not n_los:
            return []
        if cfg.gives_range_rate:
            return self._tail(t, pose, world, n_c, n_los, False, vb[:n_los].copy(), tb[:n_los])
        if noise:
            self._pool_i = i0 + 3 * n_los   # the normals used
        return _detections(t, cfg.name, vb[:n_los].copy(), self._cov, p0, R, None, tb[:n_los].tolist())

    def _measure(self, t_s: float, pose: SensorPose, world) -> list[Detection]:
        """``measure`` in general: the MuJoCo calls through the bindings, movers of any motion."""
        cfg = self.config
        _, linear, O, I, F, rows, gd_out, par, probe, probe_saved, z0, V, no_movers, S_fan, res = self._buffers(world)
        t = float(t_s)
        p0, R = pose.position_m, pose.rotation
        rc = world.raycaster
        # the movers placed at t_s once for all of this update's casts (distances, line of sight, fans):
        # by the cull kernel for straight-line movers, else by rc.hold
        parts = rc.hold_parts()
        own = parts is not None
        xp, xi, S, AVO = parts if own else no_movers
        noise = cfg.noise
        if linear:
            n_c = _k.cull(t, O, I, par, p0, R, probe, probe_saved, own, xp, xi, S, AVO)
        else:
            O[:, 0:3] = world.motion.positions(t)
            n_c = _k.cull(0.0, O, I, par, p0, R, probe, probe_saved, own, xp, xi, S, AVO)
        if not n_c:
            return []
        if own:
            rc._held = held = True   # RayCaster.mark_held
        else:
            held = rc.hold(t)
        try:
            rc.probe_distances(I[1, :n_c].tolist(), par[5], gd_out, rows)
            vec = rc._vec if n_c <= rc._cap else rc.direction_buffer(n_c).reshape(-1)   # room for n_c rays
            n_los = _k.line_of_sight(n_c, O, I, F, par, p0, R, vec, probe, probe_saved)
            if n_los:   # the line-of-sight rays, one mj_multiRay
                dist, gid = rc.fan_buffer(p0, n_los, t, mujoco.mjMAXVAL)
            else:
                dist, gid = rc._dist, rc._gid
            pool, i0 = self._ready(3 * n_los) if noise else (z0, 0)
            vals, truth = np.empty((n_los, 3)), np.empty(n_los, np.int64)
            n_fan = _k.confirm(n_c, n_los, O, I, F, dist, gid, own, xp, xi, S, pool, i0, self._sig,
                               noise, vals, truth)
            if not n_fan and own:
                rc._held = held = False   # the kernel put the movers back
            elif n_fan:   # nearest point occluded or outside the FOV, but the obstacle may be partly visible
                self._fan_fallback(t, p0, R, rc, O, I, F, par, n_c, S_fan, res)
        finally:
            if held:
                rc.release()
        return self._tail(t, pose, world, n_c, n_los, bool(n_fan), vals, truth)

    def _tail(self, t, pose, world, n_c, n_los, after_fan, vals, truth) -> list[Detection]:
        """The Detections from the confirmed candidates (status 3; compacted here after a fan):
        noise (drawn ahead), range rates, Detection objects."""
        cfg, noise = self.config, self.config.noise
        _, linear, O, I, F, rows, gd_out, par, probe, probe_saved, z0, V, no_movers, S_fan, res = self._bufs
        if after_fan:
            n = int(np.count_nonzero(I[3, :n_c] == 3))
            pool, i0 = self._ready(3 * n) if noise else (z0, 0)
            vals, truth = np.empty((n, 3)), np.empty(n, np.int64)
            _k.compact(n_c, I, F, pool, i0, self._sig, noise, vals, truth)
        else:
            n = n_los
        if not n:
            return []
        if noise:
            self._pool_i += 3 * n   # the normals compact used
        R = pose.rotation
        if cfg.gives_range_rate:
            sel = np.flatnonzero(I[3, :n_c] == 3)
            vel = V if linear else world.obstacle_states(t)[1]
            rr = np.einsum("ij,ij->i", vel[I[0, sel]] - pose.velocity_mps, F[sel, 14:17] @ R.T)
            if noise:
                rr = rr + self._normals(n) * self._rr_sigma
            rr = rr.tolist()
        else:
            rr = None
        return _detections(t, cfg.name, vals, self._cov, pose.position_m, R, rr, truth.tolist())

    def _self_check(self, t_s: float, pose: SensorPose, world) -> None:
        """The fast path's self-check (``uavsim.fastpath``), on this process's first radar update that
        sees something: a noise-free copy of this radar measures the same world, pose and time with
        ``measure`` and with ``measure_reference``; they must agree (obstacles, order, values to
        1e-12). Updates that see nothing leave the question open (at most ``_CHECK_TRIES`` of them)."""
        global _CHECK_TRIES
        probe = dataclasses.replace(self.config, noise=False)
        fast, ref = Radar(probe), Radar(probe)
        fast.compiled_calls = self.compiled_calls

        def check() -> str | None:
            a, b = fast.measure(t_s, pose, world), ref.measure_reference(t_s, pose, world)
            if not b and not a and _CHECK_TRIES > 1:
                return fastpath.UNDECIDED
            if [d.truth_id for d in a] != [d.truth_id for d in b]:
                return (f"the compiled update saw obstacles {[d.truth_id for d in a]}, the reference "
                        f"{[d.truth_id for d in b]}")
            for x, y in zip(a, b):
                why = fastpath.compare("a radar detection", (x.value, x.range_rate_mps or 0.0),
                                       (y.value, y.range_rate_mps or 0.0), rtol=0.0, atol=1e-12)
                if why:
                    return why
            return None

        _CHECK_TRIES -= 1
        _FAST.decide(check)

    def measure_reference(self, t_s: float, pose: SensorPose, world) -> list[Detection]:
        """The update in plain Python floats (the reference the compiled ``measure`` is tested against)."""
        cfg = self.config
        gid_all, tol_all, rb_all = self._world_data(world)
        if cfg.gives_range_rate:
            pos, vel = world.obstacle_states(t_s)
        else:   # velocities unused
            pos, vel = world.motion.positions(t_s), None
        if len(pos) <= 32:
            idx = self._candidates_small(pos, pose, rb_all)
        else:
            idx = self._candidates_np(pos, pose, world.bounding_radius_m).tolist()
        n_c = len(idx)
        if not n_c:
            return []
        rc = world.raycaster
        gids = [gid_all[i] for i in idx]
        p0, R = pose.position_m, pose.rotation
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
        px, py, pz = p0.tolist()
        rmin, rmax, hh, hv = cfg.min_range_m, cfg.max_range_m, self._half_h + 1e-12, self._half_v + 1e-12
        found: dict[int, tuple[float, tuple]] = {}
        need_fan: list[int] = []
        # the movers placed at t_s once for all of this update's casts (distances, line of sight, fans)
        held = rc.hold(t_s)
        try:
            dist, pts = rc.nearest_points_list(p0, gids, t_s, rmax + 1.0)
            # candidates whose nearest point is in range and in the FOV: one line-of-sight ray each,
            # all in one mj_multiRay (plain floats: small arrays are slower in numpy)
            los_k, los_d, los_l, flat = [], [], [], []
            atan2, asin, sqrt = math.atan2, math.asin, math.sqrt
            for k in range(n_c):
                dk = dist[k]
                if dk > rmax:
                    continue
                if dk < rmin or dk <= 0.0:
                    need_fan.append(k)
                    continue
                qx, qy, qz = pts[k]
                tk = tol_all[idx[k]]
                if tk > 1e-6:
                    # a mesh: the nearest point is often a vertex, where a ray can slip between the
                    # triangles; aim 1e-6 m towards the centre so the ray crosses a face's interior
                    cx, cy, cz = pos[idx[k]].tolist()
                    ex, ey, ez = cx - qx, cy - qy, cz - qz
                    en = sqrt(ex * ex + ey * ey + ez * ez) or 1.0
                    qx, qy, qz = qx + 1e-6 * ex / en, qy + 1e-6 * ey / en, qz + 1e-6 * ez / en
                    dk = sqrt((qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2)
                ux, uy, uz = (qx - px) / dk, (qy - py) / dk, (qz - pz) / dk
                lx = r00 * ux + r10 * uy + r20 * uz        # sensor axes: R^T u
                ly = r01 * ux + r11 * uy + r21 * uz
                lz = r02 * ux + r12 * uy + r22 * uz
                if abs(atan2(ly, lx)) > hh or abs(asin(max(-1.0, min(1.0, lz)))) > hv:
                    need_fan.append(k)
                    continue
                los_k.append(k)
                los_d.append(dk)
                los_l.append((lx, ly, lz))
                flat += (ux, uy, uz)
            if los_k:
                hds, hgs = rc.fan_list(p0, flat, t_s)   # the line-of-sight rays
                for k, dk, l, hd, hg in zip(los_k, los_d, los_l, hds, hgs):
                    # meshes: MuJoCo's distance uses the convex hull, within the chord error of the mesh;
                    # report the mesh surface along that ray (hd), an exact ray cast
                    if hg == gids[k] and abs(hd - dk) <= tol_all[idx[k]] + 1e-6 * dk:
                        found[k] = (hd, l)
                    else:
                        need_fan.append(k)
            # nearest point occluded or outside the FOV, but the obstacle may be partly visible
            if need_fan:
                need_fan.sort()
                nf = np.array(need_fan)
                ia = np.array(idx)
                for m, f in self._fan_points(t_s, pose, world, ia[nf], pos[ia[nf]]).items():
                    self.n_fallback += 1
                    found[need_fan[m]] = f
        finally:
            if held:
                rc.release()
        if not found:
            return []
        js = sorted(found)
        n = len(js)
        rows = []
        for j in js:
            r, (lx, ly, lz) = found[j]
            rows.append((r, atan2(ly, lx), atan2(lz, math.hypot(lx, ly))))
        rae = np.array(rows)
        if cfg.noise:
            rae += self.rng.standard_normal((n, 3)) * self._sig
        rr = [None] * n
        if cfg.gives_range_rate:
            ia = np.array(idx)[js]
            L = np.array([found[j][1] for j in js])
            rr_true = np.einsum("ij,ij->i", vel[ia] - pose.velocity_mps, L @ R.T)
            if cfg.noise:
                rr_true = rr_true + self.rng.standard_normal(n) * self._rr_sigma
            rr = rr_true.tolist()
        return fast_detections(float(t_s), cfg.name, Frame.SPHERICAL, rae, self._cov, p0, R, rr, [idx[j] for j in js])


def _detections(t_s, sensor_id, values, cov, p0, R, range_rates, truth_ids) -> list[Detection]:
    """``base.fast_detections`` for a radar update (range rates None: none), one dict copy each."""
    tmpl = {"t_s": t_s, "sensor_id": sensor_id, "frame": Frame.SPHERICAL, "value": None, "covariance": cov,
            "sensor_position_m": p0, "sensor_rotation": R, "range_rate_mps": None, "truth_id": None}
    new, out = object.__new__, []
    if range_rates is None:
        for v, tid in zip(list(values), truth_ids):   # list(): row views faster than the array iterator
            d = new(Detection)
            dd = d.__dict__
            dd.update(tmpl)
            dd["value"], dd["truth_id"] = v, tid
            out.append(d)
    else:
        for v, tid, rr in zip(list(values), truth_ids, range_rates):
            d = new(Detection)
            dd = d.__dict__
            dd.update(tmpl)
            dd["value"], dd["truth_id"], dd["range_rate_mps"] = v, tid, rr
            out.append(d)
    return out


def _rae3(r: float, lx: float, ly: float, lz: float) -> tuple[float, float, float]:
    """(range, azimuth, elevation) of the point at range r along the unit sensor-axes direction l."""
    return r, math.atan2(ly, lx), math.atan2(lz, math.hypot(lx, ly))


_CHECK_TRIES = 1000   # updates with nothing in view before the compiled update is taken on trust
_FAST = fastpath.register(
    "radar", "the radar's compiled update (cull, nearest points, line of sight, fan, noise)",
    "Radar.measure_reference (plain Python floats)", lambda: fastpath.UNDECIDED, lazy=True,
    kernels=fastpath.module_kernels(_k.__name__))
