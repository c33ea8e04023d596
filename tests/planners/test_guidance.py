"""Guidance (desired velocity -> Command) and the point-mass model that flies Commands."""

import math

import numpy as np
import pytest

from planners import Command, GuidanceConfig, PointMass, PointMassConfig, velocity_to_command
from planners.zones import G_MPS2


def test_turn_direction_convention():
    north = [0, 10.0, 0]
    assert velocity_to_command([1, 10.0, 0], north, 10.0).turn_rate_radps > 0  # a bit east: right
    assert velocity_to_command([-1, 10.0, 0], north, 10.0).turn_rate_radps < 0
    small = velocity_to_command([10 * math.sin(0.1), 10 * math.cos(0.1), 0], north, 10.0)
    assert small.turn_rate_radps == pytest.approx(0.1)  # K = 1/s times the course error
    assert velocity_to_command([0, 10.0, 0], north, 10.0).turn_rate_radps == 0.0


@pytest.mark.parametrize("speed", [5.0, 8.0, 15.0, 25.0])
@pytest.mark.parametrize("bank_deg", [20.0, 45.0, 60.0])
def test_turn_rate_bounded_by_bank_limit(speed, bank_deg):
    cfg = GuidanceConfig(bank_max_deg=bank_deg, course_gain_per_s=10.0)
    cmd = velocity_to_command([speed, 0, 0], [0, speed, 0], speed, cfg)  # 90 deg to the right
    bound = G_MPS2 * math.tan(math.radians(bank_deg)) / speed
    assert cmd.turn_rate_radps == pytest.approx(bound)
    assert velocity_to_command([-speed, -0.01, 0], [0, speed, 0], speed, cfg).turn_rate_radps == pytest.approx(-bound)


def test_climb_limits_and_command_fields():
    cfg = GuidanceConfig(max_climb_rate_mps=2.0, max_descent_rate_mps=3.0)
    up = velocity_to_command([0, 5, 8.0], [0, 10, 0], 12.0, cfg)
    down = velocity_to_command([0, 5, -8.0], [0, 10, 0], 12.0, cfg)
    assert isinstance(up, Command) and up.course_rad is None and up.altitude_m is None
    assert up.climb_rate_mps == 2.0 and down.climb_rate_mps == -3.0 and up.airspeed_mps == 12.0


def test_guidance_bad_input():
    with pytest.raises(ValueError, match="velocity_to_command.v_desired_mps .*finite"):
        velocity_to_command([math.nan, 1, 0], [0, 1, 0], 10.0)
    with pytest.raises(ValueError, match="velocity_to_command.airspeed_mps"):
        velocity_to_command([0, 1, 0], [0, 1, 0], 0.0)
    with pytest.raises(ValueError, match="GuidanceConfig.bank_max_deg"):
        GuidanceConfig(bank_max_deg=90.0)


def test_point_mass_steady_turn_matches_coordinated_turn():
    v, bank = 12.0, math.radians(30.0)
    omega = G_MPS2 * math.tan(bank) / v  # exactly the 30 deg turn rate
    pm = PointMass([0, 0, 100.0], 0.0, v, PointMassConfig(bank_max_deg=45.0))
    cmd = Command(airspeed_mps=v, turn_rate_radps=omega, climb_rate_mps=0.0)
    for _ in range(1200):  # 6 s = 30 roll time constants to settle
        pm.step(cmd, 0.005)
    assert pm.bank_rad == pytest.approx(bank, abs=1e-6)
    p0, chi0 = pm.position_m.copy(), pm.course_rad
    t = 2 * math.pi / omega
    n = int(round(t / 0.005))
    for _ in range(n):
        pm.step(cmd, 0.005)
    # a full circle of radius V / omega returns to the start
    assert np.linalg.norm(pm.position_m - p0) < 1e-3 * v / omega + 0.05
    assert math.remainder(pm.course_rad - chi0, 2 * math.pi) == pytest.approx(0.0, abs=5e-3)   # and its course
    radius = v / omega
    assert radius == pytest.approx(v * v / (G_MPS2 * math.tan(bank)))


def test_point_mass_limits():
    cfg = PointMassConfig(bank_max_deg=45.0, roll_rate_limit_degps=90.0, max_climb_rate_mps=3.0)
    pm = PointMass([0, 0, 0.0], 0.0, 15.0, cfg)
    cmd = Command(airspeed_mps=15.0, turn_rate_radps=5.0, climb_rate_mps=10.0)
    banks = []
    for _ in range(600):
        pm.step(cmd, 0.005)
        banks.append(pm.bank_rad)
    rates = np.diff([0.0] + banks) / 0.005
    assert max(rates) <= math.radians(90.0) + 1e-9  # roll-rate limit
    assert max(banks) <= math.radians(45.0) and banks[-1] == pytest.approx(math.radians(45.0), abs=1e-6)
    assert pm.climb_rate_mps <= 3.0 + 1e-12
    assert pm.turn_rate_radps == pytest.approx(G_MPS2 / 15.0)


def test_point_mass_flies_course_and_altitude_commands():
    pm = PointMass([0, 0, 100.0], 0.0, 10.0)
    cmd = Command(airspeed_mps=10.0, course_rad=math.pi / 2, altitude_m=110.0)
    for _ in range(int(30 / 0.01)):
        pm.step(cmd, 0.01)
    assert pm.course_rad == pytest.approx(math.pi / 2, abs=1e-3)
    assert pm.position_m[2] == pytest.approx(110.0, abs=0.05)
    np.testing.assert_allclose(pm.velocity_mps, [10.0, 0, 0], atol=0.02)


def test_point_mass_bad_input():
    with pytest.raises(ValueError, match="PointMass.position_m .*finite"):
        PointMass([0, math.nan, 0], 0.0, 10.0)
    pm = PointMass([0, 0, 0], 0.0, 10.0)
    with pytest.raises(ValueError, match="PointMass.dt_s"):
        pm.step(Command(airspeed_mps=10.0, turn_rate_radps=0.0, climb_rate_mps=0.0), 0.0)
