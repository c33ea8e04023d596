"""The tracker's many-obstacle fast paths give bit for bit what the general paths give.

- ``gnn_associate`` with one measurement dimension (``kernels.separate_pairs``: the conflict-free case
  without the solver) against the same call with a dimension array (always the Jonker-Volgenant solver
  on the augmented matrix, ``scipy.optimize.linear_sum_assignment``);
- ``gating.radar_costs`` (one compiled call per radar scan) against ``gating.costs``;
- ``kalman.batch_predict`` stacked (from ``_STACK_FROM`` tracks) against track by track.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

from sensors.detection import Detection, Frame
from sensors.tracking import kalman, kernels
from sensors.tracking.association import augmented_cost, chi2_threshold, gnn_associate
from sensors.tracking.converted import Conversion, ConvertedMeasurementFilter
from sensors.tracking.gating import costs, radar_costs


def _solver_pairs(d2, gate):
    """The assignment straight from the solver (no fast path at all)."""
    allowed = np.isfinite(d2) & (d2 <= gate)
    if not allowed.any():
        return []
    rows, cols = linear_sum_assignment(augmented_cost(d2, np.full(d2.shape, gate), allowed))
    return [(int(i), int(j)) for i, j in zip(rows, cols) if i < d2.shape[0] and j < d2.shape[1]]


@settings(max_examples=300, deadline=None)
@given(n_t=st.integers(1, 6), n_d=st.integers(1, 6), seed=st.integers(0, 2**32 - 1),
       spread=st.floats(0.5, 60.0), gated=st.floats(0.0, 1.0))
def test_gnn_fast_path_equals_the_solver(n_t, n_d, seed, spread, gated):
    """Random points of tracks and detections (near ones pair, far ones do not): the same pairs,
    the same leftovers, whether the conflict-free kernel or the solver answers."""
    rng = np.random.default_rng(seed)
    tracks = rng.uniform(0, spread, size=(n_t, 2))
    dets = rng.uniform(0, spread, size=(n_d, 2))
    d2 = ((tracks[:, None, :] - dets[None, :, :]) ** 2).sum(axis=2)
    d2[rng.random(d2.shape) < 0.1 * gated] = np.inf   # some pairs a filter cannot use
    g = chi2_threshold(0.9999, 3)
    fast = gnn_associate(d2, 3)
    full = gnn_associate(d2, np.full(d2.shape, 3))
    assert fast == full
    assert sorted(fast.pairs) == sorted(_solver_pairs(d2, g)) or n_d == 1   # n_d = 1: cheapest track
    # every detection and track accounted for once
    assert sorted([j for _, j in fast.pairs] + fast.unassigned_detections) == list(range(n_d))
    assert sorted([i for i, _ in fast.pairs] + fast.unassigned_tracks) == list(range(n_t))


def test_separate_pairs_cases():
    g = 3.0
    status, r, c = kernels.separate_pairs(np.array([[1.0, 9.0, np.inf], [9.0, 9.0, 2.0]]), g)
    assert status == 1 and r.tolist() == [0, 1] and c.tolist() == [0, 2]
    assert kernels.separate_pairs(np.array([[1.0, 2.0]]), g)[0] == 2   # one track, two candidates
    assert kernels.separate_pairs(np.array([[1.0], [2.0]]), g)[0] == 2   # two tracks, one detection
    assert kernels.separate_pairs(np.array([[3.0]]), g)[0] == 2   # on the gate: left to the solver
    assert kernels.separate_pairs(np.array([[9.0, np.nan]]), g)[0] == 0
    assert kernels.separate_pairs(np.array([[-np.inf]]), g)[0] == 0   # not finite: never allowed


class _Entry:
    def __init__(self, f):
        self.filter = f


def _radar_scan(rng, n_t, n_d):
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    pos = rng.normal(size=3) * 20
    dets = []
    for _ in range(n_d):
        v = np.array([rng.uniform(20, 300), rng.uniform(-0.5, 0.5), rng.uniform(-0.2, 0.2)])
        sig = np.array([0.1, rng.uniform(1e-3, 2e-2), rng.uniform(1e-3, 2e-2)])
        dets.append(Detection(1.0, "radar", Frame.SPHERICAL, v, np.diag(sig ** 2), sensor_position_m=pos,
                              sensor_rotation=rot))
    entries = []
    for k in range(n_t):
        f = ConvertedMeasurementFilter(Conversion.LOS_EKF, 1.0, 20.0)
        f.initialise(dets[k % n_d])
        f.x = f.x + np.concatenate([rng.normal(size=3) * 5, rng.normal(size=3)])
        entries.append(_Entry(f))
    return entries, dets


@pytest.mark.parametrize("seed", range(20))
def test_radar_costs_bit_for_bit_the_general_costs(seed):
    rng = np.random.default_rng(seed)
    n_t, n_d = int(rng.integers(1, 8)), int(rng.integers(1, 8))
    entries, dets = _radar_scan(rng, n_t, n_d)
    d2, R, sig = radar_costs(entries, dets)
    d2_ref, dim, R_ref = costs(entries, [], dets)
    assert np.array_equal(d2, d2_ref) and np.array_equal(R, R_ref) and (dim == 3).all()
    want = np.sqrt(np.array([np.diag(d.covariance) for d in dets]))
    assert np.array_equal(sig, want)


def test_radar_costs_leaves_what_it_cannot_judge_to_the_general_path():
    rng = np.random.default_rng(3)
    entries, dets = _radar_scan(rng, 2, 2)
    bad = Detection(1.0, "radar", Frame.SPHERICAL, np.array([-5.0, 0.0, 0.0]), np.eye(3) * 1e-4)
    assert radar_costs(entries, dets + [bad]) is None   # negative range: costs' check names it
    with pytest.raises(ValueError, match="range"):
        costs(entries, [], dets + [bad])
    world = Detection(1.0, "gps", Frame.WORLD, np.zeros(3), np.eye(3))
    assert radar_costs(entries, dets + [world]) is None
    assert radar_costs(entries, dets * 9) is None   # more than 16 detections: costs stacks them


class _F:
    def __init__(self, rng, t):
        a = rng.normal(size=(6, 6))
        self.x, self.P, self.t_s, self.q_psd = rng.normal(size=6), a @ a.T + np.eye(6), t, float(rng.uniform(0.1, 3))


@pytest.mark.parametrize("n", [kalman._STACK_FROM, kalman._STACK_FROM + 5])
def test_batch_predict_stacked_equals_one_by_one(n):
    rng = np.random.default_rng(n)
    times = rng.uniform(0.0, 1.0, size=n)
    times[0] = 1.5   # one track already at the target time: left as it is
    a = [_F(np.random.default_rng(i), t) for i, t in enumerate(times)]
    b = [_F(np.random.default_rng(i), t) for i, t in enumerate(times)]
    kalman.batch_predict(a, 1.5)
    for f in b:
        kalman.batch_predict([f], 1.5)   # one track: the single-track kernel
    for fa, fb in zip(a, b):
        assert np.array_equal(fa.x, fb.x) and np.array_equal(fa.P, fb.P) and fa.t_s == fb.t_s == 1.5
    with pytest.raises(ValueError):
        kalman.batch_predict(a, 1.0)   # backwards: refused as track by track
