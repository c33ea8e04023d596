"""experiments.loop_fit_safety: the true-solid sampler its coverage rests on (closed forms), and a quick run."""

import math

import numpy as np
import pytest

from experiments.loop_fit_safety import (
    ASSOCIATION_SLACK_M,
    fit_cause,
    outside_distance,
    own_hits_held,
    true_interior,
)
from uavsim.world.obstacles import Obstacle, Shape, Static


def test_box_and_cylinder_samples_are_uniform_in_the_true_solid():
    """Points inside the (yawed) box / cylinder only, uniform: the share inside an inscribed ball (box) or an
    inner coaxial cylinder of radius R/2 is its volume ratio, pi/6 x (2r)^3 / (8abc) and 1/4 (4 sigma)."""
    rng = np.random.default_rng(1)
    n = 40000
    box = Obstacle("box", Shape.BOX, (2.0, 3.0, 2.0), Static((10.0, -5.0, 50.0)), yaw_rad=0.7)
    p = true_interior(box, 0.0, n, rng) - [10.0, -5.0, 50.0]
    c, s = math.cos(0.7), math.sin(0.7)
    loc = p @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    assert np.all(np.abs(loc) <= [2.0, 3.0, 2.0])
    share = np.mean(np.linalg.norm(loc, axis=1) <= 2.0)
    want = (4.0 / 3.0 * math.pi * 8.0) / (8.0 * 2.0 * 3.0 * 2.0)
    assert abs(share - want) < 4.0 * math.sqrt(want * (1 - want) / n)
    cyl = Obstacle("cyl", Shape.CYLINDER, (2.0, 5.0), Static((0.0, 0.0, 20.0)))
    q = true_interior(cyl, 3.0, n, rng) - [0.0, 0.0, 20.0]
    r = np.hypot(q[:, 0], q[:, 1])
    assert np.all(r <= 2.0) and np.all(np.abs(q[:, 2]) <= 5.0)
    assert abs(np.mean(r <= 1.0) - 0.25) < 4.0 * math.sqrt(0.25 * 0.75 / n)
    ball = Obstacle("ball", Shape.SPHERE, (1.5,), Static((1.0, 2.0, 3.0)))
    b = true_interior(ball, 0.0, n, rng) - [1.0, 2.0, 3.0]
    assert np.all(np.linalg.norm(b, axis=1) <= 1.5 + 1e-12)
    assert abs(np.mean(np.linalg.norm(b, axis=1) <= 0.75) - 0.125) < 4.0 * math.sqrt(0.125 * 0.875 / n)


def test_outside_distance_and_the_case_of_a_ray_fit():
    """Distances off the true solid in closed form (yawed box: a corner's offset; cylinder: radial and axial;
    ball: centre distance - radius), and the three cases of a ray fit: hits off the solid (association),
    an axis bounded only by the prior (unbounded), every axis observed or bounded by free space."""
    from types import SimpleNamespace

    from sensors.shapes.safe_fit import AxisBound

    box = Obstacle("box", Shape.BOX, (2.0, 3.0, 1.0), Static((10.0, 0.0, 50.0)), yaw_rad=math.pi / 2)
    # yawed 90 deg: the box's x half-length 2 lies along world y
    p = np.array([[10.0, 0.0, 50.0], [10.0 + 3.0 + 0.5, 0.0, 50.0], [10.0 + 4.0, 2.0 + 1.0, 50.0 + 2.0]])
    assert np.allclose(outside_distance(box, 0.0, p, None), [0.0, 0.5, math.sqrt(1.0 + 1.0 + 1.0)])
    cyl = Obstacle("cyl", Shape.CYLINDER, (2.0, 5.0), Static((0.0, 0.0, 20.0)))
    assert np.allclose(outside_distance(cyl, 0.0, np.array([[3.0, 4.0, 20.0], [0.0, 0.0, 27.0], [0.0, 3.0, 28.0]]),
                                        None), [3.0, 2.0, math.sqrt(10.0)])
    ball = Obstacle("ball", Shape.SPHERE, (1.5,), Static((1.0, 2.0, 3.0)))
    assert np.allclose(outside_distance(ball, 0.0, np.array([[1.0, 2.0, 6.0], [1.0, 2.5, 3.0]]), None), [1.5, 0.0])

    def fit(hits, sources):
        axes = tuple(AxisBound("observed" if s == "data" else "bounded", 1.0, 0.01, s) for s in sources)
        return SimpleNamespace(hits_m=hits, range_sigma_m=0.1, safe=SimpleNamespace(axes=axes))

    on = np.array([[1.0, 2.0, 4.5]] * 9 + [[1.0, 2.0, 4.5 + 0.3 + ASSOCIATION_SLACK_M - 0.01]])   # within 3 sigma + slack
    assert fit_cause(fit(on, ("data", "free space", "data")), ball, 0.0, None) == ("bounded", 0.0)
    assert fit_cause(fit(on, ("data", "prior", "data")), ball, 0.0, None)[0] == "unbounded"
    off = on.copy()
    off[:2, 2] = 6.0   # 2 of 10 hits 1.5 m off the ball
    assert fit_cause(fit(off, ("data", "data", "data")), ball, 0.0, None) == ("association", 0.2)


def test_own_hits_held_tells_a_shape_that_lets_its_returns_out():
    """Hits on a 2 m ball's surface: a fit of that ball holds all of them within 3 sigma, one 0.2 m smaller
    (beyond 3 x 0.05 m) none, one 0.1 m smaller (within 3 sigma) all."""
    from types import SimpleNamespace

    from uavsim.world.superellipsoid import Superellipsoid

    rng = np.random.default_rng(0)
    u = rng.standard_normal((500, 3))
    hits = 2.0 * u / np.linalg.norm(u, axis=1, keepdims=True) + [5.0, 0.0, 0.0]

    def fit(r):
        return SimpleNamespace(hits_m=hits, range_sigma_m=0.05, safe=object(),
                               shape=Superellipsoid(r, r, r, 1.0, 1.0, 1.0, (5.0, 0.0, 0.0)))

    assert own_hits_held(fit(2.0)) == 1.0 and own_hits_held(fit(1.9)) == 1.0 and own_hits_held(fit(1.8)) == 0.0
    assert math.isnan(own_hits_held(SimpleNamespace(center_m=(0.0, 0.0, 0.0))))


@pytest.mark.slow
def test_quick_run_scores_every_flight_with_both_fitters(tmp_path):
    from experiments.loop_fit_safety import run

    res = run(tmp_path, quick=True, seed=0)
    assert all(c["passed"] for c in res["checks"])
    rows = {(r["set"], r["fitter"]): r for r in res["summary"]}
    assert {f for _, f in rows} == {"points", "rays"}
    assert rows[("shipped", "rays")]["ray_fits"] == 0            # the shipped lasers never hit
    assert rows[("shipped_lidar", "rays")]["ray_fits"] >= 1
    assert (tmp_path / "results.json").exists() and (tmp_path / "report.md").exists()


@pytest.mark.slow
def test_closed_loop_rays_fits_the_avoider_uses_hold_the_obstacle():
    """The shipped head-on and 30-deg encounters with the thesis lidar (70 deg, 50 sweeps/s) added, both fitters
    on the same seeds: every fit the planner is given with ``fitter = "rays"`` is a safe (ray) fit whose sphere
    (what the planner uses) holds >= 95 % of the true ball; a shape whose rays were moved within their
    credible motion error (``motion_m`` = 0) holds >= 85 % of it (the others are fitted from the newest
    ``min_points`` hits of a young track, whose velocity the rays cannot credit: their sphere carries that
    error, their shape need not hold the ball; measured 0.06-1.0, median 0.75); the point fits of the same
    flights hold almost nothing of it (median coverage < 0.1: the measure tells them apart)."""
    from experiments.loop_fit_safety import LIDAR, SCENARIOS_DIR, fly
    from uavsim.encounter.scenario import load_scenario, scenario_to_dict

    for name in ("head_on", "angled_30"):
        d = scenario_to_dict(load_scenario(SCENARIOS_DIR / f"{name}.toml"))
        d["sensors"].append(dict(LIDAR))
        rays = fly(d, "rays", np.random.SeedSequence(0))
        scored = [f for f in rays["fits"] if not f["spurious"]]
        assert scored and all(f["kind"] == "rays" and f["n_misses"] > 0 for f in scored)
        assert min(f["planner_coverage"] for f in scored) >= 0.95
        assert all(f["coverage"] >= 0.85 for f in scored if f["motion_m"] == 0.0)
        assert np.median([f["coverage"] for f in scored]) >= 0.5
        assert not rays["collision"]
        points = fly(d, "points", np.random.SeedSequence(0))
        assert np.median([f["coverage"] for f in points["fits"] if not f["spurious"]]) < 0.1


def test_summarise_gives_the_planner_spheres_share_with_its_wilson_interval():
    """Per set: the ray fits' planner share (held / n) with the Wilson 95 % interval (closed form), per case
    and over all fits used, and the count of fits whose sphere carries a motion error."""
    from experiments.intervals import wilson
    from experiments.loop_fit_safety import summarise

    def fit(kind, cause, pc, motion=0.0):
        return {"spurious": False, "kind": kind, "cause": cause, "coverage": 0.5, "planner_coverage": pc,
                "own_hits_held": 1.0, "motion_m": motion}

    fits = ([fit("rays", "unbounded", 1.0)] * 6 + [fit("rays", "association", 0.9, 3.0)]
            + [fit("rays", "association", 0.99, 2.0)] + [fit("points", "points", 0.0)] * 2)
    row = summarise([{"fits": fits, "cpu_s": 1.0, "fitting_s": 0.1, "collision": False, "breach": False,
                      "n_bad_fits": 0}], set="s", fitter="rays")
    assert (row["ray_planner_held"], row["ray_planner_share"]) == (7, 7 / 8)
    assert (row["ray_planner_lo"], row["ray_planner_hi"]) == pytest.approx(wilson(7, 8))
    assert (row["planner_lo"], row["planner_hi"]) == pytest.approx(wilson(7, 10))
    assert (row["association_planner_held"], row["association_planner_share"]) == (1, 0.5)
    assert (row["association_planner_lo"], row["association_planner_hi"]) == pytest.approx(wilson(1, 2))
    assert row["unbounded_planner_held"] == 6 and math.isnan(row["bounded_planner_lo"])
    assert row["ray_fits_motion"] == 2
