"""Perception modes (uavsim.encounter.perception): the same planner and flight, only its knowledge changes."""

from pathlib import Path

import numpy as np
import pytest

from uavsim.encounter.closed_loop import run_encounter
from uavsim.encounter.scenario import ScenarioError, load_scenario, scenario_from_dict, scenario_to_dict

SCEN = Path(__file__).resolve().parents[2] / "uavsim" / "scenarios"


def _head_on(mode: str, **perception) -> dict:
    d = scenario_to_dict(load_scenario(SCEN / "head_on.toml"))
    d["perception"] = {"mode": mode, **perception}
    return d


def test_oracle_gives_the_planner_the_true_obstacles_and_it_avoids():
    s = scenario_from_dict(_head_on("oracle"))
    r = run_encounter(s)
    assert not r.metrics.collision and r.metrics.max_path_deviation_m > 5.0
    rows = np.array([row[:9] for row in r.tracks], dtype=float)
    assert len(rows) and set(rows[:, 1].astype(int)) == {0}   # the scenario's obstacle 0, never a new id
    # each row is the truth at its time: position on the obstacle's straight line, its true bounding radius
    ob = s.obstacles[0]
    truth = np.asarray(ob.position_m) + np.outer(rows[:, 0], ob.velocity_mps)
    np.testing.assert_allclose(rows[:, 2:5], truth, atol=1e-9)
    assert np.allclose(rows[:, 8], ob.shape.radius_m)


def test_oracle_range_limits_what_the_planner_is_given():
    """Given from the first planning step at which its surface is within range_m = 40 m: closing at 25 m/s
    and planning at 20 Hz, that is between 40 - 1.25 m and 40 m away."""
    r = run_encounter(scenario_from_dict(_head_on("oracle", range_m=40.0)))
    first = np.array(r.tracks[0][:9], dtype=float)
    tr = r.trajectory
    own = np.array([np.interp(first[0], tr["t_s"], tr[k]) for k in ("x_m", "y_m", "z_m")])
    surface = np.linalg.norm(first[2:5] - own) - first[8]
    assert 40.0 - 1.25 - 0.05 <= surface <= 40.0 + 0.05


def test_oracle_detected_waits_for_a_sensor_detection():
    d = _head_on("oracle_detected")
    r = run_encounter(scenario_from_dict(d))
    first_row_t = min(row[0] for row in r.tracks)
    first_detection_t = min(x.t_s for x in r.detections if x.truth_id == 0)
    assert first_detection_t <= first_row_t <= first_detection_t + 0.05 + 1e-9   # the next planning step (20 Hz)
    assert not r.metrics.collision
    blind = dict(d, sensors=[])
    rb = run_encounter(scenario_from_dict(blind))
    assert rb.tracks == [] and rb.metrics.collision   # never detected: never given, flies straight into it


def test_perception_mode_is_checked():
    with pytest.raises(ScenarioError, match=r"perception\.mode = 'psychic'"):
        scenario_from_dict(_head_on("psychic"))
    with pytest.raises(ScenarioError, match=r"perception\.range_m = 0\.0: must be > 0"):
        scenario_from_dict(_head_on("oracle", range_m=0.0))


def test_default_perception_adds_nothing_to_the_config_hash():
    """A key added to the format at its default leaves the seeds of existing scenarios alone."""
    from uavsim.encounter.scenario import config_hash

    d = scenario_to_dict(load_scenario(SCEN / "head_on.toml"))
    assert d["perception"] == {"mode": "sensors", "range_m": 120.0}
    bare = {k: v for k, v in d.items() if k != "perception"}
    assert config_hash(d) == config_hash(bare)
    assert config_hash(_head_on("oracle")) != config_hash(bare)


@pytest.mark.parametrize("kind", ["predictive", "velocity_obstacle"])
def test_every_planner_kind_flies_the_head_on_clear_with_sensors_and_with_the_oracle(kind):
    """The scenario's [planner] kind picks the avoider (components.avoider_for), with the autopilot's limits."""
    for mode in ("sensors", "oracle"):
        d = _head_on(mode)
        d["planner"]["kind"] = kind
        m = run_encounter(scenario_from_dict(d), record=False).metrics
        assert not m.collision and m.max_path_deviation_m > 2.0, (kind, mode, m)


def test_predictive_planner_keys_are_bounded_and_new_keys_leave_the_seeds_alone():
    from uavsim.encounter.scenario import config_hash

    d = scenario_to_dict(load_scenario(SCEN / "head_on.toml"))
    assert d["planner"]["horizon_s"] == 12.0 and d["planner"]["window_s"] == 3.0
    bare = {**d, "planner": {k: v for k, v in d["planner"].items()
                             if k not in ("horizon_s", "sigma_k", "engage_margin_s", "clearance_target_m",
                                          "window_s", "time_horizon_s")}}
    assert config_hash(d) == config_hash(bare)
    d["planner"]["horizon_s"] = 90.0
    with pytest.raises(ScenarioError, match=r"planner\.horizon_s = 90\.0: must be <= 60"):
        scenario_from_dict(d)


def test_moving_set_is_the_set_of_checked_states():
    """ObstacleSet.from_moving (the planning hook's rows of floats) holds what from_states of the
    ObstacleStates holds; rows it cannot vouch for go through the states' checks."""
    from planners.obstacle import ObstacleKind, ObstacleSet, ObstacleState
    from planners.zones import ZonePolicy

    rng = np.random.default_rng(4)
    pol = ZonePolicy()
    ids = [3, 7, 11]
    P = rng.normal(size=(3, 3)) * 50
    W = rng.normal(size=(3, 3)) * 5
    Z = [pol.zones(1.0 + i, np.array([0.0, 20.0, 0.0]), W[i]) for i in range(3)]
    fast = ObstacleSet.from_moving(ids, P.tolist(), W.tolist(), Z)
    ref = ObstacleSet.from_states([ObstacleState(i, p, w, z, ObstacleKind.MOVING) for i, p, w, z in zip(ids, P, W, Z)])
    assert fast.lists() == ref.lists()
    for name in ("track_id", "position_m", "velocity_mps", "collision_radius_m", "safety_radius_m",
                 "action_radius_m", "detection_radius_m", "static"):
        assert np.array_equal(getattr(fast, name), getattr(ref, name)), name
    assert fast.covariance is None and len(ObstacleSet.from_moving([], [], [], [])) == 0
    bad = P.tolist()
    bad[1][2] = float("nan")
    with pytest.raises(ValueError, match="position_m"):
        ObstacleSet.from_moving(ids, bad, W.tolist(), Z)
    with pytest.raises(ValueError, match="unique"):
        ObstacleSet.from_moving([3, 3, 11], P.tolist(), W.tolist(), Z)


def test_moving_set_floats_equal_the_array_arithmetic_byte_for_byte():
    """The planning hook's float rows (centre + v dt, ZonePolicy.zones_xyz) == the arrays of
    track_obstacles' checked path (_centre_radius, ZonePolicy.zones), with and without a fit;
    zones_xyz falls back to zones' checks (a non-finite velocity raises as there)."""
    from types import SimpleNamespace

    from planners.zones import ZonePolicy
    from sensors.tracking.track import Track
    from uavsim.encounter.perception import _centre_radius, track_obstacles

    rng = np.random.default_rng(9)
    pol = ZonePolicy()
    for k in range(200):
        tracks = [Track(i, rng.normal(size=6) * np.array([80, 80, 30, 15, 15, 3]), np.eye(6), float(rng.uniform(0, 5)),
                        0.0, 3, 1.0, False) for i in range(4)]
        fits = {1: SimpleNamespace(center_m=rng.normal(size=3) * 40, t_ref_s=float(rng.uniform(0, 5)),
                                   bounding_radius_m=float(rng.uniform(0.1, 9.0)))}
        t_s, v_own = float(rng.uniform(5, 9)), rng.normal(size=3) * 20 * (k % 7 != 0)
        rows: list = []
        fast = track_obstacles(tracks, fits, 2.5, pol, t_s, v_own, rows)
        lists = fast.lists()
        for n, tr in enumerate(tracks):
            centre, radius, fitted = _centre_radius(tr, fits, 2.5, t_s)
            z = pol.zones(radius, v_own, tr.velocity_mps)
            assert lists[1][n] == centre.tolist() and lists[2][n] == tr.velocity_mps.tolist()
            assert (lists[3][n], lists[4][n], lists[5][n], lists[6][n]) == (
                z.collision_radius_m, z.safety_radius_m, z.action_radius_m, z.detection_radius_m)
            assert rows[n][9] is fitted and rows[n][8] == radius
        a, b = v_own.tolist(), tracks[0].velocity_mps.tolist()
        assert pol.zones_xyz(1.5, *a, *b) == pol.zones(1.5, v_own, tracks[0].velocity_mps)
    with pytest.raises(ValueError, match="finite"):
        pol.zones_xyz(1.0, 0.0, 20.0, 0.0, float("nan"), 0.0, 0.0)
    with pytest.raises(ValueError, match="bounding_radius_m"):
        pol.zones_xyz(-1.0, 0.0, 20.0, 0.0, 1.0, 0.0, 0.0)


def test_tracks_sharing_one_ray_fit_are_one_obstacle_moving_with_the_fits_velocity():
    """Three fragment tracks of one ball share its ray fit (made with track 7's velocity); the planner gets one
    obstacle: track 7's id, the fit's centre moved with the fit's velocity, both array paths alike. A track with
    its own fit (no velocity) and one without keep their own velocities (the points path). Before, each fragment
    was an obstacle moving with its own velocity, tens of m/s off: phantoms crossing the path."""
    from types import SimpleNamespace

    from planners.zones import ZonePolicy
    from sensors.tracking.track import Track
    from uavsim.encounter.perception import track_obstacles

    def track(i, v):
        return Track(i, np.array([0.0, 100.0, 50.0, *v]), np.eye(6), 1.0, 0.0, 3, 1.0, False)

    tracks = [track(3, (30.0, -40.0, 5.0)), track(7, (0.0, -10.0, 0.0)), track(9, (-25.0, 20.0, 0.0)),
              track(11, (1.0, 2.0, 0.0)), track(12, (0.0, 5.0, 0.0))]
    shared = SimpleNamespace(center_m=np.array([1.0, 99.0, 50.0]), t_ref_s=1.0, bounding_radius_m=4.0,
                             velocity_mps=np.array([0.0, -10.0, 0.0]), track_id=7)
    own_fit = SimpleNamespace(center_m=np.array([50.0, 0.0, 50.0]), t_ref_s=1.0, bounding_radius_m=3.0)
    fits = {3: shared, 7: shared, 9: shared, 11: own_fit}
    pol, t_s = ZonePolicy(), 1.5
    for cov in (False, True):
        rows: list = []
        ids, P, W = track_obstacles(tracks, fits, 2.0, pol, t_s, np.array([0.0, 15.0, 0.0]), rows,
                                    with_covariance=cov).lists()[:3]
        assert list(ids) == [7, 11, 12] and len(rows) == 3
        assert list(P[0]) == [1.0, 94.0, 50.0] and list(W[0]) == [0.0, -10.0, 0.0]
        assert list(W[1]) == [1.0, 2.0, 0.0] and list(P[1]) == [50.5, 1.0, 50.0]
        assert list(W[2]) == [0.0, 5.0, 0.0]
    # the fit's own track gone: the first track sharing it stands for the obstacle
    ids = track_obstacles([tracks[0], tracks[2]], fits, 2.0, pol, t_s, np.array([0.0, 15.0, 0.0])).lists()[0]
    assert list(ids) == [3]
