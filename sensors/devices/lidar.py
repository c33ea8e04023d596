"""Scanning lidar: a laser rangefinder on a servo (Lightware LW20/C in scanning mode).

The servo steps across the horizontal FOV in ``step_deg`` steps (0.5 deg,
thesis 7.5), one measurement per step at the device's measurement rate
(388 /s for the LW20/C). Ray k is cast at its own time t_k = k / rate_hz
from the sensor pose at t_k, against the moving obstacles where they are
at t_k, so a sweep smears with the aircraft's motion as a real one does.

Servo positions: az_j = -fov/2 + j step, j = 0..n-1 (for a 360-deg FOV the
last position before +180 deg). ``SweepPattern.BOUNCE`` goes back and forth
(period 2(n-1) rays, a sweep = n-1 rays), ``SAWTOOTH`` restarts at -fov/2
(a sweep = n rays). The scan plane can be tilted by ``tilt_deg`` about the
sensor's y axis (nose-up positive): beam direction Ry(-tilt) (cos az, sin az, 0);
the reported (azimuth, elevation) are those of the actual beam direction.

The thesis's FOV study (7.5) assumed 50 sweeps per second whatever the FOV:
``LidarConfig.rate_for_sweeps(50, fov_h_deg)`` gives the measurement rate
that does that (e.g. 7,000 /s for 70 deg), and the preset
``lw20c_lidar_thesis`` uses it.

Runner use: one ray per tick through ``measure`` at ``rate_hz``, or, cheaper
at high rates, ``measure_span(t_a, t_b, pose_track, world)`` from a slower
hook, which casts every scheduled ray in (t_a, t_b] from poses given by
``pose_track(times) -> (positions (n, 3), R_world_sensor (n, 3, 3))``;
``linear_pose_track`` interpolates two poses (linear position, slerp
rotation) the way the runner interpolates inside one physics step.

``Lidar.miss_sink`` (default None): a callable ``sink(sensor_id, t_s (n,),
origins (n, 3), directions (n, 3))`` given the rays of ``measure`` and
``scan`` that found no return within max_range_m (free space for the safe
shape fitter, ``uavsim.encounter.ray_fitting``); it draws nothing, so the
detections are the same with or without it.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from sensors.detection import Detection, Frame, fast_detection
from sensors.devices.base import RangeSensorConfig, SensorHook, check_positive, runner_pose
from sensors.devices.noise import require_rng
from sensors.frames import SensorPose, cartesian_to_spherical, interpolate_rotations, rot_y

__all__ = ["SweepPattern", "LidarConfig", "LidarScan", "Lidar", "linear_pose_track", "LidarHook",
           "attach_lidar_to_runner"]


class SweepPattern(enum.Enum):
    BOUNCE = "bounce"
    SAWTOOTH = "sawtooth"


@dataclass(frozen=True, kw_only=True)
class LidarConfig(RangeSensorConfig):
    """Scanning lidar. ``rate_hz`` is the measurement (ray) rate; ``fov_v_deg`` the beam divergence.

    Attributes:
        step_deg: servo step [deg] (0.5 in the thesis).
        tilt_deg: scan-plane tilt about the sensor y axis [deg], in [-90, 90].
        pattern: SweepPattern.BOUNCE or SAWTOOTH.
    """

    step_deg: float = 0.5
    tilt_deg: float = 0.0
    pattern: SweepPattern = SweepPattern.BOUNCE

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("LidarConfig", "step_deg", self.step_deg, "deg")
        if self.step_deg > self.fov_h_deg:
            raise ValueError(f"LidarConfig.step_deg = {self.step_deg!r}: must be <= fov_h_deg = {self.fov_h_deg}")
        if not (math.isfinite(self.tilt_deg) and abs(self.tilt_deg) <= 90.0):
            raise ValueError(f"LidarConfig.tilt_deg = {self.tilt_deg!r}: must be in [-90, 90] deg")
        if not isinstance(self.pattern, SweepPattern):
            raise ValueError(f"LidarConfig.pattern = {self.pattern!r}: must be one of {[p.value for p in SweepPattern]}")

    @staticmethod
    def _n_positions(fov_h_deg: float, step_deg: float) -> int:
        if fov_h_deg >= 360.0:
            return int(round(360.0 / step_deg))
        return int(math.floor(fov_h_deg / step_deg + 1e-9)) + 1

    @property
    def n_positions(self) -> int:
        return self._n_positions(self.fov_h_deg, self.step_deg)

    @property
    def servo_angles_rad(self) -> np.ndarray:
        """Servo azimuths [rad] of the n positions."""
        return np.radians(-self.fov_h_deg / 2.0 + self.step_deg * np.arange(self.n_positions))

    @property
    def rays_per_sweep(self) -> int:
        n = self.n_positions
        return max(n - 1, 1) if self.pattern is SweepPattern.BOUNCE else n

    @property
    def sweep_period_s(self) -> float:
        return self.rays_per_sweep / self.rate_hz

    @staticmethod
    def rate_for_sweeps(sweeps_per_s: float, fov_h_deg: float, step_deg: float = 0.5,
                        pattern: SweepPattern = SweepPattern.BOUNCE) -> float:
        """Measurement rate [1/s] giving ``sweeps_per_s`` full sweeps per second."""
        n = LidarConfig._n_positions(fov_h_deg, step_deg)
        per = max(n - 1, 1) if pattern is SweepPattern.BOUNCE else n
        return float(sweeps_per_s) * per


@dataclass
class LidarScan:
    """Raw rays of a span (arrays, one entry per ray; misses have range inf, geom -1)."""

    t_s: np.ndarray
    index: np.ndarray
    origin_m: np.ndarray
    rotation: np.ndarray
    direction_sensor: np.ndarray
    range_m: np.ndarray
    geom_id: np.ndarray

    def hit_points_world(self) -> np.ndarray:
        """World points of the hits (n_hits, 3)."""
        hit = np.isfinite(self.range_m)
        d = np.einsum("nij,nj->ni", self.rotation[hit], self.direction_sensor[hit])
        return self.origin_m[hit] + d * self.range_m[hit, None]


def linear_pose_track(pose_a: SensorPose, t_a_s: float, pose_b: SensorPose, t_b_s: float):
    """pose_track(times) interpolating two sensor poses (linear position, slerp rotation,
    ``sensors.frames.interpolate_rotations``)."""
    pa, pb, Ra, Rb = pose_a.position_m, pose_b.position_m, pose_a.rotation, pose_b.rotation
    if t_b_s <= t_a_s:
        return lambda times: (np.broadcast_to(pb, (len(np.atleast_1d(times)), 3)),
                              np.broadcast_to(Rb, (len(np.atleast_1d(times)), 3, 3)))
    span = t_b_s - t_a_s

    def track(times):
        t = np.atleast_1d(np.asarray(times, dtype=float))
        s = np.clip((t - t_a_s) / span, 0.0, 1.0)
        return pa + s[:, None] * (pb - pa), interpolate_rotations(Ra, Rb, s)

    return track


class Lidar:
    """The scanning lidar model. ``rng`` is required when noise is on."""

    def __init__(self, config: LidarConfig, rng: np.random.Generator | None = None) -> None:
        self.config = config
        self.rng = require_rng("Lidar", config.noise, rng)
        az = config.servo_angles_rad
        plane = np.stack([np.cos(az), np.sin(az), np.zeros_like(az)], axis=1)
        self._local = plane @ rot_y(-math.radians(config.tilt_deg)).T
        self._rae = cartesian_to_spherical(self._local)  # (n, 3): (1, az, el) of each beam
        n = config.n_positions
        if config.pattern is SweepPattern.BOUNCE and n > 1:
            period = 2 * (n - 1)
            j = np.arange(period)
            self._sequence = np.where(j < n, j, period - j)
        else:
            self._sequence = np.arange(n)
        self._sig = np.array([config.sigma_range_m, config.sigma_angle_rad, config.sigma_angle_rad])
        self._cov = np.diag(self._sig ** 2)
        self.miss_sink = None  # sink(sensor_id, t (n,), origins (n, 3), directions (n, 3)) of the misses cast

    @property
    def sensor_id(self) -> str:
        return self.config.name

    # ----------------------------------------------------------- schedule
    def position_index(self, k) -> np.ndarray:
        """Servo position index of ray number k (k = round(t * rate_hz))."""
        return self._sequence[np.mod(np.asarray(k), len(self._sequence))]

    def ray_numbers(self, t_start_s: float, t_end_s: float) -> np.ndarray:
        """Ray numbers k with t_k = k / rate_hz in (t_start_s, t_end_s]."""
        r = self.config.rate_hz
        k0 = math.floor(t_start_s * r + 1e-9) + 1
        k1 = math.floor(t_end_s * r + 1e-9)
        return np.arange(k0, k1 + 1)

    # ----------------------------------------------------------- casting
    def scan(self, t_start_s: float, t_end_s: float, pose_track, world) -> LidarScan:
        """Cast every scheduled ray in (t_start_s, t_end_s], each at its own time and pose."""
        k = self.ray_numbers(t_start_s, t_end_s)
        t = k / self.config.rate_hz
        P, R = pose_track(t)
        P = np.ascontiguousarray(P, dtype=float)
        R = np.asarray(R, dtype=float)
        local = self._local[self.position_index(k)]
        D = np.ascontiguousarray(np.einsum("nij,nj->ni", R, local))
        dist, gid = world.raycaster.rays(P, D, t)
        far = dist > self.config.max_range_m
        bad = far | (dist < self.config.min_range_m)
        if self.miss_sink is not None and np.any(far):
            self.miss_sink(self.config.name, t[far], P[far], D[far])
        dist[bad] = np.inf
        gid[bad] = -1
        return LidarScan(t, k, P, R, local, dist, gid)

    def sweep(self, t_after_s: float, pose_track, world) -> LidarScan:
        """The ``rays_per_sweep`` rays scheduled after ``t_after_s`` (a sweep's worth of rays,
        from wherever the servo is then)."""
        return self.scan(t_after_s, t_after_s + self.config.rays_per_sweep / self.config.rate_hz,
                         pose_track, world)

    def detections(self, scan: LidarScan, world) -> list[Detection]:
        """Detections (range, azimuth, elevation) of the hits of a scan, noise added if on."""
        hit = np.flatnonzero(np.isfinite(scan.range_m))
        if not len(hit):
            return []
        idx = self.position_index(scan.index[hit])
        values = self._rae[idx].copy()
        values[:, 0] = scan.range_m[hit]
        if self.config.noise:
            values += self.rng.standard_normal(values.shape) * self._sig
        truth = world.geom_obstacle[scan.geom_id[hit]]
        name, cov = self.config.name, self._cov
        ts, org, rot = scan.t_s.tolist(), scan.origin_m, scan.rotation
        tr = truth.tolist()
        return [fast_detection(ts[i], name, Frame.SPHERICAL, values[j], cov, org[i], rot[i], None,
                               tr[j] if tr[j] >= 0 else None)
                for j, i in enumerate(hit.tolist())]

    def measure_span(self, t_start_s: float, t_end_s: float, pose_track, world) -> list[Detection]:
        return self.detections(self.scan(t_start_s, t_end_s, pose_track, world), world)

    def measure(self, t_s: float, pose: SensorPose, world) -> list[Detection]:
        """The single ray scheduled at t_s (k = round(t_s * rate_hz)), from ``pose``."""
        k = int(round(t_s * self.config.rate_hz))
        j = int(self._sequence[k % len(self._sequence)])
        u = pose.rotation @ self._local[j]
        dist, gid = world.raycaster.ray(pose.position_m, u, t_s, unit=True)
        if not (self.config.min_range_m <= dist <= self.config.max_range_m):
            if dist > self.config.max_range_m and self.miss_sink is not None:
                self.miss_sink(self.config.name, np.array([float(t_s)]), np.array(pose.position_m, float)[None],
                               u[None])
            return []
        rae = self._rae[j].copy()
        rae[0] = dist
        value = self.rng.normal(rae, self._sig) if self.config.noise else rae
        truth = int(world.geom_obstacle[gid])
        return [fast_detection(float(t_s), self.config.name, Frame.SPHERICAL, value, self._cov, pose.position_m,
                               pose.rotation, None, truth if truth >= 0 else None)]


_FEW_RAYS = 6   # per physics step; above this, rays share one interpolation of the step's poses


class LidarHook(SensorHook):
    """Runs a Lidar from runner hooks, every ray at its own time and pose.

    ``per_step=False``: one hook tick per ray (at ``rate_hz``), the ray cast
    from ``runner.pose_at`` of its time. ``per_step=True`` (for rates above
    the physics rate, e.g. the thesis's 7,000 rays/s): one hook per physics
    step casting every ray scheduled in the step, each from its own pose:
    ``runner.pose_at`` of its time for up to 6 rays in the step, else the
    pose interpolated (linear position, slerp) between the step's ends,
    which is what ``pose_at`` does; steps without a scheduled ray cost
    almost nothing.
    """

    def __init__(self, lidar: Lidar, world, per_step: bool = False) -> None:
        super().__init__(lidar, world)
        self.per_step = per_step
        self._t_prev: float | None = None
        self.n_rays = 0

    def __call__(self, t_s: float, runner) -> None:
        lid = self.sensor
        if not self.per_step:
            p, R, v, w = runner_pose(runner, t_s, False)
            dets = lid.measure(t_s, self.sensor_pose(p, R, v, w), self.world)
            self.n_rays += 1
            if dets:
                self.pending.extend(dets)
                self.n_measurements += len(dets)
            return
        t0 = self._t_prev if self._t_prev is not None else t_s - 0.5 / lid.config.rate_hz
        self._t_prev = t_s
        ks = lid.ray_numbers(t0, t_s)
        if not len(ks):
            return
        if len(ks) <= _FEW_RAYS:   # a few rays: the runner's own pose at each ray time is cheaper
            rate = lid.config.rate_hz
            for k in ks.tolist():
                tk = k / rate
                p, R, _, _ = runner_pose(runner, tk, False)
                dets = lid.measure(tk, self.sensor_pose(p, R), self.world)
                self.n_rays += 1
                if dets:
                    self.pending.extend(dets)
                    self.n_measurements += len(dets)
            return
        p1, R1, _, _ = runner_pose(runner, t_s, False)
        pose1 = self.sensor_pose(p1, R1)
        if t0 < t_s and self.n_rays:
            p0, R0, _, _ = runner_pose(runner, t0, False)
            track = linear_pose_track(self.sensor_pose(p0, R0), t0, pose1, t_s)
        else:
            track = linear_pose_track(pose1, t_s, pose1, t_s)
        scan = lid.scan(t0, t_s, track, self.world)
        self.n_rays += len(scan.t_s)
        dets = lid.detections(scan, self.world)
        if dets:
            self.pending.extend(dets)
            self.n_measurements += len(dets)


def attach_lidar_to_runner(lidar: Lidar, runner, world) -> LidarHook:
    """Register a lidar on the runner: one tick per ray when its rate is at most the physics
    rate, else one hook per physics step casting that step's rays (each at its own time)."""
    physics_hz = 1.0 / runner.dt_s
    per_step = lidar.config.rate_hz > physics_hz
    hook = LidarHook(lidar, world, per_step)
    runner.add_hook(lidar.sensor_id, physics_hz if per_step else lidar.config.rate_hz, hook)
    return hook
