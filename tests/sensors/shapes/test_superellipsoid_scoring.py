"""Monte Carlo IoU / coverage / volume ratio, checked against closed forms."""

import math

import numpy as np
import pytest

from sensors.shapes.scoring import sample_interior, score_shapes
from uavsim.world.superellipsoid import Superellipsoid


def test_nested_spheres_have_closed_form_scores():
    big = Superellipsoid(2, 2, 2, 1, 1, 1, center_m=(5, 5, 5))
    small = Superellipsoid(1, 1, 1, 1, 1, 1, center_m=(5, 5, 5))
    sc = score_shapes(big, small, 20000, 0)
    assert sc.volume_ratio == pytest.approx(1 / 8)
    assert abs(sc.iou - 1 / 8) < 4 * sc.iou_se + 1e-3
    assert abs(sc.coverage - 1 / 8) < 4 * sc.coverage_se + 1e-3
    assert score_shapes(small, big, 20000, 0).coverage == pytest.approx(1.0, abs=1e-3)


def test_shifted_boxes_iou_matches_the_overlap_and_its_error_estimate():
    # near-boxes (exponent 40) shifted by half a width: IoU = 1/3 for exact boxes
    a = Superellipsoid(1, 1, 1, 40, 40, 40)
    b = Superellipsoid(1, 1, 1, 40, 40, 40, center_m=(1.0, 0, 0))
    ious = [score_shapes(a, b, 5000, seed).iou for seed in range(30)]
    se = score_shapes(a, b, 5000, 0).iou_se
    assert abs(np.mean(ious) - 1 / 3) < 0.02
    assert np.std(ious) == pytest.approx(se, rel=0.5)  # the stated standard error is right
    assert score_shapes(a, a, 5000, 1).iou == pytest.approx(1.0)


def test_interior_samples_are_uniform_and_inside():
    s = Superellipsoid(3, 1, 2, 2, 3, 1.5, center_m=(1, 2, 3), yaw_rad=0.5)
    pts = sample_interior(s, 20000, np.random.default_rng(0))
    assert np.all(s.contains(pts))
    loc = s.to_local(pts)
    assert np.allclose(loc.mean(axis=0), 0, atol=0.05)  # symmetric solid
    with pytest.raises(ValueError, match="score_shapes.n"):
        score_shapes(s, s, 10)
    assert math.isfinite(score_shapes(s, s, 1000).iou_se)
