"""Frame conversions: sensor <-> body <-> world, spherical <-> Cartesian.

Conventions (README "Conventions", sensors.detection):

- world: x east, y north, z up; body: x forward, y left, z up; sensor:
  x along the boresight, y left, z up.
- spherical (range r, azimuth az, elevation el) in sensor axes, azimuth
  positive to the left (about +z), elevation positive up:
  x = r cos(el) cos(az), y = r cos(el) sin(az), z = r sin(el).
- A rotation ``R_ab`` maps vectors in frame b to frame a (v_a = R_ab v_b);
  a pose (p, R) of frame b in frame a maps points: x_a = p + R x_b.
- Mount angles: the sensor axes are the body axes turned by azimuth about
  body +z (left positive), then elevation (nose-up positive), then roll
  about the new boresight (right-hand about +x, which in FLU axes is
  right-side-down, matching the reported roll convention):
  R_body_sensor = Rz(az) Ry(-el) Rx(roll).

All functions accept stacked inputs (leading dimensions broadcast).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sensors.detection import Frame
from uavsim.flight.attitude import quat_to_rotmat

__all__ = [
    "spherical_to_cartesian", "cartesian_to_spherical", "rot_x", "rot_y", "rot_z", "mount_rotation",
    "SensorPose", "compose", "transform_points", "inverse_transform_points", "sensor_to_body",
    "body_to_sensor", "sensor_to_world", "world_to_sensor", "quat_to_mat", "direction_from_angles",
    "interpolate_rotations", "detection_point_world",
]


def direction_from_angles(az_rad, el_rad) -> np.ndarray:
    """Unit vectors (..., 3) in sensor axes for azimuth/elevation [rad]."""
    az = np.asarray(az_rad, dtype=float)
    el = np.asarray(el_rad, dtype=float)
    ce = np.cos(el)
    return np.stack(np.broadcast_arrays(ce * np.cos(az), ce * np.sin(az), np.sin(el)), axis=-1)


def spherical_to_cartesian(rae) -> np.ndarray:
    """(..., 3) [r, az, el] -> (..., 3) [x, y, z] in the same axes."""
    rae = np.asarray(rae, dtype=float)
    return rae[..., :1] * direction_from_angles(rae[..., 1], rae[..., 2])


def cartesian_to_spherical(xyz) -> np.ndarray:
    """(..., 3) [x, y, z] -> (..., 3) [r, az, el]; az in (-pi, pi], el in [-pi/2, pi/2]."""
    xyz = np.asarray(xyz, dtype=float)
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    rho = np.hypot(x, y)
    return np.stack([np.hypot(rho, z), np.arctan2(y, x), np.arctan2(z, rho)], axis=-1)


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def mount_rotation(azimuth_rad: float, elevation_rad: float, roll_rad: float) -> np.ndarray:
    """R_body_sensor = Rz(az) Ry(-el) Rx(roll) (see module docstring)."""
    return rot_z(azimuth_rad) @ rot_y(-elevation_rad) @ rot_x(roll_rad)


def quat_to_mat(quat_wxyz) -> np.ndarray:
    """Unit quaternion (w, x, y, z) (MuJoCo order, normalised here) -> 3x3 rotation matrix."""
    w, x, y, z = (float(v) for v in np.asarray(quat_wxyz, dtype=float) / np.linalg.norm(quat_wxyz))
    return np.array(quat_to_rotmat(w, x, y, z)).reshape(3, 3)


@dataclass(frozen=True, eq=False)
class SensorPose:
    """True world pose of a sensor at one time.

    Attributes:
        position_m: sensor origin in the world (3,).
        rotation: world-from-sensor rotation R_ws (3, 3); column 0 is the boresight.
        velocity_mps: world velocity of the sensor origin (3,) (for range rate).
    """

    position_m: np.ndarray
    rotation: np.ndarray
    velocity_mps: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_m", np.asarray(self.position_m, dtype=float))
        object.__setattr__(self, "rotation", np.asarray(self.rotation, dtype=float))
        object.__setattr__(self, "velocity_mps", np.asarray(self.velocity_mps, dtype=float))

    def to_world(self, points_sensor) -> np.ndarray:
        return sensor_to_world(points_sensor, self.position_m, self.rotation)

def compose(p_ab, R_ab, p_bc, R_bc):
    """Pose of c in a from pose of b in a and of c in b: (p_ab + R_ab p_bc, R_ab R_bc)."""
    p_ab, R_ab = np.asarray(p_ab, float), np.asarray(R_ab, float)
    p_bc, R_bc = np.asarray(p_bc, float), np.asarray(R_bc, float)
    return p_ab + np.einsum("...ij,...j->...i", R_ab, p_bc), R_ab @ R_bc


def transform_points(points, p, R) -> np.ndarray:
    """x_a = p + R x_b for points (..., 3) in frame b, pose (p, R) of b in a."""
    return np.asarray(p, float) + np.einsum("...ij,...j->...i", np.asarray(R, float), np.asarray(points, float))


def inverse_transform_points(points, p, R) -> np.ndarray:
    """x_b = R^T (x_a - p)."""
    d = np.asarray(points, float) - np.asarray(p, float)
    return np.einsum("...ji,...j->...i", np.asarray(R, float), d)


def sensor_to_body(points_sensor, mount_position_m, R_body_sensor) -> np.ndarray:
    """Sensor-frame points -> body frame, for a mount at ``mount_position_m`` (body axes)."""
    return transform_points(points_sensor, mount_position_m, R_body_sensor)


def body_to_sensor(points_body, mount_position_m, R_body_sensor) -> np.ndarray:
    return inverse_transform_points(points_body, mount_position_m, R_body_sensor)


def sensor_to_world(points_sensor, sensor_position_m, R_world_sensor) -> np.ndarray:
    """Sensor-frame points -> world, given the sensor's world pose (e.g. from a Detection)."""
    return transform_points(points_sensor, sensor_position_m, R_world_sensor)


def world_to_sensor(points_world, sensor_position_m, R_world_sensor) -> np.ndarray:
    return inverse_transform_points(points_world, sensor_position_m, R_world_sensor)


def interpolate_rotations(R0, R1, s) -> np.ndarray:
    """Slerp between rotation matrices: R0 exp(s log(R0^T R1)) for s (n,) in [0, 1] -> (n, 3, 3).

    Closed form (Rodrigues) of the relative rotation's axis and angle, no
    quaternion round trip; below 1e-6 rad the angle is taken from atan2 (acos rounds
    angles below ~1e-8 rad to 0); an exactly zero relative rotation returns R0.
    """
    R0 = np.asarray(R0, float)
    Rr = R0.T @ np.asarray(R1, float)
    s = np.atleast_1d(np.asarray(s, float))
    c = max(-1.0, min(1.0, 0.5 * (Rr[0, 0] + Rr[1, 1] + Rr[2, 2] - 1.0)))
    th = math.acos(c)
    v = (Rr[2, 1] - Rr[1, 2], Rr[0, 2] - Rr[2, 0], Rr[1, 0] - Rr[0, 1])  # 2 sin(th) k
    if th < 1e-6:   # acos loses th near c = 1 (1e-8 rad rounds to 0): th = atan2(sin th, cos th) there
        th = math.atan2(0.5 * math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]), c)
    if th == 0.0:
        return np.broadcast_to(R0, (len(s), 3, 3)).copy()
    if th > math.pi - 1e-6:   # near a half turn: axis from the symmetric part
        k = np.sqrt(np.maximum((np.diag(Rr) + 1.0) / 2.0, 0.0))
        i = int(np.argmax(k))
        k = Rr[:, i] + np.eye(3)[i]
        k /= np.linalg.norm(k)
    else:
        k = np.array(v) / (2.0 * math.sin(th))
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    a = s * th
    rel = np.eye(3) + np.sin(a)[:, None, None] * K + (1.0 - np.cos(a))[:, None, None] * (K @ K)
    return R0 @ rel


def detection_point_world(detection) -> np.ndarray:
    """World position (3,) [m] of a Detection in Frame.SPHERICAL, SENSOR, WORLD or WORLD_STATE,
    using the sensor's true pose carried by the detection: p + R local (eq. of the sensor frame),
    local = r (cos el cos az, cos el sin az, sin el) for a (range, azimuth, elevation) return."""

    f = detection.frame
    if f is Frame.WORLD or f is Frame.WORLD_STATE:
        return np.asarray(detection.value[:3], float).copy()
    if f is Frame.SPHERICAL:
        r, az, el = detection.value.tolist()
        ce = math.cos(el)
        local = np.array([r * ce * math.cos(az), r * ce * math.sin(az), r * math.sin(el)])
    elif f is Frame.SENSOR:
        local = np.asarray(detection.value, float)
    else:
        raise ValueError(f"detection_point_world frame = {f!r}: must be SPHERICAL, SENSOR, WORLD or WORLD_STATE "
                         "(BODY needs the body pose, IMAGE has no range)")
    R = detection.sensor_rotation
    if type(R) is np.ndarray and R.dtype == np.float64 and R.shape == (3, 3) and R.flags.c_contiguous:
        # ndarray.dot: the same BLAS product as ``@`` for a (3, 3) float64 matrix and a 3-vector (tested
        # byte for byte), without matmul's ufunc overhead (~1.5 us)
        return detection.sensor_position_m + R.dot(local)
    return detection.sensor_position_m + R @ local
