"""Airframe loading and validation: every bad value names the field, the value and what is allowed."""

import copy
import json
import math

import mujoco
import pytest

from uavsim.flight.airframe import airframe_from_dict, available_airframes, load_airframe
from uavsim.flight.autopilot import AutopilotConfig, flyable_airspeed_band
from uavsim.flight.command import Command
from uavsim.flight.flight_scenario import FlightScenario
from uavsim.paths import models_dir


@pytest.fixture(scope="module")
def doc():
    return json.loads((models_dir() / "aircraft/aerosonde4/coefficients.json").read_text())


def test_load_and_derived_figures():
    af = load_airframe("aerosonde4")
    assert "aerosonde4" in available_airframes()
    assert af.mass_kg == 4.0 and 3.0 <= af.mass_kg <= 5.0
    assert af.aspect_ratio == pytest.approx(3.76428 ** 2 / 0.9295)
    assert af.static_margin_chords() == pytest.approx(-(-2.74 + 0.096 / 0.246922 * 5.61) / 5.61)
    i1, i2, i3 = sorted(af.principal_inertia_kgm2())
    assert i1 + i2 > i3
    # the wing is sized so that the slowest required flight (8 m/s) needs CL ~ 1
    cl8 = af.weight_n / (0.5 * af.rho_kgpm3 * 64 * af.S_m2)
    assert cl8 == pytest.approx(1.04, abs=0.01)
    assert af.stall_speed_mps() < 8.0


def test_mjcf_matches_coefficient_file():
    af = load_airframe("aerosonde4")
    m = mujoco.MjModel.from_xml_path(str(models_dir() / "aircraft/aerosonde4/aerosonde4.xml"))
    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "airframe")
    assert m.body_mass[bid] == pytest.approx(af.mass_kg)
    assert sorted(m.body_inertia[bid]) == pytest.approx(sorted(af.principal_inertia_kgm2()), rel=1e-6)


@pytest.mark.parametrize("path,value,pattern", [
    (("mass_kg",), -4.0, r"Airframe\.mass_kg = -4\.0: must be a finite number > 0"),
    (("geometry", "S_m2"), 0.0, r"Airframe\.S_m2 = 0\.0: must be"),
    (("inertia_frd_kgm2", "Jz"), 5.0, r"triangle inequality"),
    (("coefficients", "C_m_alpha"), 0.5, r"Airframe\.coefficients\['C_m_alpha'\] = 0\.5: must be <0"),
    (("coefficients", "C_L_0"), "big", r"Airframe\.coefficients\['C_L_0'\] = 'big': must be a finite number"),
    (("stall", "alpha0_rad"), 2.0, r"Airframe\.alpha0_rad = 2\.0: must be in \(0, pi/2\)"),
    (("oswald_e",), 1.5, r"Airframe\.oswald_e = 1\.5: must be in \(0, 1\]"),
    (("propulsion", "k_motor_mps"), "x", r"Airframe\.propulsion\.k_motor_mps = 'x': must be a number"),
])
def test_bad_values_raise_naming_field_value_and_range(doc, path, value, pattern):
    d = copy.deepcopy(doc)
    tgt = d
    for k in path[:-1]:
        tgt = tgt[k]
    tgt[path[-1]] = value
    with pytest.raises(ValueError, match=pattern):
        airframe_from_dict(d)


def test_missing_and_unknown_coefficients(doc):
    d = copy.deepcopy(doc)
    del d["coefficients"]["C_m_q"]
    with pytest.raises(ValueError, match=r"missing \['C_m_q'\]"):
        airframe_from_dict(d)
    d = copy.deepcopy(doc)
    d["coefficients"]["C_X_wobble"] = 1.0
    with pytest.raises(ValueError, match=r"C_X_wobble.*unknown coefficient"):
        airframe_from_dict(d)
    d = copy.deepcopy(doc)
    del d["mass_kg"]
    with pytest.raises(ValueError, match=r"Airframe\.mass_kg = <missing>"):
        airframe_from_dict(d)


def test_malformed_file_and_unknown_airframe(tmp_path):
    bad = tmp_path / "coefficients.json"
    bad.write_text('{"name": "x", "mass_kg": 4.0,,}')
    with pytest.raises(ValueError, match=r"malformed JSON.*must be a valid JSON object"):
        load_airframe(path=bad)
    bad.write_text("[1, 2, 3]")
    with pytest.raises(ValueError, match=r"must be a JSON object"):
        load_airframe(path=bad)
    with pytest.raises(ValueError, match=r"Airframe\.name = 'concorde': unknown airframe, allowed: \['aerosonde4'"):
        load_airframe("concorde")
    with pytest.raises(ValueError, match=r"Airframe\.name = 'concorde'"):
        FlightScenario(airframe="concorde")


@pytest.mark.parametrize("bank", [0.0, -10.0, 80.0, 95.0])
def test_bank_limit_outside_0_80(bank):
    with pytest.raises(ValueError, match=rf"FlightScenario\.bank_max_deg = {bank!r}: must be a finite number in \(0, 80\) deg"):
        FlightScenario(bank_max_deg=bank)
    with pytest.raises(ValueError, match=r"AutopilotConfig\.bank_max_rad = .*: must be a finite number in \(0, 1\.39626\) rad"):
        AutopilotConfig(bank_max_rad=math.radians(bank))


def test_speed_below_stall_and_above_full_throttle():
    af = load_airframe("aerosonde4")
    lo, hi = flyable_airspeed_band(af, math.radians(45.0))
    assert lo == pytest.approx(af.stall_speed_mps() / math.sqrt(math.cos(math.radians(45.0))))
    assert 15.0 < hi < 30.0
    with pytest.raises(ValueError, match=r"FlightScenario\.initial_airspeed_mps = 5\.0: must be in \[6\.\d\d, "):
        FlightScenario(initial_airspeed_mps=5.0, bank_max_deg=45.0)
    with pytest.raises(ValueError, match=r"FlightScenario\.commands\[0\]\.airspeed_mps = 4\.0: must be in"):
        FlightScenario(commands=((1.0, Command(airspeed_mps=4.0, course_rad=0.0, altitude_m=100.0)),))
    # a steep bank limit raises the lowest usable speed: 8 m/s cannot bank 75 deg
    with pytest.raises(ValueError, match=r"initial_airspeed_mps = 8\.0"):
        FlightScenario(initial_airspeed_mps=8.0, bank_max_deg=75.0)
    with pytest.raises(ValueError, match=r"initial_airspeed_mps = 40\.0"):
        FlightScenario(initial_airspeed_mps=40.0)


def test_other_scenario_fields():
    with pytest.raises(ValueError, match=r"FlightScenario\.control_rate_hz = 33\.0: 1/control_rate_hz must be a whole number"):
        FlightScenario(control_rate_hz=33.0)
    with pytest.raises(ValueError, match=r"FlightScenario\.physics_dt_s = 0\.05: must be in"):
        FlightScenario(physics_dt_s=0.05)
    with pytest.raises(ValueError, match=r"FlightScenario\.roll_rate_limit_dps = 0\.0"):
        FlightScenario(roll_rate_limit_dps=0.0)
    with pytest.raises(ValueError, match=r"FlightScenario\.commands\[1\] time = 1\.0: must be finite, >= 0 and non-decreasing"):
        c = Command(airspeed_mps=12.0, course_rad=0.0, altitude_m=100.0)
        FlightScenario(commands=((2.0, c), (1.0, c)))
    with pytest.raises(ValueError, match=r"FlightScenario\.seed = -1"):
        FlightScenario(seed=-1)


def test_load_airframe_keeps_a_parsed_file_and_the_airspeed_band(tmp_path, doc):
    """The same file's text gives the same (frozen) Airframe; an edited file is parsed again; the cached
    flyable band is the one a fresh airframe computes, per bank limit."""
    p = tmp_path / "coefficients.json"
    p.write_text(json.dumps(doc))
    a, b = load_airframe(path=p), load_airframe(path=p)
    assert a is b and a == airframe_from_dict(doc, source_path=str(p))
    d2 = copy.deepcopy(doc)
    d2["mass_kg"] = 4.5
    p.write_text(json.dumps(d2))
    c = load_airframe(path=p)
    assert c is not a and c.mass_kg == 4.5
    for bank in (30.0, 45.0):
        fresh = airframe_from_dict(doc, source_path=str(p))
        band = flyable_airspeed_band(a, math.radians(bank))
        assert flyable_airspeed_band(a, math.radians(bank)) == band == flyable_airspeed_band(fresh, math.radians(bank))
    assert flyable_airspeed_band(a, math.radians(30.0)) != flyable_airspeed_band(a, math.radians(45.0))
