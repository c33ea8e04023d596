"""Euclidean clustering of returns and nearest-centroid association over scans."""

import math

import numpy as np
import pytest

from sensors.detection import Detection, Frame
from sensors.shapes.clustering import ClusterAssociator, detections_to_points, euclidean_clusters


def _blob(center, n, rng, spread=0.5):
    return np.asarray(center, float) + rng.normal(0, spread, (n, 3))


def test_two_separated_blobs_give_two_clusters_and_chains_link():
    rng = np.random.default_rng(0)
    pts = np.vstack([_blob((0, 0, 0), 50, rng, 0.3), _blob((20, 0, 0), 30, rng, 0.3), [[100.0, 0, 0]]])
    cl = euclidean_clusters(pts, 1.5)
    sizes = [len(c) for c in cl]
    assert sizes == [50, 30, 1]
    assert [int(c[0]) for c in cl] == [0, 50, 80]  # ordered by first index
    assert len(euclidean_clusters(pts, 1.5, min_points=2)) == 2
    # single linkage: a chain of points 1 m apart is one cluster at 1.1 m, none at 0.9 m
    chain = np.column_stack([np.arange(10.0), np.zeros(10), np.zeros(10)])
    assert len(euclidean_clusters(chain, 1.1)) == 1
    assert len(euclidean_clusters(chain, 0.9)) == 10
    assert euclidean_clusters(np.zeros((0, 3)), 1.0) == []


def test_clustering_rejects_bad_input():
    with pytest.raises(ValueError, match="distance_threshold_m"):
        euclidean_clusters(np.zeros((3, 3)), 0.0)
    with pytest.raises(ValueError, match="points"):
        euclidean_clusters(np.zeros((3, 2)), 1.0)
    with pytest.raises(ValueError, match="gate_m"):
        ClusterAssociator(gate_m=-1)


def test_association_follows_moving_obstacles_and_starts_new_ones():
    rng = np.random.default_rng(1)
    assoc = ClusterAssociator(distance_threshold_m=2.0, gate_m=6.0, min_points=3, max_missed_scans=1)
    v = np.array([10.0, 0.0, 0.0])  # 10 m/s east
    ids_a, ids_b = [], []
    for k in range(6):
        t = 0.5 * k
        a = _blob(np.array([0.0, 0, 50]) + v * t, 40, rng)
        b = _blob(np.array([0.0, 40, 50]) - v * t, 40, rng)
        pts = np.vstack([a, b])
        out = dict((oid, idx) for oid, idx in assoc.update(t, pts, np.zeros(3)))
        # which id got the first 40 points
        for oid, idx in out.items():
            (ids_a if idx[0] == 0 else ids_b).append(oid)
    assert len(set(ids_a)) == 1 and len(set(ids_b)) == 1 and ids_a[0] != ids_b[0]
    ob = assoc.obstacles[ids_a[0]]
    assert np.allclose(ob.velocity_mps, v, atol=1.5)
    assert ob.scans == 6 and len(np.vstack(ob.points_m)) == 240
    # a far new cluster starts a new obstacle; the old ones are dropped after missing 2 scans
    for k in range(3):
        out = assoc.update(3.0 + k, _blob((500, 500, 50), 20, rng), np.zeros(3))
    assert len(out) == 1 and out[0][0] not in (ids_a[0], ids_b[0])
    assert set(assoc.obstacles) == {out[0][0]}


def test_detections_to_points_converts_sensor_and_spherical_frames():
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # sensor x points north
    pos = np.array([1.0, 2.0, 3.0])
    dets = [
        Detection(0.0, "lidar", Frame.SPHERICAL, [10.0, 0.0, 0.0], np.eye(3), pos, rot),
        Detection(0.0, "lidar", Frame.SPHERICAL, [10.0, math.pi / 2, 0.0], np.eye(3), pos, rot),
        Detection(0.0, "rf", Frame.SENSOR, [0.0, 0.0, 5.0], np.eye(3), pos, rot),
        Detection(0.0, "radar", Frame.WORLD, [7.0, 8.0, 9.0], np.eye(3), pos, rot),
    ]
    pts, org = detections_to_points(dets)
    assert np.allclose(pts, [[1, 12, 3], [-9, 2, 3], [1, 2, 8], [7, 8, 9]])
    assert np.allclose(org, pos)
    with pytest.raises(ValueError, match="frame"):
        detections_to_points([Detection(0.0, "cam", Frame.IMAGE, [0.0, 0.0], np.eye(2))])
