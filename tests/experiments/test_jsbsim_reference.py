"""The benchmarks' machine reference (experiments.jsbsim_reference)."""

import sys

import pytest

from experiments import jsbsim_reference


def test_without_jsbsim_the_reference_is_reported_missing_not_invented(monkeypatch):
    monkeypatch.setitem(sys.modules, "jsbsim", None)   # import jsbsim raises ImportError
    ref = jsbsim_reference.c172_flight(duration_s=1.0, repeats=1)
    assert ref["available"] is False and "pip install" in ref["reason"]
    assert "not measured" in jsbsim_reference.describe(ref)
    assert jsbsim_reference.ratio_line("x", 100.0, 100.0, ref) == ""
    assert jsbsim_reference.on_issue_machine(10.0, ref) is None


def test_a_time_scales_to_the_issue_machine_by_the_reference_speed():
    # a machine twice as fast as the issue's (JSBSim 430 x CPU) takes half the time: 10 ms here is 20 ms there
    ref = {"available": True, "rtf_cpu": 2 * jsbsim_reference.ISSUE_MACHINE_RTF}
    assert jsbsim_reference.on_issue_machine(10.0, ref) == 20.0


def test_the_c172_flies_its_autopilot_holds():
    pytest.importorskip("jsbsim")
    ref = jsbsim_reference.c172_flight(duration_s=60.0, repeats=1)
    f = ref["final_state"]
    assert ref["available"] and ref["rtf_best"] > 1.0 and ref["rtf_cpu"] > 1.0
    assert abs(f["heading_deg"] - 120.0) < 5.0          # the heading hold took the 30 deg change
    assert abs(f["altitude_ft"] - 3000.0) < 600.0       # the altitude hold kept it near 3000 ft
    assert 70.0 < f["airspeed_kt"] < 130.0
    line = jsbsim_reference.ratio_line("x", 2 * ref["rtf_best"], 2 * ref["rtf_cpu"], ref)
    assert "2.00 x JSBSim" in line
