"""uavsim.encounter.generators: encounter geometry and the thesis 8.1 random encounters."""

import math

import numpy as np
import pytest

from uavsim.encounter.generators import (
    RandomEncounterParams,
    angled,
    collides_without_avoidance,
    head_on,
    nominal_positions,
    random_encounters,
    straight_line_separations,
    validate,
)

TEMPLATE = {
    "name": "t",
    "seed": 1,
    "duration_s": 30.0,
    "waypoints": [[0.0, 0.0, 100.0], [0.0, 1000.0, 100.0]],
    "aircraft": {"airspeed_mps": 15.0, "start_position_m": [0.0, 0.0, 100.0]},
}


def test_head_on_geometry_and_collision_course():
    d = head_on(TEMPLATE, range_m=250.0, obstacle_speed_mps=10.0)
    ob = d["obstacles"][0]
    assert ob["position_m"] == pytest.approx([0.0, 250.0, 100.0])
    assert ob["velocity_mps"] == pytest.approx([0.0, -10.0, 0.0])
    assert collides_without_avoidance(d)
    assert straight_line_separations(d)[0] == 0.0
    validate(d)
    # offset well outside the zones: no collision course
    assert not collides_without_avoidance(head_on(TEMPLATE, range_m=250.0, miss_m=30.0))


@pytest.mark.parametrize("theta", [30.0, 90.0, -60.0, 150.0])
def test_angled_meets_the_nominal_position_at_t_c(theta):
    t_c = 12.0
    d = angled(TEMPLATE, theta, time_to_collision_s=t_c, obstacle_speed_mps=8.0)
    ob = d["obstacles"][0]
    at_tc = np.asarray(ob["position_m"]) + t_c * np.asarray(ob["velocity_mps"])
    assert at_tc == pytest.approx(nominal_positions(TEMPLATE, np.array([t_c]))[0])
    # comes from the right (east, +x, for a northbound aircraft) when theta > 0
    rel = np.asarray(ob["position_m"]) - at_tc
    assert math.degrees(math.atan2(rel[0], rel[1])) == pytest.approx(theta)
    assert np.linalg.norm(ob["velocity_mps"]) == pytest.approx(8.0)
    assert collides_without_avoidance(d)


def test_random_encounters_are_collision_courses_and_reproducible():
    params = RandomEncounterParams(n_obstacles_min=1, n_obstacles_max=5)
    a = random_encounters(TEMPLATE, 4, seed=11, params=params)
    b = random_encounters(TEMPLATE, 4, seed=11, params=params)
    c = random_encounters(TEMPLATE, 4, seed=12, params=params)
    assert a == b and a != c
    for d in a:
        assert 1 <= len(d["obstacles"]) <= 5
        assert collides_without_avoidance(d)
        validate(d)
    speeds = [np.linalg.norm(o["velocity_mps"]) for d in a for o in d["obstacles"]]
    assert max(speeds) <= 15.0 and len(set(np.round(speeds, 6))) > 1
    with pytest.raises(ValueError, match="n_obstacles_min"):
        RandomEncounterParams(n_obstacles_min=3, n_obstacles_max=2)
