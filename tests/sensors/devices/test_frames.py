"""Frame conventions: spherical <-> Cartesian, mount rotations, pose transforms."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sensors.frames import (
    SensorPose,
    cartesian_to_spherical,
    compose,
    mount_rotation,
    quat_to_mat,
    rot_y,
    sensor_to_body,
    spherical_to_cartesian,
    transform_points,
    world_to_sensor,
)

angles = st.floats(-3.0, 3.0)


@settings(max_examples=50, deadline=None)
@given(r=st.floats(0.1, 500.0), az=st.floats(-3.1, 3.1), el=st.floats(-1.5, 1.5))
def test_spherical_round_trip(r, az, el):
    back = cartesian_to_spherical(spherical_to_cartesian([r, az, el]))
    assert np.allclose(back, [r, az, el], atol=1e-9)


def test_axis_conventions():
    # azimuth positive to the left (+y), elevation positive up (+z)
    assert np.allclose(spherical_to_cartesian([1.0, math.pi / 2, 0.0]), [0, 1, 0], atol=1e-15)
    assert np.allclose(spherical_to_cartesian([1.0, 0.0, math.pi / 2]), [0, 0, 1], atol=1e-15)
    # a sensor turned 90 deg left looks along body +y; raised 90 deg looks up
    assert np.allclose(mount_rotation(math.pi / 2, 0, 0)[:, 0], [0, 1, 0], atol=1e-15)
    assert np.allclose(mount_rotation(0, math.pi / 2, 0)[:, 0], [0, 0, 1], atol=1e-15)
    # positive roll about the boresight moves the left axis up (right side down)
    assert np.allclose(mount_rotation(0, 0, math.pi / 2)[:, 1], [0, 0, 1], atol=1e-15)
    # MuJoCo quaternion (w, x, y, z): 90 deg yaw about z
    assert np.allclose(quat_to_mat([math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)]) @ [1, 0, 0], [0, 1, 0])


@settings(max_examples=30, deadline=None)
@given(a=angles, b=st.floats(-1.5, 1.5), c=angles, x=st.floats(-50, 50))
def test_pose_chain_inverts(a, b, c, x):
    R_bs = mount_rotation(a, b, c)
    R_wb = mount_rotation(c, -b, a)
    p_wb, p_bs = np.array([x, 2.0, 30.0]), np.array([0.7, 0.0, -0.1])
    p_ws, R_ws = compose(p_wb, R_wb, p_bs, R_bs)
    pt_s = np.array([10.0, -2.0, 1.0])
    via_body = transform_points(sensor_to_body(pt_s, p_bs, R_bs), p_wb, R_wb)
    pose = SensorPose(p_ws, R_ws)
    assert np.allclose(pose.to_world(pt_s), via_body)
    assert np.allclose(world_to_sensor(via_body, p_ws, R_ws), pt_s)
    assert np.allclose(R_ws @ R_ws.T, np.eye(3))


@settings(max_examples=30, deadline=None)
@given(a=angles, b=st.floats(-1.5, 1.5), c=angles, d=st.floats(-3.1, 3.1))
def test_interpolate_rotations_is_slerp(a, b, c, d):
    from scipy.spatial.transform import Rotation, Slerp

    from sensors.frames import interpolate_rotations
    R0, R1 = mount_rotation(a, b, c), mount_rotation(a + d, b * 0.5, c - d)
    s = np.linspace(0.0, 1.0, 7)
    ref = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([R0, R1])))(s).as_matrix()
    got = interpolate_rotations(R0, R1, s)
    assert np.allclose(got, ref, atol=1e-9)
    assert np.allclose(got[0], R0, atol=1e-12) and np.allclose(got[-1], R1, atol=1e-9)


@pytest.mark.parametrize("angle_rad", [1e-9, 1e-8, 1e-7, 1e-5, 0.5])
def test_interpolate_rotations_keeps_tiny_relative_rotations(angle_rad):
    """Halfway between R0 and R0 Ry(theta) is R0 Ry(theta / 2), also where acos rounds theta to 0 (1e-8)."""
    from sensors.frames import interpolate_rotations
    R0 = mount_rotation(0.3, 0.2, 0.1)
    R1 = R0 @ rot_y(angle_rad)
    got = interpolate_rotations(R0, R1, [0.5])[0]
    assert np.allclose(got, R0 @ rot_y(0.5 * angle_rad), rtol=0.0, atol=1e-15)
