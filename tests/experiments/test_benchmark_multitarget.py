"""experiments.benchmark_multitarget: the generated scenario is the issue's (no timing assertions)."""

import numpy as np
import pytest

from experiments import benchmark_multitarget as bm


def test_targets_stay_in_view_cross_1_to_3_m_apart_and_turn_at_2_mps2():
    t = np.arange(int(bm.DURATION_S * 90)) / 90.0
    for seed in range(5):
        truth = bm.make_targets(np.random.default_rng(seed), t, 6)
        assert truth.shape == (len(t), 6, 3)
        for i in range(6):
            assert bm.in_view(truth[:, i], margin_m=0.0)
        for a, b in ((0, 1), (2, 3)):  # two crossing pairs from 6 targets: closest approach at mid-run
            d = np.linalg.norm(truth[:, a] - truth[:, b], axis=1)
            assert 1.0 <= d.min() <= 3.0 + 1e-9 and abs(t[np.argmin(d)] - 0.5 * bm.DURATION_S) < 0.05
        for i in (4, 5):  # two level turns: horizontal acceleration 2 m/s^2 (central differences)
            acc = (truth[2:, i] - 2 * truth[1:-1, i] + truth[:-2, i]) * 90.0**2
            np.testing.assert_allclose(np.linalg.norm(acc[:, :2], axis=1), bm.TURN_MPS2, rtol=1e-3)


def test_clutter_is_poisson_inside_the_field_of_view_and_runs_repeat_bit_for_bit():
    rng = np.random.default_rng(1)
    n = [len(bm.clutter(rng, 0.0, 5.0)) for _ in range(2000)]
    assert abs(np.mean(n) - 5.0) < 0.15 and abs(np.var(n) - 5.0) < 0.5
    v = np.array([d.value for d in bm.clutter(rng, 0.0, 500.0)])
    assert np.all((v[:, 0] <= bm.R_MAX) & (np.abs(v[:, 1]) <= bm.HALF_W) & (np.abs(v[:, 2]) <= bm.HALF_H))
    a = bm.run(3, 10.0, 1.0, "score")
    b = bm.run(3, 10.0, 1.0, "score")
    assert (a.gospa, a.false_ids, a.id_changes) == (b.gospa, b.false_ids, b.id_changes)
    assert np.isfinite(a.gospa) and a.gospa == pytest.approx(a.localisation + a.missed + a.false)  # p = 1


def test_stone_soup_reference_tracks_the_same_targets_on_the_same_detections():
    """The outside reference (experiments.stonesoup_reference) on the benchmark's detections: it finds the
    targets as the project's tracker does (GOSPA within 25 % of each other, no false track), and it
    reports a track only after its initiator's 3 points."""
    pytest.importorskip("stonesoup")
    from experiments.stonesoup_reference import StoneSoupGNN
    from sensors.tracking.scenario import radar_detection

    ours, ref = bm.run(2, 10.0, 0.0, "score"), bm.run(2, 10.0, 0.0, "stonesoup")
    assert ref.false_ids == 0 and ours.false_ids == 0
    assert abs(ref.gospa - ours.gospa) < 0.25 * ours.gospa
    assert ref.localisation < 1.0  # sigma_r 0.07 m, 1.2 mrad at <= 120 m: sub-metre positions
    tm = StoneSoupGNN(bm.SIGMAS)
    target = np.array([60.0, 5.0, 2.0])
    rng = np.random.default_rng(0)
    counts = []
    for k in range(4):
        tm.update([radar_detection(rng, 0.1 * k, target, bm.SENSOR, bm.ROT, bm.SIGMAS, "radar_nose", 0)])
        tm.predict(0.1 * k)
        counts.append(len(tm.tracks))
    assert counts == [0, 0, 1, 1]
    assert np.linalg.norm(tm.tracks[0].position_m - target) < 0.5 and tm.tracks[0].track_id == 1
