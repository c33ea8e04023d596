"""Safety zones (thesis 6.3.1) and the obstacle types: derivations and validation."""

import math

import numpy as np
import pytest

from planners import (
    ObstacleKind,
    ObstacleSet,
    ObstacleState,
    SafetyZones,
    ZonePolicy,
    action_radius,
    collision_radius,
    safety_radius,
    turn_radius,
)
from planners.zones import G_MPS2


def test_collision_radius_adds_own_size():
    assert collision_radius(1.5, 0.5) == 2.0


def test_safety_radius_depends_on_approach_speed():
    # head-on at 8 + 10 m/s with 0.15 s reaction: margin 2.7 m; a static obstacle at 8 m/s: the 2 m floor
    assert safety_radius(2.0, 18.0, 0.15, 2.0) == pytest.approx(4.7)
    assert safety_radius(2.0, 8.0, 0.15, 2.0) == pytest.approx(4.0)


def test_zone_policy_uses_3d_relative_speed():
    pol = ZonePolicy(own_radius_m=1.0, reaction_time_s=0.2, min_margin_m=0.0)
    head_on = pol.zones(1.0, [0, 8, 0], [0, -10, 0])
    overtaking = pol.zones(1.0, [0, 8, 0], [0, 5, 0])
    climbing_at = pol.zones(1.0, [0, 8, 0], [0, 8, -6])  # vertical closing counts in 3-D
    assert head_on.safety_radius_m == pytest.approx(2.0 + 18 * 0.2)
    assert overtaking.safety_radius_m == pytest.approx(2.0 + 3 * 0.2)
    assert climbing_at.safety_radius_m == pytest.approx(2.0 + 6 * 0.2)
    assert head_on.detection_radius_m == 120.0


def test_action_radius_closed_form():
    v, phi, p = 15.0, math.radians(45.0), math.radians(90.0)
    r = v * v / (G_MPS2 * math.tan(phi))
    assert turn_radius(v, phi) == pytest.approx(r)
    # lateral offset after turning for t_turn is exactly R_s
    ra = action_radius(4.0, v, phi, p)
    t_turn = (ra - 4.0) / v - phi / p
    assert r * (1.0 - math.cos(v * t_turn / r)) == pytest.approx(4.0)
    assert action_radius(4.0, v, phi, p, lead_factor=2.0) - 4.0 == pytest.approx(2.0 * (ra - 4.0))
    # faster needs more room; a tighter bank limit too
    assert action_radius(4.0, 8.0, phi, p) < ra < action_radius(4.0, v, math.radians(30.0), p)


@pytest.mark.parametrize("kwargs, field", [
    (dict(collision_radius_m=-1.0, safety_radius_m=4.0, action_radius_m=10.0, detection_radius_m=100.0), "collision_radius_m"),
    (dict(collision_radius_m=2.0, safety_radius_m=1.0, action_radius_m=10.0, detection_radius_m=100.0), "safety_radius_m"),
    (dict(collision_radius_m=2.0, safety_radius_m=4.0, action_radius_m=4.0, detection_radius_m=100.0), "action_radius_m"),
    (dict(collision_radius_m=2.0, safety_radius_m=4.0, action_radius_m=10.0, detection_radius_m=0.0), "detection_radius_m"),
    (dict(collision_radius_m=math.nan, safety_radius_m=4.0, action_radius_m=10.0, detection_radius_m=100.0), "collision_radius_m"),
])
def test_safety_zones_validation(kwargs, field):
    with pytest.raises(ValueError, match=f"SafetyZones.{field} = "):
        SafetyZones(**kwargs)


def test_detection_inside_action_zone_allowed():
    zones = SafetyZones(2.0, 4.0, 30.0, 10.0)  # a 10 m sensor (thesis 7.4): R_d < R_a is legal
    assert (zones.action_radius_m, zones.detection_radius_m) == (30.0, 10.0)


def test_zone_policy_validation():
    with pytest.raises(ValueError, match="ZonePolicy.lead_factor"):
        ZonePolicy(lead_factor=0.5)
    with pytest.raises(ValueError, match="ZonePolicy.bank_max_deg"):
        ZonePolicy(bank_max_deg=95.0)


ZONES = SafetyZones(2.0, 4.0, 30.0, 120.0)


def test_obstacle_state_validation():
    ObstacleState(1, [0, 0, 0], [0, 1, 0], ZONES)
    with pytest.raises(ValueError, match="ObstacleState.position_m .*finite"):
        ObstacleState(1, [0, math.nan, 0], [0, 1, 0], ZONES)
    with pytest.raises(ValueError, match="ObstacleState.velocity_mps .*finite"):
        ObstacleState(1, [0, 0, 0], [math.inf, 1, 0], ZONES)
    with pytest.raises(ValueError, match="ObstacleState.velocity_mps .*STATIC"):
        ObstacleState(1, [0, 0, 0], [0, 1, 0], ZONES, ObstacleKind.STATIC)
    with pytest.raises(ValueError, match="ObstacleState.zones"):
        ObstacleState(1, [0, 0, 0], [0, 1, 0], 4.0)


def test_obstacle_set_from_states_and_validation():
    states = [ObstacleState(7, [0, 10, 0], [0, -1, 0], ZONES),
              ObstacleState(9, [5, 10, 0], [0, 0, 0], ZONES, ObstacleKind.STATIC)]
    s = ObstacleSet.from_states(states)
    assert len(s) == 2 and s.track_id.tolist() == [7, 9] and s.static.tolist() == [False, True]
    assert len(ObstacleSet.from_states([])) == 0
    base = dict(track_id=np.array([1]), position_m=np.zeros((1, 3)), velocity_mps=np.zeros((1, 3)),
                collision_radius_m=[2.0], safety_radius_m=[4.0], action_radius_m=[20.0], detection_radius_m=[100.0])
    ObstacleSet(**base)
    for field, value, msg in [("position_m", np.array([[0, math.nan, 0]]), "position_m .*finite"),
                              ("safety_radius_m", [1.0], "safety_radius_m .*collision_radius_m"),
                              ("collision_radius_m", [-1.0], "collision_radius_m .*>= 0"),
                              ("action_radius_m", [3.0], "action_radius_m .*safety_radius_m"),
                              ("track_id", np.array([1, 1]), "track_id")]:
        with pytest.raises(ValueError, match=f"ObstacleSet.{msg}"):
            ObstacleSet(**{**base, field: value})
