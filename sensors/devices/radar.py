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

from sensors.detection import Detection, Frame, fast_detections
from sensors.devices import mjc
from sensors.devices import radar_kernels as _k
from sensors.devices.base import RangeSensorConfig, check_positive
from sensors.devices.noise import require_rng
from sensors.devices.radar_reference import RadarReference  # noqa: E402
from sensors.frames import SensorPose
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






class Radar(RadarReference):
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
        self._cbufs = self._fused = self._pack = None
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
        state["_wcache"] = state["_bufs"] = state["_cbufs"] = state["_fused"] = state["_pack"] = None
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
        self._cbufs = self._fused = self._pack = None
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
                self._pack = self._packed(self._fused)
        return b

    def _packed(self, fz) -> tuple | None:
        """update_packed's int64 vector for the arrays of ``fz`` (``_fused``) and its own pose, pool and
        time buffers; None if an array is not C-contiguous with the dtype update expects."""
        _, rc, ia, O, I, F, par, probe, probe_saved, own, xp, xi, S, AVO, pc, vec, dist, gid, gg, vb, tb, z0 = fz
        P = _k.PACK
        a = np.zeros(P.SIZE, np.int64)
        p, R, tv = np.zeros(3), np.zeros((3, 3)), np.zeros(1)
        arrays = ((P.IA, ia, np.int64), (P.O, O, np.float64), (P.I, I, np.int64), (P.F, F, np.float64),
                  (P.PAR, par, np.float64), (P.P, p, np.float64), (P.R, R, np.float64), (P.PROBE, probe, np.float64),
                  (P.PROBE_SAVED, probe_saved, np.float64), (P.XP, xp, np.float64), (P.XI, xi, np.float64),
                  (P.S, S, np.float64), (P.AVO, AVO, np.float64), (P.PC, pc, np.float64), (P.VEC, vec, np.float64),
                  (P.DIST, dist, np.float64), (P.GID, gid, np.int32), (P.GG, gg, np.uint8),
                  (P.SIG, self._sig, np.float64), (P.OUT, vb, np.float64), (P.TRUTH, tb, np.int64))
        for slot, arr, dt in arrays:
            if arr.dtype != dt or not arr.flags["C_CONTIGUOUS"]:
                return None
            a[slot] = arr.ctypes.data
        a[P.N], a[P.M], a[P.OWN] = len(O), F.shape[0], 1 if own else 0
        a[P.K_XP], a[P.K_XI], a[P.N_GG] = xp.shape[0], xi.shape[0], gg.shape[0]
        if S.shape != (2, xp.shape[0], 3) or AVO.shape != (3, xp.shape[0], 3) or xp.shape[1:] != (3,) or \
                xi.shape[1:] != (3,) or len(probe) != 3 or vec.shape[0] != 3 * F.shape[0]:
            return None
        return a, memoryview(a), p, R, tv, [None]   # ..., the pool whose address a holds

    def quiet_geometry(self, world) -> tuple[np.ndarray, np.ndarray] | None:
        """What a compiled caller needs to tell an update that sees nothing from its cull alone
        (``uavsim.flight.body_rays.radar_quiet``): (the obstacle table O (n, 11), par: min range, max
        range, cone half-angle or -1), or None when that test is not the update's: the compiled update
        not on (yet), this world's buffers not built, movers not on straight lines, or a subclass whose
        ``measure`` may differ. An update whose cull leaves no candidate returns no detection, casts
        nothing and uses no normal (``measure`` and ``_measure`` both start with that cull)."""
        b = self._bufs
        if type(self) is not Radar or _FAST.state != "on" or b is None or b[0] is not world or not b[1]:
            return None
        return b[2], b[7]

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
        pk = self._pack
        if pk is not None:   # one argument vector (update_packed): the pose copied into its buffers
            a, av, pb, Rb, tv, held_pool = pk
            pb[:] = p0
            Rb[:] = R
            tv[0] = t
            if pool is not held_pool[0]:
                held_pool[0] = pool
                av[_k.PACK.Z], av[_k.PACK.N_Z] = pool.ctypes.data, len(pool)
            av[_k.PACK.Z0], av[_k.PACK.NOISE] = i0, 1 if noise else 0
            n_c, n_los, n_fan = _k.update_packed(a, tv)
        else:
            n_c, n_los, n_fan = _k.update(ia, t, O, I, F, par, p0, R, probe, probe_saved, own, xp, xi, S, AVO, pc,
                                          vec, dist, gid, gg, pool, i0, self._sig, noise, vb, tb)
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
        return fast_detections(t, cfg.name, Frame.SPHERICAL, vb[:n_los].copy(), self._cov, p0, R, None,
                               tb[:n_los].tolist())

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
        return fast_detections(t, cfg.name, Frame.SPHERICAL, vals, self._cov, pose.position_m, R, rr, truth.tolist())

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







_CHECK_TRIES = 1000   # updates with nothing in view before the compiled update is taken on trust
_FAST = fastpath.register(
    "radar", "the radar's compiled update (cull, nearest points, line of sight, fan, noise)",
    "Radar.measure_reference (plain Python floats)", lambda: fastpath.UNDECIDED, lazy=True,
    kernels=fastpath.module_kernels(_k.__name__))
