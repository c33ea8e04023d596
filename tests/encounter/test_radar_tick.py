"""The closed loop's compiled radar tick (uavsim.encounter.radar_tick) against the same encounter without it
(every radar tick in Python) and against the Python reference loop: the same flight, tracks, detections and
fits, bit for bit, with most radar ticks that see something done in the kernel."""

import math

import numpy as np
import pytest

from uavsim.encounter.closed_loop import build, finish, fly
from uavsim.encounter.radar_tick import RadarTick
from uavsim.encounter.scenario import load_scenario, scenario_from_dict, scenario_to_dict
from uavsim.flight import compiled_loop
from uavsim.paths import scenario_path


def _crowded(n: int, duration_s: float):
    """The standard encounter with spheres of 1-3 m added about the route, half of them moving (radar scans
    of several returns, fans behind occluders, more tracks than the rows' first allocation)."""
    d = scenario_to_dict(load_scenario(scenario_path("standard")))
    rng = np.random.default_rng(2021)
    while len(d["obstacles"]) < n:
        p = rng.uniform([-120, 60, 70], [120, 900, 130])
        v = rng.normal(size=3) * [1, 1, 0.1] if len(d["obstacles"]) % 2 else np.zeros(3)
        v = v / max(np.linalg.norm(v), 1e-9) * rng.uniform(0, 15)
        d["obstacles"].append({"name": f"extra_{len(d['obstacles'])}", "position_m": p.tolist(),
                               "velocity_mps": v.tolist(), "shape": {"kind": "sphere", "radius_m": rng.uniform(1, 3)}})
    d["duration_s"] = duration_s
    return scenario_from_dict(d, check_airframe=False)


def _fly(s, mode, monkeypatch, tick: bool, record: bool = True):
    monkeypatch.setenv("UAVSIM_LOOP", mode)
    if not tick:
        monkeypatch.setattr(RadarTick, "applies", staticmethod(lambda loop, hook: False))
    world, runner, loop, timer = build(s, record=record)
    ticks = [q["compiled_tick"] for q in (getattr(h.callback, "quiet_test", None) for h in runner._hooks)
             if isinstance(q, dict) and "compiled_tick" in q]
    result = finish(world, runner, loop, timer, fly(runner, s.duration_s), 0.0, 0.0)
    monkeypatch.undo()
    return result, loop, ticks


def _same(a, b) -> None:
    ra, la, _ = a
    rb, lb, _ = b
    for k in ra.trajectory:
        np.testing.assert_array_equal(ra.trajectory[k], rb.trajectory[k], err_msg=k)
    assert repr(ra.metrics.as_dict()) == repr(rb.metrics.as_dict())
    assert ra.tracks == rb.tracks   # every planning tick's tracks: ids, states, radii, sigmas
    assert (ra.n_detections, ra.n_tracks) == (rb.n_detections, rb.n_tracks)
    key = [(d.t_s, d.sensor_id, d.truth_id, d.value.tolist(), d.sensor_position_m.tolist(),
            d.sensor_rotation.tolist(), d.covariance.tolist()) for d in ra.detections]
    assert key == [(d.t_s, d.sensor_id, d.truth_id, d.value.tolist(), d.sensor_position_m.tolist(),
                    d.sensor_rotation.tolist(), d.covariance.tolist()) for d in rb.detections]
    np.testing.assert_array_equal(la.first_detection_s, lb.first_detection_s)
    assert [(t, i, f.bounding_radius_m, f.center_m.tolist()) for t, i, f in la.fit_log] == \
           [(t, i, f.bounding_radius_m, f.center_m.tolist()) for t, i, f in lb.fit_log]
    assert la.tracker.n_tracks_created == lb.tracker.n_tracks_created
    radar = [[h.sensor for h in loop.hooks if h.name == "radar_nose"][0] for loop in (la, lb)]
    assert (radar[0].n_fallback, radar[0]._pool_i) == (radar[1].n_fallback, radar[1]._pool_i)
    assert (la.n_dropped, [m.n_measurements for h in la.hooks for m in h.hooks]) == \
           (lb.n_dropped, [m.n_measurements for h in lb.hooks for m in h.hooks])


@pytest.mark.parametrize("scenario", ["standard", "crowded"])
def test_the_compiled_radar_tick_gives_the_python_ticks_encounter_bit_for_bit(scenario, monkeypatch):
    assert compiled_loop.FAST.is_on(), compiled_loop.FAST.state
    s = load_scenario(scenario_path("standard")) if scenario == "standard" else _crowded(60, 30.0)
    fast = _fly(s, "compiled", monkeypatch, tick=True)
    slow = _fly(s, "compiled", monkeypatch, tick=False)
    ref = _fly(s, "python", monkeypatch, tick=True)
    _same(fast, slow)
    _same(fast, ref)
    (tick,) = fast[2]
    with_dets = len({d.t_s for d in fast[0].detections if d.sensor_id == "radar_nose"})
    assert not slow[2] and tick.n_booked > (0.95 if scenario == "standard" else 0.7) * with_dets   # fans included
    if scenario == "crowded":
        assert [h.sensor for h in fast[1].hooks if h.name == "radar_nose"][0].n_fallback > 100
    assert fast[1].tracker._rows is not None


def test_without_recording_the_compiled_tick_gives_the_same_flight(monkeypatch):
    s = load_scenario(scenario_path("standard"))
    a = _fly(s, "compiled", monkeypatch, tick=True, record=False)
    b = _fly(s, "compiled", monkeypatch, tick=False, record=False)
    for k in a[0].trajectory:
        np.testing.assert_array_equal(a[0].trajectory[k], b[0].trajectory[k], err_msg=k)
    assert repr(a[0].metrics.as_dict()) == repr(b[0].metrics.as_dict()) and a[0].n_detections == b[0].n_detections
    assert a[2][0].n_booked > 1000


def test_a_tick_due_with_a_hook_of_lower_order_waits_for_it(monkeypatch):
    """The lasers listed before the radar and ticking at its 90 Hz: every radar tick ties with a laser tick
    of lower hook order, which ``Runner._fire_hooks`` fires first. A laser tick that sees something goes to
    Python, so the radar's tick at that time must too (the kernel's rule: time, then order)."""
    d = scenario_to_dict(load_scenario(scenario_path("standard")))
    radar = [x for x in d["sensors"] if x["preset"].startswith("usharp")]
    lasers = [x for x in d["sensors"] if x not in radar]
    for x in lasers:   # (pointed near the nose, where they see what the radar sees)
        x["rate_hz"], x["azimuth_deg"] = 90.0, math.copysign(4.0, x["azimuth_deg"])
    d["sensors"] = lasers + radar
    s = scenario_from_dict(d)
    fast = _fly(s, "compiled", monkeypatch, tick=True)
    ref = _fly(s, "python", monkeypatch, tick=True)
    _same(fast, ref)
    laser_times = {x.t_s for x in ref[0].detections if x.sensor_id.startswith("laser")}
    radar_times = {x.t_s for x in ref[0].detections if x.sensor_id == "radar_nose"}
    assert len(laser_times & radar_times) > 10   # ties that the rule decides
    assert fast[2][0].n_booked > 0.5 * len(radar_times)
