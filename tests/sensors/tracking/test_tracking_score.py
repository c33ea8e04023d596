"""Score (SPRT) confirmation: thresholds and increments against closed forms, clutter, close targets."""

import math

import numpy as np
import pytest

from sensors.detection import Detection, Frame
from sensors.tracking.manager import TrackManager
from sensors.tracking.scenario import radar_detection
from sensors.tracking.score import TrackScore

SIGMAS = (0.22 / 3, (0.22 / 3) / 60.0, (0.22 / 3) / 60.0)  # the uSharp Patch's (presets.py)
HALF_W, HALF_H = math.radians(25.0), math.radians(15.0)


def _clutter(rng, t, rate):
    n = int(rng.poisson(rate))
    val = np.column_stack([rng.uniform(0.5, 120.0, n), rng.uniform(-HALF_W, HALF_W, n), rng.uniform(-HALF_H, HALF_H, n)])
    return [Detection(t_s=t, sensor_id="radar", frame=Frame.SPHERICAL, value=v, covariance=np.diag(np.square(SIGMAS)))
            for v in val]


def test_thresholds_and_increments_closed_forms():
    sc = TrackScore(p_detection=0.9, false_alarms_per_scan=2.0, max_range_m=100.0, fov_h_deg=60.0, fov_v_deg=30.0,
                    p_false_track=1e-4, p_track_loss=1e-2)
    assert sc.confirm_threshold == pytest.approx(math.log(0.99 / 1e-4))
    assert sc.delete_threshold == pytest.approx(math.log(1e-2 / (1 - 1e-4)))
    # density per m^3 at r = 50 m, el = 0.2 rad: 2 / (100 * (pi/3) * (pi/6) * 50^2 * cos 0.2)
    beta = 2.0 / (100.0 * (math.pi / 3) * (math.pi / 6) * 2500.0 * math.cos(0.2))
    assert sc.log_density(50.0, 0.2) == pytest.approx(math.log(beta))
    # Blackman's increment: ln(P_D / ((2 pi)^(M/2) sqrt|S| beta)) - d^2 / 2, |S| = 0.01^3
    S_det = 1e-6
    want = math.log(0.9 / ((2 * math.pi) ** 1.5 * math.sqrt(S_det) * beta)) - 0.5 * 4.0
    assert sc.hit(4.0, math.log(S_det), 3, math.log(beta)) == pytest.approx(want)
    assert sc.miss(0.9999) == pytest.approx(math.log(1 - 0.9 * 0.9999))


@pytest.mark.parametrize("kw", [dict(p_detection=1.0), dict(false_alarms_per_scan=0.0), dict(p_false_track=0.0),
                                dict(fov_h_deg=400.0), dict(max_range_m=math.inf)])
def test_bad_settings_name_the_field(kw):
    with pytest.raises(ValueError, match=f"TrackScore.{next(iter(kw))} = "):
        TrackScore(**kw)
    with pytest.raises(ValueError, match="TrackManager.score"):
        TrackManager(score=0.5)


def test_tentative_track_deleted_after_the_closed_form_number_of_missed_scans():
    """L = 0 at the start, ln(1 - P_D P_G) = -2.3017 per missed scan of its radar, deletion at ln(0.01 / (1 - 1e-6))
    = -4.6052: ceil(4.6052 / 2.3017) = 3 scans. Scans of another sensor are not misses."""
    rng = np.random.default_rng(1)
    sc = TrackScore()
    n_scans = math.ceil(sc.delete_threshold / sc.miss(0.9999))
    assert n_scans == 3
    tm = TrackManager(score=sc)
    far = np.array([100.0, 30.0, 0.0])
    tm.update([radar_detection(rng, 0.0, np.array([60.0, 0.0, 0.0]), np.zeros(3), np.eye(3))])
    for k in range(1, n_scans + 1):
        assert len(tm.all_tracks) >= 1
        t = k / 90.0
        tm.update([radar_detection(rng, t, far, np.zeros(3), np.eye(3), sensor_id="other"),
                   radar_detection(rng, t, far + 5.0, np.zeros(3), np.eye(3))])
        ids = [tr.track_id for tr in tm.all_tracks]
        assert (1 in ids) == (k < n_scans)


def test_beam_sensors_confirm_by_count_and_other_radars_by_their_own_score_in_one_manager():
    """sensor_scores: a laser (None) confirms its track after exactly confirm_updates updates and its scans
    elsewhere are no misses; a second radar uses its own TrackScore; any other sensor the manager's."""
    rng = np.random.default_rng(1)
    wide = TrackScore(fov_h_deg=120.0)
    tm = TrackManager(score=TrackScore(), sensor_scores={"laser": None, "radar2": wide}, confirm_updates=3)
    assert tm._score_of("laser") is None and tm._score_of("radar2") is wide and tm._score_of("radar") is tm.score
    p, far = np.array([60.0, 0.0, 0.0]), np.array([100.0, 30.0, 0.0])
    confirmed = []
    for k in range(6):
        t = k / 388.0
        dets = [radar_detection(rng, t, p, np.zeros(3), np.eye(3), sensor_id="laser")] if k < 3 else \
            [radar_detection(rng, t, far, np.zeros(3), np.eye(3), sensor_id="laser")]
        tm.update(dets)
        first = [tr for tr in tm.all_tracks if tr.track_id == 1]
        assert first, f"the laser's track was deleted after scan {k}"  # scans elsewhere are no misses
        confirmed.append(first[0].confirmed)
    assert confirmed == [False, False, True, True, True, True]
    with pytest.raises(ValueError, match=r"TrackManager.sensor_scores\['laser'\] = 0.5: must be a TrackScore or None"):
        TrackManager(score=TrackScore(), sensor_scores={"laser": 0.5})
    with pytest.raises(ValueError, match="needs score set"):
        TrackManager(sensor_scores={"laser": None})


def _two_close_targets(seed, rate_hz, sep_m, clutter_rate, late_second=True):
    """Two targets sep_m apart across the line of sight at 60 m, flying together; the second unseen for 3 scans."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, int(rate_hz)]))
    tm = TrackManager(score=TrackScore(p_detection=0.9, false_alarms_per_scan=5.0))
    p0 = np.array([[60.0, -0.5 * sep_m, 0.0], [60.0, 0.5 * sep_m, 0.0]])
    v = np.array([-4.0, 0.0, 0.5])
    for k in range(int(1.0 * rate_hz)):
        t = k / rate_hz
        dets = [radar_detection(rng, t, p + v * t, np.zeros(3), np.eye(3), SIGMAS, "radar", i)
                for i, p in enumerate(p0) if rng.random() < 0.9 and (i == 0 or k >= 3 or not late_second)]
        tm.update(dets + _clutter(rng, t, clutter_rate))
        tm.predict(t)
    return tm, p0 + v * t


@pytest.mark.parametrize("rate_hz", [10.0, 90.0])
def test_two_targets_2_m_apart_across_the_line_of_sight_at_60_m_get_two_tracks(rate_hz):
    for seed in range(6):
        tm, truth = _two_close_targets(seed, rate_hz, 2.0, 1.0)
        tracks = tm.tracks
        assert len(tracks) == 2, (seed, len(tracks))
        for p in truth:
            assert min(np.linalg.norm(tr.position_m - p) for tr in tracks) < 0.3


def test_pure_clutter_at_90_hz_confirms_no_track():
    """5 false alarms per scan for 5 s at 90 Hz (2250 clutter points): no confirmed track, and few tentatives live."""
    rng = np.random.default_rng(5)
    tm = TrackManager(score=TrackScore(p_detection=0.9, false_alarms_per_scan=5.0))
    n_live = []
    for k in range(450):
        tm.update(_clutter(rng, k / 90.0, 5.0))
        assert tm.tracks == []
        n_live.append(len(tm.all_tracks))
    assert tm.n_tracks_created > 2000 and np.mean(n_live) < 20  # each dies in about 3 scans


def test_score_runs_are_bit_identical_and_out_of_order_detections_start_no_track():
    a, _ = _two_close_targets(3, 90.0, 2.0, 1.0)
    b, _ = _two_close_targets(3, 90.0, 2.0, 1.0)
    assert [tr.state.tobytes() for tr in a.tracks] == [tr.state.tobytes() for tr in b.tracks]
    tm, truth = _two_close_targets(4, 90.0, 2.0, 0.0)
    n = tm.n_tracks_created
    rng = np.random.default_rng(9)
    t_late = tm.t_s - 0.05  # a slower sensor's detection of target 0, delivered 50 ms late
    v = np.array([-4.0, 0.0, 0.5])
    tm.update([radar_detection(rng, t_late, truth[0] - 0.05 * v, np.zeros(3), np.eye(3), SIGMAS, "radar2")])
    assert tm.n_tracks_created == n and tm.n_out_of_sequence == 1 and len(tm.tracks) == 2


def test_score_of_a_spherical_ekf_track_uses_the_clutter_density_of_its_own_measurement_space():
    """The EKF gates in (r, az, el): its S is in m^2 rad^4, so beta_FA must be per m rad^2 (not per m^3)."""
    from sensors.tracking.ekf import SphericalEKF

    rng = np.random.default_rng(2)
    sc = TrackScore()
    tm = TrackManager(filter_factory=lambda d: SphericalEKF(), score=sc)
    p = np.array([60.0, 3.0, 1.0])
    d0 = radar_detection(rng, 0.0, p, np.zeros(3), np.eye(3), SIGMAS)
    d1 = radar_detection(rng, 0.1, p, np.zeros(3), np.eye(3), SIGMAS)
    tm.update([d0])
    f = tm._entries[0].filter
    ref = SphericalEKF()
    ref.initialise(d0)
    ref.predict(0.1)
    nu, S = ref.innovation(d1)
    want = sc.hit(float(nu @ np.linalg.solve(S, nu)), float(np.linalg.slogdet(S)[1]), 3, sc.log_spherical_density)
    tm.update([d1, radar_detection(rng, 0.1, p + 30.0, np.zeros(3), np.eye(3), SIGMAS)])  # two: the matrix path
    assert tm._entries[0].filter is f and tm._entries[0].score == pytest.approx(want, rel=1e-9)
