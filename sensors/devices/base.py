"""What every sensor model shares: config validation, the Sensor protocol,
the world it looks at, and the adapter that binds a sensor to the runner.

A sensor model's core is pure:

    measure(t_s, pose: SensorPose, world: WorldView) -> list[Detection]

(``pose`` is the sensor's true world pose at ``t_s``). It does not know the
runner; :class:`SensorHook` does the binding (runner hook at the sensor's
rate, pose from ``runner.pose_at``, delivery after the latency).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from sensors.detection import Detection, Frame, fast_detection, fast_detections
from sensors.devices.mount import Mount, mount_offset
from sensors.devices.noise import angle_sigma_rad, range_sigma_m
from sensors.frames import SensorPose
from uavsim.checks import finite_number
from uavsim.flight.attitude import quat_to_rotmat
from uavsim.flight.body_rays import sensor_pose

__all__ = [
    "SensorConfig", "RangeSensorConfig", "Sensor", "WorldView", "SensorHook", "attach_to_runner", "runner_pose",
    "SensorGroupHook", "attach_group_to_runner",
    "check_positive", "check_fov", "check_nonnegative", "spherical_detection", "fast_detection", "fast_detections",
]


def check_positive(cls: str, name: str, value, unit: str) -> None:
    finite_number(cls, name, value, minimum=0.0, strict=True, unit=unit)


def check_nonnegative(cls: str, name: str, value, unit: str) -> None:
    finite_number(cls, name, value, minimum=0.0, unit=unit)


def check_fov(cls: str, name: str, value, upper_deg: float = 360.0) -> None:
    finite_number(cls, name, value, minimum=0.0, strict=True, maximum=upper_deg, unit="deg")


@dataclass(frozen=True, kw_only=True)
class SensorConfig:
    """Fields every device has.

    Attributes:
        name: sensor id carried by its Detections (e.g. ``radar_nose``).
        rate_hz: measurement rate [Hz].
        latency_s: delay from measurement to delivery [s].
        mount: where it sits on the airframe.
        noise: add the Gaussian measurement noise (False: exact measurements).
    """

    name: str
    rate_hz: float
    mount: Mount
    latency_s: float = 0.0
    noise: bool = True

    def __post_init__(self) -> None:
        cls = type(self).__name__
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"{cls}.name = {self.name!r}: must be a non-empty string")
        check_positive(cls, "rate_hz", self.rate_hz, "Hz")
        check_nonnegative(cls, "latency_s", self.latency_s, "s")
        if not isinstance(self.mount, Mount):
            raise ValueError(f"{cls}.mount = {self.mount!r}: must be a sensors.devices.mount.Mount")
        if not isinstance(self.noise, bool):
            raise ValueError(f"{cls}.noise = {self.noise!r}: must be True or False")


@dataclass(frozen=True, kw_only=True)
class RangeSensorConfig(SensorConfig):
    """A ranging device (laser, lidar, radar, ultrasonic).

    Attributes:
        max_range_m, min_range_m: returns outside [min, max] are not reported.
        fov_h_deg, fov_v_deg: full horizontal / vertical field of view, in (0, 360] deg.
        accuracy_m: 3-sigma range error (thesis 7.3).
        angle_sigma_deg: angular sigma override; None uses the thesis rule
            sigma = (accuracy/3) / (max_range/2).
    """

    max_range_m: float
    fov_h_deg: float
    fov_v_deg: float
    accuracy_m: float
    min_range_m: float = 0.0
    angle_sigma_deg: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        cls = type(self).__name__
        check_positive(cls, "max_range_m", self.max_range_m, "m")
        check_nonnegative(cls, "min_range_m", self.min_range_m, "m")
        if self.min_range_m >= self.max_range_m:
            raise ValueError(f"{cls}.min_range_m = {self.min_range_m!r}: must be < max_range_m = {self.max_range_m}")
        check_fov(cls, "fov_h_deg", self.fov_h_deg)
        check_fov(cls, "fov_v_deg", self.fov_v_deg, 180.0)
        check_positive(cls, "accuracy_m", self.accuracy_m, "m")
        if self.angle_sigma_deg is not None:
            check_positive(cls, "angle_sigma_deg", self.angle_sigma_deg, "deg")

    @property
    def sigma_range_m(self) -> float:
        return range_sigma_m(self.accuracy_m)

    @property
    def sigma_angle_rad(self) -> float:
        if self.angle_sigma_deg is not None:
            return math.radians(self.angle_sigma_deg)
        return angle_sigma_rad(self.accuracy_m, self.max_range_m)

@runtime_checkable
class WorldView(Protocol):
    """What sensor models read from the world (uavsim.world.assembly.World implements it)."""

    raycaster: object                    # uavsim.world.raycast.RayCaster
    obstacle_geom_ids: np.ndarray        # (n,) geom id per obstacle
    geom_obstacle: np.ndarray            # (ngeom,) obstacle index per geom, -1 for others
    bounding_radius_m: np.ndarray        # (n,)
    cooperative: np.ndarray              # (n,) bool: broadcasts ADS-B
    chord_error_m: np.ndarray            # (n,) mesh chord error (0 for primitives)

    def obstacle_states(self, t_s: float) -> tuple[np.ndarray, np.ndarray]: ...


@runtime_checkable
class Sensor(Protocol):
    """A sensor model: a config plus runtime state (its Generator)."""

    config: SensorConfig

    @property
    def sensor_id(self) -> str: ...

    def measure(self, t_s: float, pose: SensorPose, world: WorldView) -> list[Detection]: ...


def _quat_mat(q) -> np.ndarray:
    """Rotation matrix of a (w, x, y, z) quaternion, normalised here, in plain floats (cheap for one)."""
    return np.array(_quat_floats(*(q.tolist() if isinstance(q, np.ndarray) else q if type(q) is tuple
                                    else (float(c) for c in q)))).reshape(3, 3)


def _quat_floats(w: float, x: float, y: float, z: float) -> tuple:
    """``quat_to_rotmat`` of the normalised quaternion (9 row-major floats)."""
    n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    return quat_to_rotmat(w * n, x * n, y * n, z * n)


def _pose_parts(pose):
    """(position, rotation, velocity, angular velocity) from a runner pose in any of the usual forms:
    a tuple (position, quaternion w-x-y-z or 3x3 rotation[, velocity[, omega_world]]) or an object
    with position_m / rotation (or quat_wxyz) / velocity_mps / angular_velocity_radps."""
    def get(obj, *names):
        for n in names:
            if hasattr(obj, n):
                return getattr(obj, n)
        return None

    if type(pose) is tuple and len(pose) == 2 and isinstance(pose[1], np.ndarray) and pose[1].shape == (4,):
        # the runner's (position, quaternion): the hot path
        return np.asarray(pose[0], dtype=float), _quat_mat(pose[1]), None, None
    if isinstance(pose, (tuple, list)):
        p, r = pose[0], pose[1]
        v = pose[2] if len(pose) > 2 else None
        w = pose[3] if len(pose) > 3 else None
    else:
        p = get(pose, "position_m", "pos", "position")
        r = get(pose, "rotation", "R", "xmat", "mat")
        if r is None:
            r = get(pose, "quat_wxyz", "quat")
        v = get(pose, "velocity_mps", "vel", "velocity")
        w = get(pose, "angular_velocity_radps", "omega_radps", "omega")
    r = np.asarray(r, dtype=float)
    r = _quat_mat(r) if r.shape == (4,) else r.reshape(3, 3)
    p = np.asarray(p, dtype=float)
    v = None if v is None else np.asarray(v, dtype=float)
    w = None if w is None else np.asarray(w, dtype=float)
    return p, r, v, w


def runner_pose(runner, t_s: float, with_velocity: bool = True):
    """(position, rotation, velocity, omega_world) of the aircraft at t_s from a runner.

    Position and orientation from ``runner.pose_floats_at(t_s)`` (or
    ``pose_at``; interpolated in the last physics step); velocity and body rates (FLU) from the runner's
    current state if it has them (``velocity``, ``body_rates_flu``): the end
    of the step, which for range rate is exact to O(dt * acceleration).
    ``with_velocity=False`` skips them (v, omega None) for sensors that do not use them.
    """
    pf = getattr(runner, "pose_floats_at", None)
    if pf is not None:   # the same interpolation in plain floats (cheaper than pose_at's arrays)
        x, y, z, qw, qx, qy, qz = pf(t_s)
        p, R, v, w = np.array((x, y, z)), _quat_mat((qw, qx, qy, qz)), None, None
    else:
        p, R, v, w = _pose_parts(runner.pose_at(t_s))
    if not with_velocity:
        return p, R, None, None
    vel = getattr(runner, "velocity", None)
    rates = getattr(runner, "body_rates_flu", None)
    if vel is not None:
        v = np.asarray(vel, dtype=float)
    if rates is not None:
        w = R @ np.asarray(rates, dtype=float)
    return p, R, v, w


_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


class SensorHook:
    """Binds a sensor to a world and (optionally) a runner.

    ``sensor_pose(p_body, R_world_body, v_body, omega_world)`` turns the
    aircraft pose into the sensor pose (site offset and mount rotation,
    velocity v + omega x r). Calling the hook as a runner callback
    ``hook(t_s, runner)`` measures at ``t_s`` with ``runner.pose_at(t_s)``
    and queues the detections; ``deliver(t_now)`` pops those whose
    ``t_s + latency_s <= t_now``. The sensor velocity is filled in only
    for devices that report range rate (``needs_velocity``); zero otherwise.
    """

    def __init__(self, sensor: Sensor, world) -> None:
        self.sensor = sensor
        self.world = world
        self.pending: list[Detection] = []
        self.n_measurements = 0
        # only range-rate devices read the sensor velocity
        self.needs_velocity = bool(getattr(sensor.config, "gives_range_rate", False))
        self.name = sensor.sensor_id
        self.rate_hz = sensor.config.rate_hz
        self.hooks = [self]   # as a group of one (sensors.devices.hooks.DetectionHook)
        self._set_pose_constants()

    def _set_pose_constants(self) -> None:
        self.offset_m, self.R_body_sensor = mount_offset(self.world, self.sensor.config.mount)
        self._off = tuple(np.asarray(self.offset_m, dtype=float).tolist())
        self._rbs = tuple(np.asarray(self.R_body_sensor, dtype=float).reshape(9).tolist())
        # the compiled pose's constants and scratch: mount (offset; sensor_pose reads only that), R_body_sensor,
        # body rotation, ray
        self._pose_k = (np.array([(*self._off, 1.0, 0.0, 0.0, 0.0, 1.0)]), np.array(self._rbs), np.zeros(9),
                        np.zeros((1, 6)))

    def remount(self, mount: Mount) -> None:
        """Point the sensor along another mount (its config's ``mount`` replaced; everything else, its
        Generator and its counters included, kept): what ``uavsim.encounter.shared_prefix`` does to a
        flight forked before this sensor saw anything."""
        if not isinstance(mount, Mount):
            raise ValueError(f"SensorHook.remount mount = {mount!r}: must be a sensors.devices.mount.Mount")
        self.sensor.config = dataclasses.replace(self.sensor.config, mount=mount)
        self._set_pose_constants()

    def sensor_pose(self, p_body, R_world_body, v_body=None, omega_world=None) -> SensorPose:
        R = np.asarray(R_world_body, dtype=float)
        lever = R @ self.offset_m
        if v_body is None:
            v = _ZERO3
        elif omega_world is None:
            v = np.asarray(v_body, dtype=float)
        else:   # v + omega x lever, in floats (np.cross costs more than the rest of the pose)
            (wx, wy, wz), (lx, ly, lz), (vx, vy, vz) = omega_world.tolist(), lever.tolist(), np.asarray(
                v_body, dtype=float).tolist()
            v = np.array((vx + wy * lz - wz * ly, vy + wz * lx - wx * lz, vz + wx * ly - wy * lx))
        pose = object.__new__(SensorPose)   # arrays are float64 already: skip the re-conversion
        object.__setattr__(pose, "position_m", np.asarray(p_body, dtype=float) + lever)
        object.__setattr__(pose, "rotation", R @ self.R_body_sensor)
        object.__setattr__(pose, "velocity_mps", v)
        return pose

    def pose_from_floats(self, x: float, y: float, z: float, Rf: tuple, velocity_mps: np.ndarray = _ZERO3) -> SensorPose:
        """``sensor_pose`` for a body position and a row-major body rotation Rf (9 floats), with the
        given sensor velocity (default zero), in plain floats (two small arrays instead of four numpy
        products)."""
        R0, R1, R2, R3, R4, R5, R6, R7, R8 = Rf
        ox, oy, oz = self._off
        m0, m1, m2, m3, m4, m5, m6, m7, m8 = self._rbs
        pose = object.__new__(SensorPose)
        object.__setattr__(pose, "position_m", np.array((
            x + R0 * ox + R1 * oy + R2 * oz, y + R3 * ox + R4 * oy + R5 * oz, z + R6 * ox + R7 * oy + R8 * oz)))
        object.__setattr__(pose, "rotation", np.array((
            (R0 * m0 + R1 * m3 + R2 * m6, R0 * m1 + R1 * m4 + R2 * m7, R0 * m2 + R1 * m5 + R2 * m8),
            (R3 * m0 + R4 * m3 + R5 * m6, R3 * m1 + R4 * m4 + R5 * m7, R3 * m2 + R4 * m5 + R5 * m8),
            (R6 * m0 + R7 * m3 + R8 * m6, R6 * m1 + R7 * m4 + R8 * m7, R6 * m2 + R7 * m5 + R8 * m8))))
        object.__setattr__(pose, "velocity_mps", velocity_mps)
        return pose

    def pose_from_unit_quat(self, x: float, y: float, z: float, w: float, i: float, j: float, k: float,
                            velocity_mps: np.ndarray = _ZERO3) -> SensorPose:
        """``pose_from_floats`` for a body position and a unit quaternion (w, i, j, k), as
        ``Runner.pose_floats_at`` returns it (already normalised: not normalised again)."""
        return self.pose_from_floats(x, y, z, quat_to_rotmat(w, i, j, k), velocity_mps)

    def measure_at(self, t_s: float, aircraft_pose) -> list[Detection]:
        p, R, v, w = _pose_parts(aircraft_pose)
        dets = self.sensor.measure(t_s, self.sensor_pose(p, R, v, w), self.world)
        self.n_measurements += 1
        self.pending.extend(dets)
        return dets

    def pose_from_runner(self, t_s: float, runner) -> SensorPose:
        """The sensor's true pose at ``t_s`` from the runner's pose in its last physics step
        (``pose_floats_at``, composed with the mount in plain floats). Range-rate devices get the
        sensor velocity v + omega x lever from the runner's state at the end of the step (exact to
        O(dt * acceleration)); the others zero."""
        se = getattr(runner, "step_endpoints", None)
        if se is not None and not self.needs_velocity:   # the same arithmetic, compiled (uavsim.flight.body_rays)
            t0, t1, qa, qb = se()
            out = np.empty(12)
            k = self._pose_k
            if sensor_pose(t_s, t0, t1, qa, qb, k[0], k[1], k[2], k[3], out) == 0:
                pose = object.__new__(SensorPose)   # (its fields in __dict__ at once, as __init__ would store)
                pose.__dict__.update(position_m=out[:3], rotation=out[3:].reshape(3, 3), velocity_mps=_ZERO3)
                return pose
        return self._pose_from_floats_at(t_s, runner)   # (outside the step: pose_floats_at raises)

    def _pose_from_floats_at(self, t_s: float, runner) -> SensorPose:
        """``pose_from_runner`` through ``runner.pose_floats_at`` in plain floats (the reference of its
        compiled path; the only path for range-rate devices and for runners without ``step_endpoints``)."""
        pf = getattr(runner, "pose_floats_at", None)
        if pf is None:   # a runner-like object with pose_at only
            p, R, v, w = runner_pose(runner, t_s, self.needs_velocity)
            return self.sensor_pose(p, R, v, w)
        x, y, z, qw, qx, qy, qz = pf(t_s)
        Rf = quat_to_rotmat(qw, qx, qy, qz)
        pose = self.pose_from_floats(x, y, z, Rf)
        vel = getattr(runner, "velocity", None) if self.needs_velocity else None
        if vel is not None:
            (vx, vy, vz), (lx, ly, lz) = np.asarray(vel, dtype=float).tolist(), (pose.position_m - (x, y, z)).tolist()
            rates = getattr(runner, "body_rates_flu", None)
            wx = wy = wz = 0.0
            if rates is not None:
                wx, wy, wz = (np.array(Rf).reshape(3, 3) @ np.asarray(rates, dtype=float)).tolist()
            object.__setattr__(pose, "velocity_mps", np.array((vx + wy * lz - wz * ly, vy + wz * lx - wx * lz,
                                                                vz + wx * ly - wy * lx)))
        return pose

    def tick(self, t_s: float, runner) -> list[Detection]:
        """Measure at ``t_s`` (``pose_from_runner``); the detections due at ``runner.time_s`` (latency)."""
        dets = self.sensor.measure(t_s, self.pose_from_runner(t_s, runner), self.world)
        self.n_measurements += 1
        if self.sensor.config.latency_s == 0.0:
            return dets
        self.pending.extend(dets)
        return self.deliver(runner.time_s)

    def quiet_test(self) -> dict | None:
        """For a sensor with ``quiet_geometry`` (``sensors.devices.radar.Radar``): what the compiled physics
        loop (``uavsim.flight.compiled_loop``) needs to run a tick that sees nothing without calling
        ``tick``: ``mount`` (the sensor offset and boresight in body axes, the max range: a ray fixed to
        the airframe), ``radar()`` (the sensor's obstacle table and cull parameters, or None while the test
        may not be used: also while detections wait for their latency) and ``skipped(k)``, which counts k
        such ticks as ``tick`` would. None for other sensors."""
        geometry = getattr(self.sensor, "quiet_geometry", None)
        if geometry is None:
            return None
        lat = self.sensor.config.latency_s
        world = self.world

        def radar():
            return None if lat != 0.0 and self.pending else geometry(world)

        def skipped(k: int) -> None:
            self.n_measurements += k

        m = self._rbs
        mount = np.array((*self._off, m[0], m[3], m[6], 0.0, float(self.sensor.config.max_range_m)))
        return {"radar": radar, "mount": mount, "skipped": skipped}

    def __call__(self, t_s: float, runner) -> None:
        """As a runner hook: measure at ``t_s`` and queue the detections (read them with ``deliver``)."""
        dets = self.sensor.measure(t_s, self.pose_from_runner(t_s, runner), self.world)
        self.n_measurements += 1
        if dets:
            self.pending.extend(dets)

    def deliver(self, t_now_s: float) -> list[Detection]:
        lat = self.sensor.config.latency_s
        out = [d for d in self.pending if d.t_s + lat <= t_now_s + 1e-12]
        if out:
            self.pending = [d for d in self.pending if d.t_s + lat > t_now_s + 1e-12]
        return out


class SensorGroupHook:
    """Several sensors at one rate on one runner hook, each measuring from its own mount
    (``SensorHook.pose_from_runner``). ``hooks[i].deliver`` gives member i's detections after
    ``hook(t_s, runner)``; ``tick`` returns them. Single-ray lasers have a faster group:
    ``sensors.devices.laser_group.LaserGroupHook``."""

    def __init__(self, sensors, world) -> None:
        self.hooks = [SensorHook(s, world) for s in sensors]
        rates = {s.config.rate_hz for s in sensors}
        if len(rates) != 1:
            raise ValueError(f"SensorGroupHook rate_hz = {sorted(rates)}: members must share one rate")
        self.rate_hz = rates.pop()
        self.name = "+".join(h.sensor.sensor_id for h in self.hooks)

    def tick(self, t_s: float, runner) -> list[Detection]:
        """Measure every member at ``t_s``; the detections due at ``runner.time_s``, member by member."""
        out: list[Detection] = []
        for h in self.hooks:
            out.extend(h.tick(t_s, runner))
        return out

    def __call__(self, t_s: float, runner) -> None:
        for h in self.hooks:
            h(t_s, runner)


def attach_group_to_runner(sensors, runner, world, name: str | None = None) -> SensorGroupHook:
    """Register sensors sharing a rate on one runner hook (e.g. two lasers at 388 Hz)."""
    group = SensorGroupHook(list(sensors), world)
    runner.add_hook(name or "+".join(h.sensor.sensor_id for h in group.hooks), group.rate_hz, group)
    return group


def attach_to_runner(sensor: Sensor, runner, world) -> SensorHook:
    """Register ``sensor`` on ``runner`` at its own rate; returns the hook (read ``deliver``)."""
    hook = SensorHook(sensor, world)
    runner.add_hook(sensor.sensor_id, sensor.config.rate_hz, hook)
    return hook


def spherical_detection(t_s: float, config: RangeSensorConfig, rae_true, pose: SensorPose,
                        rng: np.random.Generator | None, truth_id: int | None = None,
                        range_rate_mps: float | None = None, covariance: np.ndarray | None = None,
                        sigma: np.ndarray | None = None) -> Detection:
    """A (range, azimuth, elevation) Detection with the thesis noise added when ``config.noise``."""
    sig = np.array([config.sigma_range_m, config.sigma_angle_rad, config.sigma_angle_rad]) if sigma is None else sigma
    value = rng.normal(rae_true, sig) if config.noise else np.array(rae_true, dtype=float)
    cov = np.diag(sig ** 2) if covariance is None else covariance
    return fast_detection(float(t_s), config.name, Frame.SPHERICAL, value, cov, pose.position_m, pose.rotation,
                          range_rate_mps, truth_id)
