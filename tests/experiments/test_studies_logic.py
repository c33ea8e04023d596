"""Study logic that needs no closed-loop flight: bisection, sensor sets, design mapping, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from experiments import thesis_tables as tt
from experiments.sensor_orientation import (
    FREE_BOUNDS,
    SensorSet,
    StudyConfig,
    free_sensors,
    one_laser,
    one_radar,
    pair,
    projection,
    scenarios,
    symmetric_sensors,
)
from experiments.turn_capability import bisect_bank_limits, head_on_config, point_mass_separation, turn_rate_deg_s
from uavsim.encounter.generators import collides_without_avoidance
from uavsim.encounter.scenario import scenario_from_dict


def test_bisection_finds_threshold_of_a_monotone_verdict():
    need = {8.0: 31.3, 12.0: 50.0, 15.0: 77.7}
    calls = []

    def succeeds(batch):
        calls.append(len(batch))
        return [b >= need[v] for v, b in batch]

    states = bisect_bank_limits(sorted(need), succeeds, 2.0, 79.0, 0.5)
    for s in states:
        assert s.status == "found"
        assert s.lo < need[s.speed_mps] <= s.hi and s.hi - s.lo <= 0.5
        assert s.result_deg == s.hi
    assert calls[0] == 6  # both endpoints of all speeds in one batch
    assert sum(calls) == sum(len(s.evaluations) for s in states)


def test_bisection_endpoint_cases():
    states = bisect_bank_limits([8.0, 15.0], lambda batch: [v < 10 for v, b in batch], 2.0, 79.0, 1.0)
    assert states[0].status == "below_range" and states[0].result_deg == 2.0
    assert states[1].status == "not_avoidable" and math.isnan(states[1].result_deg)
    with pytest.raises(ValueError, match="lo_deg"):
        bisect_bank_limits([8.0], lambda b: [True], 10.0, 5.0)
    with pytest.raises(ValueError, match="tol_deg"):
        bisect_bank_limits([8.0], lambda b: [True], 2.0, 79.0, 0.0)


def test_turn_rate_is_eq_7_1():
    for r in tt.TABLE_7_1:
        assert turn_rate_deg_s(r.speed_m_s, tt.roll_from_turn_rate_deg(r.speed_m_s, r.angular_velocity_deg_s)) == \
            pytest.approx(r.angular_velocity_deg_s)
    assert math.isnan(turn_rate_deg_s(8.0, math.nan))


def test_point_mass_reference_separates_more_with_more_bank():
    low = point_mass_separation(15.0, 5.0)
    high = point_mass_separation(15.0, 45.0)
    assert high["min_separation_m"] > low["min_separation_m"]
    assert low["max_bank_deg"] <= 5.0 + 1e-9


def test_head_on_config_is_a_valid_collision_course():
    cfg = head_on_config(12.0, 33.3, seed=4)
    s = scenario_from_dict(cfg, check_airframe=False)
    assert s.aircraft.airspeed_mps == 12.0 and s.aircraft.bank_max_deg == 33.3 and s.seed == 4
    (ob,) = s.obstacles
    assert ob.shape.radius_m == 2.0 and math.isclose(np.linalg.norm(ob.velocity_mps), 12.0)
    assert math.isclose(ob.position_m[1] - s.aircraft.start_position_m[1], 150.0)
    assert s.zones.safety_margin_m == 2.0  # R_s = 4 m about the 2 m sphere's centre
    assert collides_without_avoidance(cfg)


def test_sensor_sets_match_thesis_sections():
    r = pair(SensorSet.TWO_RADARS, 34.6)
    assert [(s["preset"], s["azimuth_deg"]) for s in r] == [("usharp_patch", 34.6), ("usharp_patch", -34.6)]
    lasers = pair(SensorSet.TWO_LASERS, 25.1)
    assert [(s["mount"], s["azimuth_deg"]) for s in lasers] == [("laser_left", 25.1), ("laser_right", -25.1)]
    mixed = pair(SensorSet.TWO_LASERS_ONE_RADAR, 69.2)
    assert [s["name"] for s in mixed] == ["radar_nose", "laser_left", "laser_right"]
    assert mixed[0]["azimuth_deg"] == 0.0
    assert one_radar()[0]["preset"] == "usharp_patch" and one_laser()[0]["preset"] == "lw20c"
    # angles flown rounded to 0.1 deg: the encounter cache key
    assert symmetric_sensors(SensorSet.TWO_LASERS, np.array([12.3456]))[0]["azimuth_deg"] == 12.3
    assert symmetric_sensors(SensorSet.TWO_LASERS, np.array([0.04]))[1]["azimuth_deg"] == 0.0  # no -0.0
    free = free_sensors(np.array([1.0, -2.0, 80.0, 5.0, -70.0, -5.0]))
    assert [(s["azimuth_deg"], s["elevation_deg"]) for s in free] == [(1.0, -2.0), (80.0, 5.0), (-70.0, -5.0)]
    assert len(FREE_BOUNDS) == 6


def test_study_scenarios_are_imminent_collisions_with_valid_sensors():
    cfg = StudyConfig(n_scenarios=3, duration_s=12.0, time_to_cpa_max_s=10.0, n_obstacles_max=3)
    sc = scenarios(cfg, seed=3)
    assert len(sc) == 3 and sc == scenarios(cfg, seed=3)
    for c in sc:
        assert collides_without_avoidance(c)
        c = dict(c, sensors=pair(SensorSet.TWO_LASERS_ONE_RADAR, 40.0))
        scenario_from_dict(c, check_airframe=True)  # every mount exists on the airframe


def test_projection_counts_distinct_designs():
    """The projection flies every GA design once (the closed loop's fitness does not repeat designs);
    the plateau figure counts the distinct 0.1-deg designs of the same GA on a plateau-shaped function."""
    p = projection(0.1, seed=0)
    assert p["full_designs_upper_bound"] == 590
    assert 50 < p["full_designs_plateau"] < 590
    assert p["projected_full_optimisation_s"] == pytest.approx(0.1 * 24.0 * 590 * 50 / 2)
    assert p["projected_full_optimisation_plateau_s"] == pytest.approx(0.1 * 24.0 * p["full_designs_plateau"] * 50 / 2)


@pytest.mark.parametrize("kw, field", [({"n_scenarios": 0}, "n_scenarios"), ({"population_size": 4}, "population_size"),
                                       ({"duration_s": 10.0}, "duration_s"), ({"workers": 0}, "workers")])
def test_study_config_validation(kw, field):
    with pytest.raises(ValueError, match=f"StudyConfig.{field}"):
        StudyConfig(**kw)


def test_bank_ceiling_is_the_stall_limit_the_flight_core_accepts():
    from experiments.turn_capability import bank_ceiling_deg
    from uavsim.flight.airframe import load_airframe
    from uavsim.flight.autopilot import flyable_airspeed_band

    af = load_airframe("aerosonde4")
    for v in (8.0, 10.0, 15.0):
        c = bank_ceiling_deg(v)
        assert flyable_airspeed_band(af, math.radians(c))[0] <= v
        if c < 79.0:
            assert flyable_airspeed_band(af, math.radians(c + 0.2))[0] > v
    assert bank_ceiling_deg(15.0) == 79.0


def test_bisection_per_speed_ceilings():
    states = bisect_bank_limits([8.0, 15.0], lambda batch: [b >= 40.0 for v, b in batch], 2.0, [64.5, 79.0], 0.5)
    assert [s.evaluations[0][0] for s in states] == [64.5, 79.0]
    assert all(s.status == "found" and 39.5 < s.result_deg <= 40.5 for s in states)
    with pytest.raises(ValueError, match="one per speed"):
        bisect_bank_limits([8.0, 15.0], lambda b: [True] * len(b), 2.0, [64.5], 0.5)
