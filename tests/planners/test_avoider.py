"""One contract test over every Avoider implementation, then the potential-field avoider's own behaviour."""

import math

import numpy as np
import pytest

from planners import (
    Avoider,
    AvoiderConfig,
    Command,
    GlobalPath,
    ObstacleSet,
    OwnState,
    PotentialFieldAvoider,
    StraightToGoalAvoider,
)
from planners.zones import G_MPS2

PATH = GlobalPath(np.array([[0.0, 300.0, 50.0], [200.0, 500.0, 60.0]]))
IMPLEMENTATIONS = [PotentialFieldAvoider, StraightToGoalAvoider]


def _obstacles(rng, n=6):
    pos = rng.uniform(-60, 60, (n, 3)) + np.array([0, 60.0, 50.0])
    vel = rng.uniform(-10, 10, (n, 3)) * np.array([1, 1, 0.2])
    return ObstacleSet(np.arange(n), pos, vel, np.full(n, 2.0), np.full(n, 4.0), np.full(n, 30.0), np.full(n, 120.0))


def _fly(avoider, steps=60, seed=0):
    """Kinematic replay: integrate the commanded turn and climb rates exactly (no aircraft model)."""
    rng = np.random.default_rng(seed)
    obstacles = _obstacles(rng)
    p, chi, v = np.array([0.0, 0.0, 50.0]), 0.0, 12.0
    out = []
    for _ in range(steps):
        vel = np.array([v * math.sin(chi), v * math.cos(chi), 0.0])
        cmd = avoider.step(OwnState(p, vel), obstacles)
        out.append(cmd)
        chi += cmd.turn_rate_radps * 0.05
        p = p + vel * 0.05 + np.array([0, 0, cmd.climb_rate_mps * 0.05])
        obstacles = ObstacleSet(obstacles.track_id, obstacles.position_m + obstacles.velocity_mps * 0.05,
                                obstacles.velocity_mps, obstacles.collision_radius_m, obstacles.safety_radius_m,
                                obstacles.action_radius_m, obstacles.detection_radius_m)
    return out


@pytest.fixture(params=IMPLEMENTATIONS, ids=lambda c: c.__name__)
def make(request):
    cls = request.param
    return lambda **kw: cls(PATH, AvoiderConfig(airspeed_mps=12.0, **kw))


def test_contract_protocol_and_command(make):
    av = make()
    assert isinstance(av, Avoider)
    cmds = _fly(av)
    bound = G_MPS2 * math.tan(math.radians(45.0)) / 12.0
    for c in cmds:
        assert isinstance(c, Command)
        assert c.airspeed_mps == 12.0
        assert c.turn_rate_radps is not None and abs(c.turn_rate_radps) <= bound * (1 + 1e-12)
        assert c.climb_rate_mps is not None and -4.0 <= c.climb_rate_mps <= 3.0


def test_contract_deterministic_after_reset(make):
    av = make()
    a = _fly(av)
    av.reset()
    b = _fly(av)
    assert a == b  # bit-identical
    assert _fly(make()) == a


def test_contract_empty_obstacles_fly_to_the_waypoint(make):
    av = make()
    cmd = av.step(OwnState([10.0, 0, 50.0], [0, 12.0, 0]), ObstacleSet.empty())
    assert cmd.turn_rate_radps < 0.0  # the path is to the west: turn left


def test_contract_bad_input(make):
    av = make()
    with pytest.raises(ValueError, match=r"\.own = "):
        av.step((0, 0, 0), ObstacleSet.empty())
    with pytest.raises(ValueError, match=r"\.obstacles = "):
        av.step(OwnState([0, 0, 0], [0, 1, 0]), [])
    with pytest.raises(ValueError, match="OwnState.velocity_mps .*finite"):
        OwnState([0, 0, 0], [0, math.nan, 0])
    with pytest.raises(ValueError, match="AvoiderConfig.airspeed_mps"):
        AvoiderConfig(airspeed_mps=-1.0)


def test_field_without_threats_flies_like_the_baseline():
    own = OwnState([5.0, 0, 48.0], [0, 12.0, 0.5])
    far = ObstacleSet(np.array([1]), np.array([[500.0, 0, 50]]), np.zeros((1, 3)), [2.0], [4.0], [30.0], [120.0])
    cfg = AvoiderConfig(airspeed_mps=12.0)
    assert PotentialFieldAvoider(PATH, cfg).step(own, far) == StraightToGoalAvoider(PATH, cfg).step(own, ObstacleSet.empty())


def test_obstacle_beyond_detection_radius_is_ignored():
    own = OwnState([0, 0, 50.0], [0, 12.0, 0])
    obs = ObstacleSet(np.array([1]), np.array([[0, 30.0, 50]]), np.array([[0, -10.0, 0]]), [2.0], [4.0], [30.0], [20.0])
    plan = PotentialFieldAvoider(PATH, AvoiderConfig(airspeed_mps=12.0)).plan(own, obs)
    assert plan.threats.size == 0 and plan.avoided


def test_threats_listed_by_t_cpa():
    own = OwnState([0, 0, 50.0], [0, 12.0, 0])
    pos = np.array([[0, 100.0, 50], [1, 40.0, 50], [0, 70.0, 51]])
    obs = ObstacleSet(np.array([3, 4, 5]), pos, np.tile([0, -10.0, 0], (3, 1)), [2.0] * 3, [4.0] * 3, [30.0] * 3, [120.0] * 3)
    plan = PotentialFieldAvoider(PATH, AvoiderConfig(airspeed_mps=12.0)).plan(own, obs)
    assert plan.threats.tolist() == [1, 2, 0]


def test_static_obstacle_on_the_waypoint_skips_it():
    path = GlobalPath(np.array([[0.0, 100.0, 50.0], [0.0, 300.0, 50.0]]))
    av = PotentialFieldAvoider(path, AvoiderConfig(airspeed_mps=12.0))
    obs = ObstacleSet(np.array([1]), np.array([[0.5, 100.0, 50]]), np.zeros((1, 3)), [2.0], [4.0], [30.0], [120.0],
                      static=[True])
    av.plan(OwnState([0, 0, 50.0], [0, 12.0, 0]), obs)
    assert av.tracker.skipped == [0] and av.tracker.index == 1




def test_engaged_obstacle_that_vanishes_leaves_no_repulsion():
    """A track being avoided disappears (deleted by the tracker) while nothing else is a threat:
    the step must fall back to pure attraction (regression: an empty candidate index raised IndexError)."""
    av = PotentialFieldAvoider(PATH, AvoiderConfig(airspeed_mps=12.0))
    own = OwnState(np.array([0.0, 0.0, 50.0]), np.array([0.0, 12.0, 0.0]))
    head_on = ObstacleSet(np.array([7]), np.array([[0.0, 25.0, 50.0]]), np.array([[0.0, -10.0, 0.0]]),
                          np.full(1, 2.0), np.full(1, 4.0), np.full(1, 30.0), np.full(1, 120.0))
    engaged = av.step(own, head_on)
    assert engaged.turn_rate_radps > 0.0  # head-on: turn right (rules of the air)
    # Another obstacle is known, but it is behind and diverging: no threat, no candidate at all.
    harmless = ObstacleSet(np.array([8]), np.array([[0.0, -80.0, 50.0]]), np.array([[0.0, -10.0, 0.0]]),
                           np.full(1, 2.0), np.full(1, 4.0), np.full(1, 30.0), np.full(1, 120.0))
    cleared = av.step(own, harmless)
    reference = PotentialFieldAvoider(PATH, AvoiderConfig(airspeed_mps=12.0)).step(own, harmless)
    assert cleared == reference
