"""Rules of the air (thesis 6.3.3) in 3-D: a table of encounter geometries -> manoeuvre."""

import math

import numpy as np
import pytest

from planners import (
    EncounterType,
    FlightPhase,
    Manoeuvre,
    choose_manoeuvre,
    classify_encounter,
    manoeuvre_for,
    static_side,
)

R, L, LEVEL_OFF, DESCEND = Manoeuvre.TURN_RIGHT, Manoeuvre.TURN_LEFT, Manoeuvre.LEVEL_OFF, Manoeuvre.DESCEND_STEEPER
NORTH = (0.0, 10.0, 0.0)
GOAL = (0.0, 500.0, 0.0)

# (name, own velocity, obstacle position, obstacle velocity, static, expected encounter, expected manoeuvre)
TABLE = [
    ("head-on", NORTH, (0, 100, 0), (0, -10, 0), False, EncounterType.HEAD_ON, R),
    ("head-on slightly left, reciprocal", NORTH, (-3, 100, 0), (0, -10, 0), False, EncounterType.HEAD_ON, R),
    ("head-on above", NORTH, (0, 100, 20), (0, -10, 0), False, EncounterType.HEAD_ON, R),
    ("head-on descending intruder", NORTH, (0, 100, 20), (0, -9, -3), False, EncounterType.HEAD_ON, R),
    ("from the right, crossing", NORTH, (60, 60, 0), (-10, 0, 0), False, EncounterType.FROM_RIGHT, R),
    ("from the right, 30 deg off reciprocal", NORTH, (50, 150, 0), (-5, -8.66, 0), False, EncounterType.FROM_RIGHT, R),
    ("from the left, crossing", NORTH, (-60, 60, 0), (10, 0, 0), False, EncounterType.FROM_LEFT, L),
    ("from the left, 30 deg off reciprocal", NORTH, (-50, 150, 0), (5, -8.66, 0), False, EncounterType.FROM_LEFT, L),
    ("dead ahead, moving right to left", NORTH, (0, 100, 0), (-10, 0, 0), False, EncounterType.FROM_RIGHT, R),
    ("dead ahead, moving left to right", NORTH, (0, 100, 0), (10, 0, 0), False, EncounterType.FROM_LEFT, L),
    ("overtaking a slower one", NORTH, (0, 50, 0), (0, 5, 0), False, EncounterType.OVERTAKING, R),
    ("overtaken from behind right", NORTH, (20, -50, 0), (0, 20, 0), False, EncounterType.FROM_RIGHT, R),
    ("overtaken from behind left", NORTH, (-20, -50, 0), (0, 20, 0), False, EncounterType.FROM_LEFT, L),
    ("flying east, intruder from the south", (10, 0, 0), (60, -60, 0), (0, 10, 0), False, EncounterType.FROM_RIGHT, R),
    ("flying west, intruder from the south", (-10, 0, 0), (-60, -60, 0), (0, 10, 0), False, EncounterType.FROM_LEFT, L),
    ("climbing, head-on", (0, 10, 2), (0, 100, 10), (0, -10, 0), False, EncounterType.HEAD_ON, LEVEL_OFF),
    ("climbing, from the left", (0, 10, 2), (-60, 60, 10), (10, 0, 0), False, EncounterType.FROM_LEFT, LEVEL_OFF),
    ("descending, head-on", (0, 10, -2), (0, 100, -10), (0, -10, 0), False, EncounterType.HEAD_ON, DESCEND),
    ("descending, from the right", (0, 10, -2), (60, 60, -10), (-10, 0, 0), False, EncounterType.FROM_RIGHT, DESCEND),
    ("static, left of the line to the goal", NORTH, (-2, 100, 0), (0, 0, 0), True, EncounterType.STATIC, R),
    ("static, right of the line to the goal", NORTH, (2, 100, 0), (0, 0, 0), True, EncounterType.STATIC, L),
    ("static, on the line to the goal", NORTH, (0, 100, 0), (0, 0, 0), True, EncounterType.STATIC, R),
    ("static while climbing: side rule", (0, 10, 2), (2, 100, 0), (0, 0, 0), True, EncounterType.STATIC, L),
]


@pytest.mark.parametrize("name, v_own, p_obs, v_obs, static, encounter, manoeuvre", TABLE, ids=[r[0] for r in TABLE])
def test_encounter_table(name, v_own, p_obs, v_obs, static, encounter, manoeuvre):
    p_own = np.zeros(3)
    assert classify_encounter(p_own, v_own, p_obs, v_obs, static) is encounter
    assert manoeuvre_for(p_own, v_own, p_obs, v_obs, GOAL, static) is manoeuvre


def test_phase_rules_override_encounter():
    for enc in (EncounterType.HEAD_ON, EncounterType.FROM_LEFT, EncounterType.FROM_RIGHT):
        assert choose_manoeuvre(enc, FlightPhase.CLIMBING) is LEVEL_OFF
        assert choose_manoeuvre(enc, FlightPhase.DESCENDING) is DESCEND
    with pytest.raises(ValueError, match="static_manoeuvre"):
        choose_manoeuvre(EncounterType.STATIC, FlightPhase.LEVEL)
    with pytest.raises(ValueError, match="choose_manoeuvre.phase"):
        choose_manoeuvre(EncounterType.HEAD_ON, "level")


def _path_round(p, g, c, r, counter_clockwise: bool) -> float:
    """Length of the tangent-arc-tangent path from p to g round the circle (c, r), an independent check."""
    dp, dg = p - c, g - c
    lp, lg = math.hypot(*dp), math.hypot(*dg)
    ap, ag = math.acos(r / lp), math.acos(r / lg)
    phip, phig = math.atan2(dp[1], dp[0]), math.atan2(dg[1], dg[0])
    if counter_clockwise:  # obstacle on the traveller's left: starts as a right turn
        arc = (phig - ag - (phip + ap)) % (2 * math.pi)
    else:
        arc = (phip - ap - (phig + ag)) % (2 * math.pi)
    return math.sqrt(lp * lp - r * r) + math.sqrt(lg * lg - r * r) + r * arc


def test_static_side_is_the_shorter_path():
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(400):
        p, g = rng.uniform(-100, 100, 2), rng.uniform(-100, 100, 2)
        s = rng.uniform(0.1, 0.9)
        r = rng.uniform(1.0, 20.0)
        normal = np.array([-(g - p)[1], (g - p)[0]]) / np.linalg.norm(g - p)
        c = p + s * (g - p) + normal * rng.uniform(-0.9, 0.9) * r  # the line p-g cuts the circle
        if np.linalg.norm(p - c) <= r * 1.01 or np.linalg.norm(g - c) <= r * 1.01:
            continue
        right = _path_round(p, g, c, r, True)
        left = _path_round(p, g, c, r, False)
        if abs(right - left) < 1e-9:
            continue
        expect = R if right < left else L
        assert static_side([*p, 0], [*c, 0], [*g, 0]) is expect
        checked += 1
    assert checked > 300
