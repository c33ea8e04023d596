"""Attitude conversions between MuJoCo quaternions and aviation angles.

MuJoCo's quaternion (w, x, y, z) rotates body FLU axes (x forward, y left,
z up) into the world ENU frame (x east, y north, z up).  Aviation angles
(README "Conventions"): roll positive right wing down, pitch positive nose
up, heading clockwise from north; they are the ZYX Euler angles of the
NED <- FRD rotation  R_nf = T R_wb B,  T = [[0,1,0],[1,0,0],[0,0,-1]]
(ENU <-> NED), B = diag(1, -1, -1) (FLU <-> FRD), which gives
pitch = asin(R_wb[2,0]), roll = atan2(R_wb[2,1], R_wb[2,2]),
heading = atan2(R_wb[0,0], R_wb[1,0]).
"""

from __future__ import annotations

import math

import numpy as np


def wrap_pi(angle: float) -> float:
    """Wrap an angle to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def quat_to_rotmat(w: float, x: float, y: float, z: float) -> tuple[float, ...]:
    """Row-major 3x3 rotation (world <- body) of a unit quaternion, as a 9-tuple."""
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return (1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy),
            2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx),
            2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy))


def quats_to_matrices(quat_wxyz) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from quaternions (..., 4) ordered w, x, y, z, normalised first (so
    MuJoCo's float round-off does not leak a scale into the transform); ``quat_to_rotmat`` vectorised."""
    q = np.asarray(quat_wxyz, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - w * z)
    r[..., 0, 2] = 2 * (x * z + w * y)
    r[..., 1, 0] = 2 * (x * y + w * z)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - w * x)
    r[..., 2, 0] = 2 * (x * z - w * y)
    r[..., 2, 1] = 2 * (y * z + w * x)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def aviation_from_rotmat(R: tuple[float, ...]) -> tuple[float, float, float]:
    """(roll, pitch, heading) [rad] from a row-major world <- body (FLU) rotation."""
    s = R[6]
    pitch = math.asin(s if -1.0 < s < 1.0 else (1.0 if s > 0 else -1.0))
    roll = math.atan2(R[7], R[8])
    heading = math.atan2(R[0], R[3])
    return roll, pitch, heading


def aviation_from_quat(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """(roll, pitch, heading) [rad] of a MuJoCo body quaternion."""
    return aviation_from_rotmat(quat_to_rotmat(w, x, y, z))


def quat_from_aviation(roll: float, pitch: float, heading: float) -> tuple[float, float, float, float]:
    """MuJoCo quaternion (w, x, y, z) of an FLU body with the given aviation angles [rad].

    The body is first turned about world z by (pi/2 - heading) (x axis from
    east to the heading), then pitched nose up about its y (left) axis by
    ``pitch``, then rolled about its x axis by ``roll`` (a positive rotation
    about FLU x raises the left wing, i.e. right wing down).
    """
    def qmul(a, b):
        aw, ax, ay, az = a
        bw, bx, by, bz = b
        return (aw * bw - ax * bx - ay * by - az * bz,
                aw * bx + ax * bw + ay * bz - az * by,
                aw * by - ax * bz + ay * bw + az * bx,
                aw * bz + ax * by - ay * bx + az * bw)

    yaw = 0.5 * (math.pi / 2 - heading)
    qz = (math.cos(yaw), 0.0, 0.0, math.sin(yaw))
    # nose up = negative rotation about FLU y (left): x -> +z needs -pitch about +y
    qy = (math.cos(-0.5 * pitch), 0.0, math.sin(-0.5 * pitch), 0.0)
    # right wing down = positive rotation about FLU x: y(left) -> +z
    qx = (math.cos(0.5 * roll), math.sin(0.5 * roll), 0.0, 0.0)
    return qmul(qmul(qz, qy), qx)


def course_from_velocity(vx_east: float, vy_north: float) -> float:
    """Ground course clockwise from north [rad] of a world velocity."""
    return math.atan2(vx_east, vy_north)


def euler_rates(roll: float, pitch: float, p: float, q: float, r: float) -> tuple[float, float, float]:
    """(roll rate, pitch rate, heading rate) of the aviation angles from FRD body rates [rad/s]."""
    sr, cr = math.sin(roll), math.cos(roll)
    tp, cp = math.tan(pitch), math.cos(pitch)
    return (p + (q * sr + r * cr) * tp, q * cr - r * sr, (q * sr + r * cr) / cp)
