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
from sensors.devices.rangefinder import Rangefinder
from sensors.frames import cartesian_to_spherical
from sensors.shapes.scoring import sample_interior
from uavsim.encounter.ray_fitting import RayFitting
from uavsim.encounter.scenario import (
    ScenarioError,
    config_hash,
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


def test_the_point_fitter_keeps_its_seeds_and_the_rays_default_has_its_own():
    """The default fitter is "rays" (issue 19); "points" did what the format did before the key existed, so
    it, not the default, stays out of the config hash (``was``): a config with the point fitter keeps the
    hash, seeds and sweep cache key it had when "points" was the default (the hashes below are those of
    the shipped files then), and one with the new default gets its own."""
    before = {"head_on": "1dab05f5f40eec83", "standard": "3df3cf4cfe6a0b3e"}
    for name, old_hash in before.items():
        d = scenario_to_dict(load_scenario(SCEN / f"{name}.toml"))
        d["shape_fitting"].update(fitter="points", max_semi_axis_m=5.0)
        assert config_hash(scenario_to_dict(scenario_from_dict(d))) == old_hash
        d["shape_fitting"]["fitter"] = "rays"
        assert config_hash(scenario_to_dict(scenario_from_dict(d))) != old_hash
    assert load_scenario(SCEN / "head_on.toml").shape_fitting.fitter == "rays"      # the default
    assert load_scenario(SCEN / "standard.toml").shape_fitting.fitter == "points"   # the benchmark's, pinned


@dataclass
class _Track:
    track_id: int
    position_m: np.ndarray
    velocity_mps: np.ndarray
    t_s: float
    covariance: np.ndarray
    age_s: float = math.inf   # (a track of unknown age: its filter's velocity std is taken as it is)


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


# ---------------------------------------------------------------- sweeps, class priors, the planner's sphere
def _box_hit(o, d, lo, hi):
    """Range along unit d from o to the axis-aligned box [lo, hi], or inf."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - o) / d, (hi - o) / d
    tn, tf = float(np.max(np.minimum(t1, t2))), float(np.min(np.maximum(t1, t2)))
    return tn if 0.0 < tn <= tf else math.inf


def _lidar_sweeps(rf, lidar, hit, n_sweeps, k0, pitch_deg=0.0, speed_mps=20.0, z_m=100.0):
    """Cast ``n_sweeps`` sweeps of the (noise-free) lidar, ray k at t = k / rate from (0, speed t, z) with
    the bounce servo's azimuth and a scan plane pitched by pitch_deg sin(8 t); the rays within 20 deg of
    +y are given to ``rf`` (hits as detections, misses to its sink). Returns {sweep: hits cast}, the end time."""
    cfg = lidar.config
    per, ang = cfg.rays_per_sweep, cfg.servo_angles_rad
    cast: dict[int, int] = {}
    for k in range(k0, k0 + n_sweeps * per):
        t = k / cfg.rate_hz
        s, j = divmod(k, per)
        a = ang[j if s % 2 == 0 else per - j]
        el = math.radians(pitch_deg) * math.sin(8.0 * t)
        o = np.array([0.0, speed_mps * t, z_m])
        u = np.array([math.sin(a) * math.cos(el), math.cos(a) * math.cos(el), math.sin(el)])
        r = hit(o, u)
        if math.isfinite(r):
            rf.take(fast_detection(t, cfg.name, Frame.SPHERICAL, cartesian_to_spherical(u[None, :] * r)[0],
                                   np.eye(3) * 1e-4, o, np.eye(3), None, 0))
            cast[s] = cast.get(s, 0) + 1
        elif abs(a) < math.radians(20.0):
            rf._miss(cfg.name, np.array([t]), o[None, :], u[None, :])
    return cast, (k0 + n_sweeps * per) / cfg.rate_hz


def test_a_fit_takes_whole_lidar_sweeps_each_its_own_scan(monkeypatch):
    """The silhouette takes each scan as one beam grid, so the fitter must get each lidar sweep whole and as
    one scan: 30 sweeps (~8 hits each) on a ball, max_points = 60. Before: the newest 60 hits, cutting the
    oldest sweep (a miss then borders the gap of its removed hits, a false edge inside the ball), and scans
    keyed on floor(t / sweep period), which puts sweep-boundary rays in the previous sweep (134 of 200,000
    rays of the thesis lidar). A single-ray rangefinder's casts leave from points metres apart along the path:
    each is its own scan (before: pooled per 0.25 s)."""
    import uavsim.encounter.ray_fitting as rfm

    given = []
    real = rfm.fit_rays
    monkeypatch.setattr(rfm, "fit_rays", lambda o, d, r, *a, **k: given.append((o, r, k["scan_ids"])) or real(o, d, r, *a, **k))
    lidar = Lidar(preset("lw20c_lidar_thesis", noise=False))
    cfg = lidar.config
    rf = RayFitting(ShapeFittingConfig(fitter="rays", max_points=60), [lidar], [], seed=0)
    centre = np.array([0.0, 35.0, 100.0])
    cast, t_end = _lidar_sweeps(rf, lidar, lambda o, u: _sphere_hit(o, u, centre, 1.8), 30, 57, pitch_deg=4.0)
    made = rf.fit_tick(t_end, [_track(1, centre + [0.3, -0.5, 0.0], [0.0, 0.0, 0.0], 0.1, t_end)],
                       np.array([0.0, 20.0 * t_end, 100.0]))
    assert 1 in made and given   # (a stationary track's fit can be made twice: its class prior)
    for o, r, ids in given:
        sweep = np.rint(o[:, 1] / 20.0 * cfg.rate_hz).astype(int) // cfg.rays_per_sweep   # the ray's own sweep
        hit = np.isfinite(r)
        for g in np.unique(ids):
            assert len(np.unique(sweep[ids == g])) == 1          # one scan id: one sweep
        got = {int(s): int(np.sum(hit & (sweep == s))) for s in np.unique(sweep[hit])}
        assert got == {s: cast[s] for s in got}                 # every sweep given is given whole
        assert 30 <= sum(got.values()) <= 60 and len(got) >= 4
    # a single-ray rangefinder: each cast its own scan key
    laser = Rangefinder(preset("lw20c", noise=False))
    rl = RayFitting(ShapeFittingConfig(fitter="rays"), [laser], [], seed=0)
    t = np.arange(0.0, 0.25, 1.0 / 388.0)
    assert len(np.unique(rl.scan_key(0, t))) == len(t)
    k = np.arange(0, 200_000)
    assert np.array_equal(rf.scan_key(0, k / cfg.rate_hz), k // cfg.rays_per_sweep)


def test_a_structure_gets_the_structures_size_prior():
    """A 6 x 6 x 120 m tower (the standard scenario's) cut by a level lidar scan at 100 m: the scan cannot
    bound its height, so only the class prior can. A stationary track takes the structures' prior
    (``max_semi_axis_stationary_m``, 60 m): the planner's sphere holds the tower from 15 m below to 15 m above
    the scan plane (and the whole tower; its radius is 142 m: a sphere is what the planner takes). With the
    aircraft prior for it (5 m, what every track had before), it cannot. (The safe shape itself grows the
    height symmetric about the scan, +-60 m: from the scan's height no ray shows where the tower ends; the
    sphere holds the shape wherever along the height it would still hold the hits, ``planner_sphere``.)"""
    lidar = Lidar(preset("lw20c_lidar_thesis", noise=False))
    lo, hi = np.array([-3.0, 47.0, 0.0]), np.array([3.0, 53.0, 120.0])
    band = np.random.default_rng(1).uniform(lo, hi, (20000, 3))
    whole = band.copy()
    band = band[np.abs(band[:, 2] - 100.0) <= 15.0]
    share = {}
    for prior in (60.0, 5.0):
        rf = RayFitting(ShapeFittingConfig(fitter="rays", max_semi_axis_stationary_m=prior), [lidar], [], seed=0)
        _, t_end = _lidar_sweeps(rf, lidar, lambda o, u: _box_hit(o, u, lo, hi), 25, 11)
        fit = rf.fit_tick(t_end, [_track(1, [0.0, 48.0, 100.0], [0.3, 0.0, 0.0], 0.1, t_end)],
                          np.array([0.0, 20.0 * t_end, 100.0]))[1]
        share[prior] = tuple(float(np.mean(np.linalg.norm(p - fit.center_m, axis=1) <= fit.bounding_radius_m))
                             for p in (band, whole)) + (fit.prior_class,)
        assert fit.safe.axes[2].source == "prior"                                  # the height: the prior's
    assert share[60.0][0] == 1.0 and share[60.0][1] >= 0.95 and share[60.0][2] == "stationary"
    assert share[5.0][0] < 0.9   # measured 0.78 (the sphere already holds every placement through the scan plane, item below)


def test_a_moving_track_keeps_the_aircraft_prior_and_bad_priors_are_named():
    sf = ShapeFittingConfig(fitter="rays")
    assert (sf.max_semi_axis_m, sf.max_semi_axis_stationary_m, sf.stationary_speed_mps) == (5.0, 60.0, 2.0)
    d = scenario_to_dict(load_scenario(SCEN / "standard.toml"))
    d["shape_fitting"].update(fitter="rays", max_semi_axis_stationary_m=-1.0)
    with pytest.raises(ScenarioError, match=r"shape_fitting\.max_semi_axis_stationary_m = -1\.0: must be > 0"):
        scenario_from_dict(d)
    d["shape_fitting"].update(max_semi_axis_stationary_m=60.0, stationary_speed_mps=-0.5)
    with pytest.raises(ScenarioError, match=r"shape_fitting\.stationary_speed_mps = -0\.5: must be >= 0"):
        scenario_from_dict(d)
    # at their defaults the new keys stay out of the config hash
    s = load_scenario(SCEN / "head_on.toml")
    e = scenario_to_dict(s)
    e["shape_fitting"].update(max_semi_axis_stationary_m=60.0, stationary_speed_mps=2.0)
    a, b = seed_sequence(s), seed_sequence(scenario_from_dict(e))
    assert (a.entropy, a.spawn_key) == (b.entropy, b.spawn_key)
    # the exponent family: "select" by default (out of the hash), "p=q" hashed, anything else named
    e["shape_fitting"].update(exponent_family="select")
    c = seed_sequence(scenario_from_dict(e))
    assert (a.entropy, a.spawn_key) == (c.entropy, c.spawn_key)
    e["shape_fitting"].update(exponent_family="p=q")
    assert seed_sequence(scenario_from_dict(e)).spawn_key != a.spawn_key
    assert RayFitting(scenario_from_dict(e).shape_fitting, [], [], seed=0).safety.exponent_family == "p=q"
    e["shape_fitting"].update(exponent_family="free")
    with pytest.raises(ScenarioError, match=r"shape_fitting\.exponent_family = 'free'"):
        scenario_from_dict(e)
    # a tower seen by a track moving at 10 m/s: the aircraft prior (the rays moved with that velocity)
    lidar = Lidar(preset("lw20c_lidar_thesis", noise=False))
    rf = RayFitting(sf, [lidar], [], seed=0)
    lo, hi = np.array([-3.0, 47.0, 0.0]), np.array([3.0, 53.0, 120.0])
    _, t_end = _lidar_sweeps(rf, lidar, lambda o, u: _box_hit(o, u, lo, hi), 10, 11)
    fit = rf.fit_tick(t_end, [_track(1, [0.0, 48.0, 100.0], [10.0, 0.0, 0.0], 0.1, t_end)],
                      np.array([0.0, 20.0 * t_end, 100.0]))[1]
    assert fit.prior_class == "moving" and max(a.size_m for a in fit.safe.axes) <= 5.0 + 1e-6


def test_a_ball_cut_off_centre_by_one_scan_plane_is_held_by_the_planners_sphere():
    """A level scan plane 1.3 m off a 1.8 m ball's centre gives the same rays whether the ball lies above or
    below it: no shape from these rays can know which, and the safe shape need not hold both (coverage 0.80
    of each here; 0.07 and 0.96 before a sweep's silhouette gaps counted its moving origin).
    Its vertical is bounded only by the prior and runs across the rays, so the planner's sphere holds the
    shape and its mirror image across the hits: both balls (before, the shape's bounding sphere: 34 % of
    the ball above)."""
    lidar = Lidar(preset("lw20c_lidar_thesis", noise=False))
    fits, balls = [], []
    for dz in (1.3, -1.3):
        rf = RayFitting(ShapeFittingConfig(fitter="rays", max_semi_axis_stationary_m=5.0), [lidar], [], seed=1)
        centre = np.array([0.0, 35.0, 100.0 + dz])
        _, t_end = _lidar_sweeps(rf, lidar, lambda o, u, c=centre: _sphere_hit(o, u, c, 1.8), 25, 66)
        fits.append(rf.fit_tick(t_end, [_track(1, [0.0, 34.0, 100.0], [0.0, 0.0, 0.0], 0.1, t_end)],
                                np.array([0.0, 20.0 * t_end, 100.0]))[1])
        balls.append(sample_interior(Superellipsoid(1.8, 1.8, 1.8, 1.0, 1.0, 1.0, tuple(centre)), 4000,
                                     np.random.default_rng(0)))
    a, b = fits
    assert a.shape == b.shape and np.array_equal(a.center_m, b.center_m)       # the same rays, the same fit
    assert a.mirrored == (2,) and a.safe.axes[2].source == "prior"
    for ball in balls:
        assert np.all(np.linalg.norm(ball - a.center_m, axis=1) <= a.bounding_radius_m)


def test_with_the_rays_fitter_every_laser_tick_reaches_the_miss_sink():
    """With ``fitter = "rays"`` the laser group has a miss sink, and its quiet test gives the compiled loop's
    empty ticks to it (``miss_rows``): each tick of each laser is a hit or a miss the fitter keeps, and most
    of them never reach Python. With ``"points"`` the quiet test has no sink's rows (the points flight as
    before)."""
    from uavsim.encounter.closed_loop import build

    base = scenario_to_dict(load_scenario(SCEN / "standard.toml"))
    base["duration_s"] = 2.0
    ticks = {}
    for fitter in ("points", "rays"):
        d = copy.deepcopy(base)
        d["shape_fitting"]["fitter"] = fitter
        world, runner, loop, _ = build(scenario_from_dict(d), record=False)
        group = next(h for h in loop.hooks if type(h).__name__ == "LaserGroupHook")
        cb = next(h.callback for h in runner._hooks if h.name == group.name)
        ticks[fitter] = ("miss_rows" in cb.quiet_test, group)
        if fitter == "rays":
            assert group.miss_sink is not None
            sink, got = group.miss_sink, []

            def counting(sid, t, o, dd, sink=sink, got=got):
                got.append(len(t))
                sink(sid, t, o, dd)

            block_sink = group.miss_block_sink

            def counting_blocks(ids, rows, block_sink=block_sink, got=got):
                got.append(len(rows) * len(ids))
                block_sink(ids, rows)

            group.miss_sink, group.miss_block_sink = counting, counting_blocks
            runner.run()
            n_cast = sum(h.n_measurements for h in group.hooks)
            assert n_cast >= len(group.hooks) * int(2.0 * group.hooks[0].sensor.config.rate_hz) - 2
            assert sum(got) == n_cast   # nothing within the lasers' reach in the first 2 s: every tick a miss
            buf = getattr(runner, "_loop_buffers", None)
            if buf is not None:   # (the compiled loop: on unless UAVSIM_LOOP=python)
                from uavsim.flight.loop_kernel import Slot
                assert buf.st[Slot.L_SKIPPED] > 0.5 * n_cast / len(group.hooks)
    assert ticks["rays"][0] and not ticks["points"][0]


# ---------------------------------------------------------------- a velocity the rays can credit
BALL_V = np.array([-4.0, -3.0, 0.0])   # the ball's own velocity [m/s] (an intruder, not a structure)


def _young_wrong_track_fit(v_error, age_s, with_good=False, delay_s=0.0):
    """1.2 s of thesis-lidar sweeps on a 2 m ball moving at ``BALL_V`` (from (0, 40, 100.5) at t = 0), the
    aircraft flying +y at 20 m/s; fitted ``delay_s`` after the last sweep with a track ``age_s`` old whose
    velocity is ``v_error`` off (filter std 0.3 m/s) and, ``with_good``, an old track (6 s, std 0.5 m/s) with
    the right velocity. Returns the fits made and points uniform in the ball at the fit time."""
    lidar = Lidar(preset("lw20c_lidar_thesis", noise=False))
    rf = RayFitting(ShapeFittingConfig(fitter="rays"), [lidar], [], seed=2)
    c0 = np.array([0.0, 40.0, 100.5])
    _, t_last = _lidar_sweeps(rf, lidar, lambda o, u: _sphere_hit(o, u, c0 + BALL_V * (o[1] / 20.0), 2.0), 60, 0,
                              pitch_deg=2.0)
    t_fit = t_last + delay_s
    centre = c0 + BALL_V * t_fit
    tracks = [_track(1, centre + [0.0, -1.8, 0.0], BALL_V + v_error, 0.3, t_fit)]
    tracks[0].age_s = age_s
    if with_good:
        tracks.append(_track(2, centre + [0.3, -1.9, 0.2], BALL_V, 0.5, t_fit))
        tracks[1].age_s = 6.0
    made = rf.fit_tick(t_fit, tracks, np.array([0.0, 20.0 * t_fit, 100.0]))
    ball = sample_interior(Superellipsoid(2.0, 2.0, 2.0, 1.0, 1.0, 1.0, tuple(centre)), 4000, np.random.default_rng(0))
    return made, ball, centre


def _sphere_share(fit, pts):
    return float(np.mean(np.linalg.norm(pts - fit.center_m, axis=1) <= fit.bounding_radius_m))


def test_credible_sigma_v_is_the_filters_std_or_the_sliding_bound():
    """A point filter on an extended obstacle follows a return sliding over its surface: over the track's age its
    velocity can be off by the obstacle's extent / age, whatever its covariance says (closed form)."""
    from uavsim.encounter.ray_fitting import credible_sigma_v

    assert credible_sigma_v(0.3, 0.25, 10.0) == 40.0
    assert credible_sigma_v(0.3, 100.0, 10.0) == 0.3
    assert credible_sigma_v(0.3, math.inf, 10.0) == 0.3
    assert credible_sigma_v(2.0, 10.0, 10.0) == 2.0


def test_a_young_track_with_a_wrong_velocity_gives_a_sphere_that_holds_the_ball():
    """The fit 0.5 s after the last sweep (the sensor looks away), by a track 0.25 s old whose velocity is
    8.5 m/s off (its filter says 0.3 m/s: the loop's young laser and lidar tracks were 10-40 sigma off).
    Main moved every ray of its 1.7 s window (0.5 m / 0.3 m/s) with it: the hits lie 4-6 m off the
    ball and the planner's sphere held 0.26 of it. Now its velocity is taken with std 10 m / 0.25 s (40 m/s):
    no ray lies within that window (12.5 ms), so the fit takes the newest ``min_points`` hits of the track's
    own window, and the planner's sphere carries their motion error (std x age) beyond 0.5 m."""
    import uavsim.encounter.ray_fitting as rfm

    made, ball, _ = _young_wrong_track_fit(np.array([6.0, 0.0, 6.0]), 0.25, delay_s=0.5)
    fit = made[1]
    assert _sphere_share(fit, ball) >= 0.95
    assert fit.n_hits == 20 and fit.motion_m >= rfm.MOTION_K * (40.0 * 0.5 - 0.5) - 1e-9
    assert fit.bounding_radius_m <= 200.0


def test_the_hits_are_moved_with_the_most_credible_velocity_near_them():
    """The same ball and the same young track (6 m/s off in x and z), fitted right after the last sweep, with an
    old track beside it (6 s, the right velocity, filter std 0.5 m/s). Main took the tracks in order of their
    filter std, the young one (0.3) first, and moved every ray with its velocity: 21 % of the hits off the ball,
    the shape holding 0.46 of it (its sphere 0.95, just). Now the old track's velocity is the more credible
    (0.5 against 40 m/s): both tracks get its fit, whose hits lie on the ball and whose sphere holds it."""
    made, ball, centre = _young_wrong_track_fit(np.array([6.0, 0.0, 6.0]), 0.25, with_good=True)
    assert set(made) == {1, 2} and made[1] is made[2]
    fit = made[2]
    # the fit says whose velocity moved its rays: the planner's one obstacle for both tracks moves with it
    assert fit.track_id == 2 and np.array_equal(fit.velocity_mps, BALL_V)
    d = np.linalg.norm(fit.hits_m - centre, axis=1) - 2.0
    assert float(np.mean(d <= 3.0 * fit.range_sigma_m + 0.3)) >= 0.95
    assert _sphere_share(fit, ball) >= 0.95 and float(np.mean(fit.shape.contains(ball))) >= 0.9


def test_enclosing_sphere_closed_form():
    from uavsim.encounter.ray_fitting import enclosing_sphere

    c, r = enclosing_sphere(np.zeros(3), 1.0, np.array([4.0, 0.0, 0.0]), 1.0)
    assert np.allclose(c, [2.0, 0.0, 0.0]) and r == pytest.approx(3.0)
    c, r = enclosing_sphere(np.zeros(3), 5.0, np.array([1.0, 0.0, 0.0]), 1.0)   # one holds the other
    assert np.allclose(c, 0.0) and r == 5.0
    c, r = enclosing_sphere(np.zeros(3), 1.0, np.array([0.0, 3.0, 0.0]), 10.0)
    assert np.allclose(c, [0.0, 3.0, 0.0]) and r == 10.0


def test_the_planners_sphere_holds_a_prior_bounded_shape_wherever_it_would_still_hold_the_hits():
    """A 2 x 1 x 3 m boxy shape centred on a level band of hits (z = 100), seen from the south, its height
    bounded by the prior only: the obstacle may lie anywhere whose centre is within 3 m of the band, up to
    6 m above or below it. The sphere is centred on the band with radius R + 3 (R the shape's bounding
    radius), and holds the shape at each such height (sampled); the shape's own bounding sphere (what main
    gave a shape grown symmetric about its hits) lets the highest and lowest placements out. Its depth along
    the view is not mirrored."""
    from sensors.shapes.safe_fit import AxisBound
    from uavsim.encounter.ray_fitting import planner_sphere

    shape = Superellipsoid(2.0, 1.0, 3.0, 6.0, 6.0, 6.0, center_m=(0.0, 30.0, 100.0))
    axes = (AxisBound("observed", 2.0, 0.01, "data"), AxisBound("bounded", 1.0, 1.0, "prior"),
            AxisBound("bounded", 3.0, 1.0, "prior"))
    hits = np.column_stack([np.linspace(-2.0, 2.0, 21), np.full(21, 29.0), np.full(21, 100.0)])
    centre, radius, mirrored = planner_sphere(shape, axes, hits, np.array([0.0, 0.0, 100.0]))
    assert mirrored == (2,) and np.allclose(centre, [0.0, 30.0, 100.0])
    assert radius == pytest.approx(shape.bounding_radius_m + 3.0)
    pts = sample_interior(shape, 4000, np.random.default_rng(0)) - np.asarray(shape.center_m)
    for dz in np.linspace(-3.0, 3.0, 7):
        moved = pts + np.asarray(shape.center_m) + [0.0, 0.0, dz]
        assert np.all(np.linalg.norm(moved - centre, axis=1) <= radius + 1e-9)
    top = pts + np.asarray(shape.center_m) + [0.0, 0.0, 3.0]
    assert np.mean(np.linalg.norm(top - centre, axis=1) <= shape.bounding_radius_m) < 0.9


def test_a_structure_whose_large_prior_fit_is_refused_keeps_a_sphere_holding_both(monkeypatch):
    """The tower of ``test_a_structure_gets_the_structures_size_prior`` with the structures' fit refused (its
    ``holds`` share forced to 0: in the loop the 60 m fit of the standard scenario's tower held less than
    ``HOLDS_MIN`` of the 5 m one, three times). Main then gave the planner the 5 m fit's sphere, which holds
    0.65 of the tower's band around the scan plane. Now the shape stays the 5 m fit's, and the planner's sphere
    is the one holding both fits' spheres ("either"): the band and >= 95 % of the whole tower."""
    import uavsim.encounter.ray_fitting as rfm

    monkeypatch.setattr(rfm, "holds", lambda *a, **k: 0.0)
    lidar = Lidar(preset("lw20c_lidar_thesis", noise=False))
    lo, hi = np.array([-3.0, 47.0, 0.0]), np.array([3.0, 53.0, 120.0])
    whole = np.random.default_rng(1).uniform(lo, hi, (20000, 3))
    band = whole[np.abs(whole[:, 2] - 100.0) <= 15.0]
    rf = RayFitting(ShapeFittingConfig(fitter="rays"), [lidar], [], seed=0)
    _, t_end = _lidar_sweeps(rf, lidar, lambda o, u: _box_hit(o, u, lo, hi), 25, 11)
    fit = rf.fit_tick(t_end, [_track(1, [0.0, 48.0, 100.0], [0.3, 0.0, 0.0], 0.1, t_end)],
                      np.array([0.0, 20.0 * t_end, 100.0]))[1]
    assert fit.prior_class == "either" and fit.safe.axes[2].source == "prior" and fit.safe.axes[2].size_m < 5.5
    assert _sphere_share(fit, band) == 1.0 and _sphere_share(fit, whole) >= 0.95
