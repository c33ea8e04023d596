"""``[shape_fitting] fitter = "rays"``: the beam sensors' rays as cast, fitted per obstacle with the safe fitter
(uavsim.encounter.ray_fitting), and the schema option that selects it."""

import copy
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from sensors.detection import Frame, fast_detection
from sensors.devices.lidar import Lidar
from sensors.devices.presets import preset
from sensors.frames import cartesian_to_spherical
from sensors.shapes.scoring import sample_interior
from uavsim.encounter.ray_fitting import RayFitting
from uavsim.encounter.scenario import (
    ScenarioError,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    seed_sequence,
)
from uavsim.encounter.schema import ShapeFittingConfig
from uavsim.world.superellipsoid import Superellipsoid

SCEN = Path(__file__).resolve().parents[2] / "uavsim" / "scenarios"


def test_bad_fitter_value_names_the_field_the_value_and_what_is_allowed():
    d = scenario_to_dict(load_scenario(SCEN / "standard.toml"))
    d["shape_fitting"]["fitter"] = "ray"
    with pytest.raises(ScenarioError, match=r"shape_fitting\.fitter = 'ray': must be one of points, rays"):
        scenario_from_dict(d)
    d["shape_fitting"]["fitter"] = "rays"
    d["shape_fitting"]["max_semi_axis_m"] = 0.0
    with pytest.raises(ScenarioError, match=r"shape_fitting\.max_semi_axis_m = 0\.0: must be > 0"):
        scenario_from_dict(d)


def test_the_default_fitter_keeps_every_scenarios_seeds():
    """``fitter = "points"`` and the default ``max_semi_axis_m`` are left out of the config hash (added keys
    at their defaults), so shipped scenarios and earlier sweeps draw the same numbers; "rays" is another run."""
    for name in ("head_on", "standard"):
        s = load_scenario(SCEN / f"{name}.toml")
        assert s.shape_fitting.fitter == "points"
        d = scenario_to_dict(s)
        explicit = copy.deepcopy(d)
        explicit["shape_fitting"].update(fitter="points", max_semi_axis_m=5.0)
        base = seed_sequence(s)
        same = seed_sequence(scenario_from_dict(explicit))
        assert (same.entropy, same.spawn_key) == (base.entropy, base.spawn_key)
        d["shape_fitting"]["fitter"] = "rays"
        other = seed_sequence(scenario_from_dict(d))
        assert other.spawn_key != base.spawn_key


@dataclass
class _Track:
    track_id: int
    position_m: np.ndarray
    velocity_mps: np.ndarray
    t_s: float
    covariance: np.ndarray


def _track(tid, p, v, sigma_v, t_s):
    cov = np.diag([0.5**2] * 3 + [sigma_v**2] * 3)
    return _Track(tid, np.asarray(p, float), np.asarray(v, float), t_s, cov)


def _sphere_hit(o, d, c, r):
    """Range along unit d from o to the sphere (c, r), or inf."""
    oc = o - c
    b = float(oc @ d)
    disc = b * b - (float(oc @ oc) - r * r)
    if disc < 0:
        return math.inf
    t = -b - math.sqrt(disc)
    return t if t > 0 else math.inf


def test_fragment_tracks_share_one_fit_that_holds_the_whole_obstacle():
    """A static 2 m ball 50 m ahead, scanned by a 1-deg az/el grid from an aircraft flying at it; a good
    track on it, a young fragment track beside it with a wrong velocity (and a large std), and a far
    track without returns. Both tracks near the ball get the one fit made with the good track's
    velocity, which holds the ball (coverage >= 0.95) and is entered by no miss beyond the tolerance;
    the far track gets none. Fitting each track's returns with its own velocity (the points fitter's
    way) would smear them by the fragment's 9 m/s error over the 1 s window and centre the fit metres off."""
    sf = ShapeFittingConfig(fitter="rays")
    lidar = Lidar(preset("lw20c_lidar", noise=False))
    rf = RayFitting(sf, [lidar], [], seed=3)
    centre, radius = np.array([0.0, 50.0, 100.0]), 2.0
    az = np.radians(np.arange(-6.0, 6.01, 1.0))
    el = np.radians(np.arange(-5.0, 5.01, 1.0))
    n_hits = 0
    for k, t in enumerate(np.linspace(0.0, 1.0, 6)):
        o = np.array([0.5 * k, 15.0 * t, 100.0 + 0.2 * k])   # the aircraft moves and sways
        dirs, ts = [], []
        for a in az:
            for e in el:
                u = np.array([math.sin(a) * math.cos(e), math.cos(a) * math.cos(e), math.sin(e)])
                r = _sphere_hit(o, u, centre, radius)
                if math.isfinite(r):
                    rae = cartesian_to_spherical(u[None, :] * r)[0]
                    rf.take(fast_detection(float(t), "lidar_nose", Frame.SPHERICAL, rae, np.eye(3) * 1e-4, o,
                                           np.eye(3), None, 0))
                    n_hits += 1
                else:
                    dirs.append(u)
                    ts.append(t)
        rf._miss("lidar_nose", np.array(ts), np.tile(o, (len(ts), 1)), np.array(dirs))
    assert n_hits > 100
    good = _track(1, centre + [0.5, -1.0, 0.0], [0.0, 0.0, 0.0], 0.2, 1.0)
    fragment = _track(2, centre + [-3.0, -2.0, 1.0], [8.0, -4.0, 0.0], 1.5, 1.0)
    far = _track(3, centre + [40.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.2, 1.0)
    made = rf.fit_tick(1.0, [fragment, far, good], np.array([0.0, 15.0, 100.0]))
    assert set(made) == {1, 2} and made[1] is made[2]
    fit = made[1]
    truth = Superellipsoid(radius, radius, radius, 1.0, 1.0, 1.0, tuple(centre))
    pts = sample_interior(truth, 4000, np.random.default_rng(0))
    assert float(np.mean(fit.shape.contains(pts))) >= 0.95
    # the range sigma with the good track's motion error over the 1 s window (0.2 m/s x 1 s)
    assert fit.range_sigma_m == pytest.approx(math.hypot(rf.config.range_sigma_m, 0.2 * 1.0), rel=1e-12)
    assert fit.safe.max_penetration_m <= 3.0 * fit.range_sigma_m + 1e-9
    assert float(np.mean(np.linalg.norm(pts - fit.center_m, axis=1) <= fit.bounding_radius_m)) >= 0.95
    assert np.linalg.norm(fit.center_m - centre) < 2.5   # the hidden depth grown behind the seen face
    assert fit.n_misses > 0 and fit.n_hits == n_hits


def test_a_miss_is_a_constraint_only_near_the_track_at_its_time():
    rf = RayFitting(ShapeFittingConfig(fitter="rays"), [Lidar(preset("lw20c_lidar", noise=False))], [], seed=0)
    # rays along +y from the origin at t = 0; the track at (x, 50, 0) at t = 1, moving at +2 m/s in x
    M = np.zeros((3, 11))
    M[:, 0] = 0.0
    M[:, 5:8] = [0.0, 1.0, 0.0]
    M[:, 2:5] = [[0.0, 0.0, 0.0], [-9.0, 0.0, 0.0], [-12.5, 0.0, 0.0]]
    near = rf._near_segment(M, np.array([2.0, 50.0, 0.0]), np.array([2.0, 0.0, 0.0]), 1.0, 10.0)
    # at t = 0 the track was at x = 0: 0, 9 and 12.5 m from the three rays
    assert near.tolist() == [True, True, False]
    M[:, 5:8] = [0.0, -1.0, 0.0]   # pointing away: the closest point of the segment is its origin, 50 m off
    assert not rf._near_segment(M, np.array([2.0, 50.0, 0.0]), np.array([2.0, 0.0, 0.0]), 1.0, 10.0).any()
