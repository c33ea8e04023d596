"""The thesis's lidar reconstruction (4.2.1): symmetric completion, smallest box, dimension filter."""

import math

import numpy as np
import pytest

from sensors.shapes.reconstruction import (
    LidarReconstructor,
    fit_circle,
    min_area_rectangle,
    reconstruct_box,
    symmetric_completion,
)
from sensors.tracking.dimension_filter import dimension_gain


def _l_shape(yaw, half_l, half_w, center, n=40):
    """Returns on the two faces of a horizontal box visible from a sensor far along -x, -y (corner first)."""
    c, s = math.cos(yaw), math.sin(yaw)
    ax, ay = np.array([c, s]), np.array([-s, c])
    corner = np.asarray(center) - half_l * ax - half_w * ay
    f1 = corner + np.linspace(0, 2 * half_l, n)[:, None] * ax
    f2 = corner + np.linspace(0, 2 * half_w, n)[:, None] * ay
    xy = np.vstack([f1, f2])
    pts = []
    for z in np.linspace(-1.0, 1.0, 5):
        pts.append(np.column_stack([xy, np.full(len(xy), 10.0 + z)]))
    return np.vstack(pts)


def test_min_area_rectangle_recovers_a_rotated_rectangle():
    rng = np.random.default_rng(0)
    yaw = 0.3
    loc = rng.uniform([-4, -1.5], [4, 1.5], (500, 2))
    rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    xy = loc @ rot.T + [10, 20]
    mid, ang, hl, hw = min_area_rectangle(xy)
    assert np.allclose(mid, [10, 20], atol=0.1)
    assert (hl, hw) == pytest.approx((4, 1.5), abs=0.1) or (hw, hl) == pytest.approx((4, 1.5), abs=0.1)
    assert math.isclose(math.cos(4 * (ang - yaw)), 1.0, abs_tol=1e-3)


def test_symmetric_completion_of_an_l_shape_gives_the_full_box():
    pts = _l_shape(0.0, 3.0, 1.0, center=(50.0, 50.0))
    origin = np.array([0.0, 0.0, 10.0])  # sees the faces y = 49 and x = 47
    completed, m = symmetric_completion(pts, origin)
    assert np.allclose(m, [50, 50], atol=1e-9)  # midpoint of the two far ends
    box = reconstruct_box(pts, origin)
    assert np.allclose(box.center_m, [50, 50, 10], atol=1e-6)
    assert sorted(box.half_sizes_m[:2]) == pytest.approx([1.0, 3.0], abs=1e-6)
    assert box.half_sizes_m[2] == pytest.approx(1.0)
    # the centroid of the returns (what the thesis rejects) is far from the centre
    assert np.linalg.norm(pts[:, :2].mean(axis=0) - [50, 50]) > 0.9


def test_dimension_filter_follows_eqs_4_12_to_4_14_and_one_face_keeps_the_depth():
    gain = dimension_gain(0.99, 20)
    rec = LidarReconstructor(gain=gain)
    origin = np.array([0.0, 0.0, 10.0])
    rec.update(_l_shape(0.0, 3.0, 1.0, (50.0, 50.0)), origin)
    d0 = rec.last_box.half_sizes_m.copy()
    shape = rec.update(_l_shape(0.0, 4.0, 1.0, (50.0, 50.0)), origin)  # length measured 4 now
    i_l = int(np.argmax(d0[:2]))
    assert rec.last_box.half_sizes_m[i_l] == pytest.approx(3.0 + gain * (4.0 - 3.0), abs=1e-6)
    assert shape.p == shape.q == shape.r == 20.0
    # one face only (frontal, thin): the filtered depth is not replaced by the thin measurement
    face = np.column_stack([np.full(50, 53.0 + 1.0), np.linspace(47, 53, 50), np.full(50, 10.0)])
    rec2 = LidarReconstructor(gain=gain)
    rec2.update(_l_shape(0.0, 3.0, 1.0, (50.0, 50.0)), origin)
    before = rec2.last_box.half_sizes_m.copy()
    rec2.update(face, np.array([200.0, 50.0, 10.0]))
    after = rec2.last_box.half_sizes_m
    assert np.max(after[:2]) >= 0.5 * np.max(before[:2])  # not collapsed to the noise thickness


def test_reconstruction_rejects_an_empty_cloud():
    with pytest.raises(ValueError, match="non-empty"):
        reconstruct_box(np.zeros((0, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="one_face_ratio"):
        LidarReconstructor(one_face_ratio=1.5)


def test_circle_fit_recovers_an_arc_and_refuses_what_is_no_circle():
    t = np.linspace(0, 5, 200)
    c, r = fit_circle(np.column_stack([3 + 7 * np.cos(t), -2 + 7 * np.sin(t)]))
    assert c == pytest.approx([3, -2]) and r == pytest.approx(7)
    # a noisy quarter arc (a turn's window): within the noise over the arc's sagitta
    rng = np.random.default_rng(0)
    t = np.linspace(0, math.pi / 2, 400)
    c, r = fit_circle(np.column_stack([50 * np.cos(t), 50 * np.sin(t)]) + rng.normal(0, 0.05, (400, 2)))
    assert r == pytest.approx(50, abs=0.05) and c == pytest.approx([0, 0], abs=0.1)
    assert fit_circle(np.array([[0.0, 0.0], [1.0, 1.0]])) is None                 # two points
    assert fit_circle(np.column_stack([np.arange(5.0), 2 * np.arange(5.0)])) is None   # collinear
