"""Acceptance: the thesis's head-on and angled cases flown by the bank-limited point-mass model.

Thesis ch. 7.4: obstacle R_c = 2 m, R_s = 4 m at 10 m/s head-on, radar
50 deg / 120 m (modelled as "known once inside 120 m and within +-25 deg of
the nose", exact state after that), aircraft at 8 and 15 m/s; ch. 7.5: the
theta = 30 deg angled course. Here the aircraft can only turn by banking:
45 deg bank limit, 90 deg/s roll-rate limit, planner at 20-50 Hz.
"""

import numpy as np
import pytest

from experiments.benchmark_planner import EncounterSpec, count_sign_changes, fly_encounter

R_S = 4.0
R_C = 2.0


def _check(res):
    assert 118.7 <= res.detected_at_range_m <= 120.0  # within one planner step (25 m/s closing, 20 Hz)
    assert res.min_separation_m >= R_S
    assert res.turn_sign_changes <= 2
    assert count_sign_changes(res.turn_rates_radps, 0.0) <= 2  # even counting every tiny command
    assert res.max_bank_deg <= 45.0 + 1e-9
    assert res.final_cross_track_m < 1.0  # back on the global path once the threat cleared


@pytest.mark.parametrize("rate_hz", [20.0, 50.0])
@pytest.mark.parametrize("speed", [8.0, 15.0])
def test_head_on(speed, rate_hz):
    res = fly_encounter(EncounterSpec(own_speed_mps=speed, planner_rate_hz=rate_hz, duration_s=25.0))
    _check(res)
    assert res.turn_sign_changes >= 1  # it did manoeuvre and came back
    # the first manoeuvre is a right turn (rules of the air, head-on)
    first = res.turn_rates_radps[np.abs(res.turn_rates_radps) > 1e-3][0]
    assert first > 0.0


@pytest.mark.parametrize("angle_deg", [30.0, -30.0])
@pytest.mark.parametrize("speed", [8.0, 15.0])
def test_angled(speed, angle_deg):
    res = fly_encounter(EncounterSpec(own_speed_mps=speed, angle_deg=angle_deg, duration_s=25.0))
    _check(res)
    first = res.turn_rates_radps[np.abs(res.turn_rates_radps) > 1e-3][0]
    assert np.sign(first) == np.sign(angle_deg)  # from the right: right; from the left: left


@pytest.mark.parametrize("offset_m", [0.0, 2.0, -2.0])
def test_static_obstacle_on_the_path(offset_m):
    res = fly_encounter(EncounterSpec(own_speed_mps=12.0, obstacle_speed_mps=0.0, static=True,
                                      lateral_offset_m=offset_m, duration_s=30.0))
    assert res.min_separation_m >= R_S
    assert res.turn_sign_changes <= 2
    first = res.turn_rates_radps[np.abs(res.turn_rates_radps) > 1e-3][0]
    if offset_m != 0.0:
        assert np.sign(first) == -np.sign(offset_m)  # round the side with the shorter path


def test_baseline_collides_so_the_case_is_a_real_threat():
    res = fly_encounter(EncounterSpec(own_speed_mps=15.0, baseline=True, duration_s=15.0))
    assert res.min_separation_m < R_C


def test_count_sign_changes():
    assert count_sign_changes(np.array([0.0, 1.0, 0.001, -1.0, -2.0, 0.0, 3.0]), 0.01) == 2
    assert count_sign_changes(np.array([0.005, -0.005, 0.005]), 0.01) == 0


@pytest.mark.parametrize("speed", [8.0, 15.0])
def test_head_on_while_climbing_levels_off(speed):
    res = fly_encounter(EncounterSpec(own_speed_mps=speed, own_climb_deg=8.0, duration_s=25.0))
    _check(res)
    path_climb = speed * np.sin(np.radians(8.0))
    assert res.climb_rates_mps[0] == pytest.approx(path_climb, rel=0.05)
    assert np.any(res.climb_rates_mps == 0.0)  # levelled off while the intruder was engaged
    assert res.climb_rates_mps.min() >= -1e-9  # ... and did not descend


@pytest.mark.parametrize("speed", [8.0, 15.0])
def test_head_on_while_descending_descends_more_steeply(speed):
    res = fly_encounter(EncounterSpec(own_speed_mps=speed, own_climb_deg=-8.0, duration_s=25.0))
    _check(res)
    path_sink = -speed * np.sin(np.radians(8.0))
    assert res.climb_rates_mps[0] == pytest.approx(path_sink, rel=0.05)
    assert res.climb_rates_mps.min() < path_sink - 0.5


@pytest.mark.parametrize("speed, dt2, dt3", [(8.0, 4.0, 2.0), (15.0, 6.0, 3.0), (12.0, 1.0, 0.5)])
def test_three_obstacles_summed_in_t_cpa_order(speed, dt2, dt3):
    """Head-on at T, a second head-on at T + dt2, a crossing one from the right at T + dt3: all on collision courses."""
    t_main = 180.0 / (speed + 10.0)

    def start_for(t_meet, u):
        return tuple(np.array([0.0, speed * t_meet, 50.0]) - np.asarray(u) * t_meet)

    u2, u3 = (0.0, -10.0, 0.0), (-8.0, 0.0, 0.0)
    extra = ((start_for(t_main + dt2, u2), u2), (start_for(t_main + dt3, u3), u3))
    spec = EncounterSpec(own_speed_mps=speed, extra_obstacles=extra, duration_s=35.0)
    assert fly_encounter(EncounterSpec(**{**spec.__dict__, "baseline": True})).min_separation_m < R_C
    res = fly_encounter(spec)
    assert res.min_separation_m >= R_S
    assert res.turn_sign_changes <= 2 * 3
    assert res.final_cross_track_m < 1.0


@pytest.mark.slow
def test_random_encounters_inside_the_radar_envelope():
    """40 seeded encounters (speeds 8-15 / 5-15 m/s, +-45 deg, offsets < R_s, level or +-6 deg): all resolved."""
    rng = np.random.default_rng(2024)
    for _ in range(40):
        spec = EncounterSpec(own_speed_mps=float(rng.uniform(8, 15)), obstacle_speed_mps=float(rng.uniform(5, 15)),
                             angle_deg=float(rng.uniform(-45, 45)), lateral_offset_m=float(rng.uniform(-3, 3)),
                             own_climb_deg=float(rng.choice([0.0, 0.0, 6.0, -6.0])), duration_s=30.0)
        res = fly_encounter(spec)
        assert res.min_separation_m >= R_S, spec
        assert res.turn_sign_changes <= 2, spec
        assert res.final_cross_track_m < 1.0, spec
