"""TrackManager's array mode (sensors.tracking.track_rows, kernels.rows_*) against its object path.

Array mode must give the object path's tracks bit for bit: every field of every snapshot, after
every update and predict, over streams that exercise each branch (one detection, scans gated
compiled, scans whose assignment needs the solver, scans of more than 64 pairs, track starts,
joins, prunes), and it must leave for the object path, with the same results, where it does
not apply.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from sensors.detection import Detection, Frame
from sensors.tracking.manager import TrackManager
from sensors.tracking.scenario import radar_detection, world_detection
from sensors.tracking.score import TrackScore


def _same_tracks(a: list, b: list) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert (x.track_id, x.t_s, x.t_last_update_s, x.n_updates, x.age_s, x.coasting, x.confirmed) == \
               (y.track_id, y.t_s, y.t_last_update_s, y.n_updates, y.age_s, y.coasting, y.confirmed)
        np.testing.assert_array_equal(x.state, y.state)
        np.testing.assert_array_equal(x.covariance, y.covariance)


def _same(fast: TrackManager, ref: TrackManager) -> None:
    _same_tracks(fast.all_tracks, ref.all_tracks)
    _same_tracks(fast.tracks, ref.tracks)
    assert (fast.t_s, fast.n_tracks_created, fast.n_out_of_sequence) == \
           (ref.t_s, ref.n_tracks_created, ref.n_out_of_sequence)


def _stream(seed: int, n_targets: int, steps: int, scan_every: int, spacing_m: float, clutter: float,
            twins: float = 0.0):
    """Batches of SPHERICAL detections: radar scans of every target in view (and clutter) every
    ``scan_every`` steps, one laser return of a target in between; targets ``spacing_m`` apart
    across the line of sight (close ones compete in the gate), some leaving the field of view; with
    probability ``twins`` a scan holds a second return of its first target (it joins that target's
    new track when the first starts one)."""
    rng = np.random.default_rng(seed)
    p0 = np.column_stack([rng.uniform(60, 150, n_targets), spacing_m * (np.arange(n_targets) - n_targets / 2),
                          rng.uniform(-3, 3, n_targets)])
    v = np.column_stack([rng.uniform(-15, -3, n_targets), rng.uniform(-2, 2, n_targets), np.zeros(n_targets)])
    rot = Rotation.from_euler("z", 0.05).as_matrix()
    for k in range(steps):
        t = k / 90.0
        sensor = np.array([12.0 * t, 0.0, 0.0])
        pos = p0 + v * t
        seen = [i for i in range(n_targets) if (i + k // 40) % 5 != 0]   # a target out of view for a while
        if k % scan_every == 0:
            batch = [radar_detection(rng, t, pos[i], sensor, rot, (0.07, 0.003, 0.003), truth_id=i) for i in seen]
            if batch and rng.random() < twins:
                batch.append(radar_detection(rng, t, pos[seen[0]], sensor, rot, (0.07, 0.003, 0.003)))
            if rng.random() < clutter:
                batch.append(radar_detection(rng, t, sensor + rng.uniform([20, -40, -10], [150, 40, 10]), sensor,
                                             rot))
            rng.shuffle(batch)
        else:
            i = seen[k % len(seen)] if seen else 0
            batch = [radar_detection(rng, t, pos[i] + rng.uniform(-0.5, 0.5, 3), sensor, rot, (0.02, 1e-3, 1e-3),
                                     sensor_id="laser", truth_id=i)]
        yield t, batch


def _fly(stream, fast: TrackManager, ref: TrackManager, predict_every: int = 7) -> None:
    for k, (t, batch) in enumerate(stream):
        fast.update(batch)
        ref.update(batch)
        if k % predict_every == 0:
            fast.predict(t + 0.03)
            ref.predict(t + 0.03)
        _same(fast, ref)


@pytest.mark.parametrize("n_targets,scan_every,spacing_m,confirm,twins", [
    (3, 4, 12.0, 3, 0.0),    # scans of a few well-separated targets, compiled throughout
    (6, 3, 1.5, 3, 0.0),     # targets 1.5 m apart: competing pairs, the solver's assignment
    (20, 5, 4.0, 1, 0.0),    # 20 targets: scans of more than 64 pairs (gating.costs' stacked path)
    (2, 2, 15.0, 2, 1.0),    # every scan a twin return: joins of a new track within its scan
])
def test_array_mode_gives_the_object_paths_tracks_bit_for_bit(n_targets, scan_every, spacing_m, confirm, twins):
    fast, ref = TrackManager(confirm_updates=confirm), TrackManager(confirm_updates=confirm, arrays=False)
    _fly(_stream(3, n_targets, 240, scan_every, spacing_m, 0.3, twins), fast, ref)
    assert fast._rows is not None and ref._rows is None   # array mode all the way
    assert ref.n_tracks_created >= n_targets and len(ref.tracks) >= 1


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n_targets=st.integers(1, 8), scan_every=st.integers(1, 6),
       spacing_m=st.floats(0.5, 20.0), clutter=st.floats(0.0, 1.0), confirm=st.integers(1, 4),
       tentative=st.floats(0.05, 0.6), twins=st.floats(0.0, 1.0))
def test_array_mode_equals_the_object_path_on_random_streams(seed, n_targets, scan_every, spacing_m, clutter,
                                                             confirm, tentative, twins):
    kw = dict(confirm_updates=confirm, tentative_max_coast_s=tentative, max_coast_s=1.0)
    fast, ref = TrackManager(**kw), TrackManager(**kw, arrays=False)
    _fly(_stream(seed, n_targets, 120, scan_every, spacing_m, clutter, twins), fast, ref, predict_every=5)
    assert fast._rows is not None


def test_array_mode_leaves_for_the_object_path_where_it_does_not_apply():
    """A Cartesian (WORLD) detection, and later an out-of-sequence one: the same results as the
    object path before, at and after the switch."""
    rng = np.random.default_rng(11)
    fast, ref = TrackManager(), TrackManager(arrays=False)
    stream = list(_stream(5, 3, 90, 3, 10.0, 0.0))
    _fly(stream[:60], fast, ref)
    assert fast._rows is not None
    t = stream[59][0]
    for m in (fast, ref):
        m.update([world_detection(np.random.default_rng(1), t, np.array([90.0, 0.0, 0.0]))])
    assert fast._rows is None
    _same(fast, ref)
    late = [radar_detection(rng, t - 0.2, np.array([80.0, 5.0, 0.0]), np.zeros(3), np.eye(3))]
    _fly([(t, late)] + stream[60:], fast, ref)

    fast, ref = TrackManager(), TrackManager(arrays=False)
    _fly(stream[:40], fast, ref)
    t = stream[39][0]
    late = [radar_detection(rng, t - 0.5, np.array([100.0, 0.0, 0.0]), np.zeros(3), np.eye(3))]
    _fly([(t, late)], fast, ref)   # older than the rows: the object path judges it
    assert fast._rows is None


def test_array_mode_needs_count_confirmation_and_a_declared_factory():
    assert TrackManager()._rows is not None
    assert TrackManager(score=TrackScore())._rows is None
    assert TrackManager(filter_factory=lambda d: None)._rows is None
    assert TrackManager(arrays=False)._rows is None


@pytest.mark.parametrize("value,cov,match", [
    ((math.nan, 0.0, 0.0), np.diag([0.01, 1e-6, 1e-6]), "must be finite"),
    ((-1.0, 0.0, 0.0), np.diag([0.01, 1e-6, 1e-6]), "must be > 0 m"),
    ((50.0, 0.0, 0.0), np.array([[0.01, 0.0, 0.0], [0.0, -1e-6, 0.0], [0.0, 0.0, 1e-6]]), "not positive definite"),
])
@pytest.mark.parametrize("batch", [1, 3])
def test_a_bad_detection_raises_the_object_paths_error_in_array_mode(value, cov, match, batch):
    good = list(_stream(2, 3, 12, 3, 10.0, 0.0))
    bad = Detection.__new__(Detection)   # (a Detection that skipped its own checks, as a sensor's fast path builds)
    bad.__dict__.update(t_s=good[-1][0] + 0.01, sensor_id="radar", frame=Frame.SPHERICAL, value=np.array(value),
                        covariance=cov, sensor_position_m=np.zeros(3), sensor_rotation=np.eye(3),
                        range_rate_mps=None, truth_id=None)
    for tracked in (True, False):   # (without tracks, the object path judges it where it starts a track)
        errors, after = [], []
        for m in (TrackManager(), TrackManager(arrays=False)):
            if tracked:
                _fly(good, m, TrackManager(arrays=False))
            scan = [bad] + [radar_detection(np.random.default_rng(0), bad.t_s, np.array([70.0, y, 0.0]), np.zeros(3),
                                            np.eye(3)) for y in (0.0, 20.0)][:batch - 1]
            with pytest.raises(ValueError, match=match) as e:
                m.update(scan)
            errors.append(str(e.value))
            after.append(m)
        assert errors[0] == errors[1]
        _same(*after)   # the state each leaves behind


def test_the_closed_loops_tracker_stays_in_array_mode():
    """The standard encounter's tracker keeps its rows to the end (else its speed is lost unseen)."""
    from uavsim.encounter.closed_loop import build
    from uavsim.encounter.scenario import load_scenario
    from uavsim.paths import scenario_path

    _, runner, loop, _ = build(load_scenario(scenario_path("standard")), record=False)
    runner.run(20.0)
    assert loop.tracker._rows is not None and loop.tracker.n_tracks_created >= 1 and loop.tracker.tracks
