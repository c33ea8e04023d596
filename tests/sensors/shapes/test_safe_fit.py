"""fit_rays: safe fits from rays as cast (misses as constraints, per-axis observability), analytic cases."""

import math

import numpy as np
import pytest

from sensors.shapes.fit_config import FitConfig
from sensors.shapes.rays import RaySet, border_silhouette, ray_penetration_m
from sensors.shapes.safe_fit import OnlineRayFitter, SafetyConfig, _silhouette_rows, fit_rays
from sensors.shapes.scoring import score_shapes
from sensors.shapes.synthetic import cast_beams
from uavsim.world.superellipsoid import Superellipsoid


def _truth(a, b, c, p=4.0, r=4.0, yaw=0.0):
    return Superellipsoid(a, b, c, p, p, r, center_m=(0.0, 0.0, 100.0), yaw_rad=yaw)


def _unit(v):
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.mark.parametrize("samples", [64, 0])
def test_penetration_bounds_the_depth_through_a_box_and_is_zero_outside(samples):
    # a ray along x at height z through a (nearly) box 4 x 4 x 2 m: its true depth is c - |z|; the
    # supporting-plane depth is an upper bound, tight near the surface (where the tolerance test is)
    box = _truth(2.0, 2.0, 1.0, p=40.0, r=40.0)
    o = np.array([[-50.0, 0.0, 100.0 + z] for z in (0.0, 0.5, 0.9, 1.2)])
    d = np.tile([1.0, 0.0, 0.0], (4, 1))
    pen = ray_penetration_m(box.center_m, 0.0, box.sizes_m, box.exponents, o, d, np.full(4, 200.0), samples=samples)
    assert pen[0] >= 1.0 and pen[1] >= 0.5
    assert 0.1 - 1e-3 <= pen[2] <= 0.2
    assert pen[3] == 0.0
    # a segment that ends before the shape does not enter it
    assert ray_penetration_m(box.center_m, 0.0, box.sizes_m, box.exponents, o[:1], d[:1], [47.0])[0] == 0.0


def test_exact_hits_and_misses_give_a_fit_that_contains_the_obstacle():
    truth = _truth(2.0, 1.5, 2.5, p=3.0, r=5.0, yaw=0.6)
    origin = np.array([-60.0, -5.0, 104.0])
    d, r = cast_beams(truth, origin, 250, 0.0, np.random.default_rng(3), "azel", 1.0)
    fit = fit_rays(origin, d, r, 200.0, FitConfig(range_sigma_m=0.02), SafetyConfig(max_semi_axis_m=5.0))
    s = score_shapes(truth, fit.shape, 20000, 1)
    assert s.coverage > 0.99
    assert score_shapes(truth, fit.estimate, 20000, 1).iou > 0.9
    assert all(a.status == "observed" for a in fit.axes)  # two faces, top and bottom silhouettes
    # the true surface's points are inside the safe shape
    surf = truth.to_world(truth.surface_points_local(_unit(np.random.default_rng(0).normal(size=(500, 3)))))
    # (within the miss tolerance: a true edge may touch the next miss ray, so the safe edge cannot go beyond)
    inner = np.asarray(truth.center_m) + 0.98 * (surf - np.asarray(truth.center_m))
    assert np.mean(fit.shape.contains(inner)) > 0.99


def test_miss_rays_are_respected_within_three_sigma():
    truth = _truth(1.0, 2.5, 2.0, p=6.0, r=6.0, yaw=0.3)
    origin = np.array([-60.0, 10.0, 95.0])
    sigma = 0.07
    d, r = cast_beams(truth, origin, 200, sigma, np.random.default_rng(5), "gnomonic", 2.0)
    fit = fit_rays(origin, d, r, 200.0, FitConfig(range_sigma_m=sigma), SafetyConfig(max_semi_axis_m=5.0))
    miss = ~np.isfinite(r)
    sh = fit.shape
    pen = ray_penetration_m(sh.center_m, sh.yaw_rad, sh.sizes_m, sh.exponents, np.broadcast_to(origin, d[miss].shape),
                            d[miss], np.full(int(miss.sum()), 200.0), samples=200, refine=16)
    assert np.max(pen) <= 3.0 * sigma
    assert fit.max_penetration_m <= 3.0 * sigma
    assert fit.n_misses == int(miss.sum()) > 100


def test_frontal_deep_box_depth_is_bounded_by_the_prior_or_unbounded():
    truth = _truth(4.0, 1.0, 1.5, p=6.0, r=6.0)  # 8 m deep, 2 m wide, seen end-on
    origin = np.array([-60.0, 0.0, 100.0])
    d, r = cast_beams(truth, origin, 200, 0.07, np.random.default_rng(2), "azel", 1.0)
    cfg = FitConfig(range_sigma_m=0.07)
    with_prior = fit_rays(origin, d, r, 200.0, cfg, SafetyConfig(max_semi_axis_m=5.0))
    depth = [a for a in with_prior.axes if a.status != "observed"]
    assert len(depth) == 1 and depth[0].status == "bounded" and depth[0].source == "prior"
    assert depth[0].size_m == pytest.approx(5.0)
    assert score_shapes(truth, with_prior.shape, 20000, 0).coverage > 0.95
    # the near face stays where the hits put it
    hits = origin + d[np.isfinite(r)] * r[np.isfinite(r), None]
    face = hits.mean(axis=0)
    assert not with_prior.shape.contains(face - [0.4, 0.0, 0.0]) and with_prior.shape.contains(face + [0.4, 0.0, 0.0])
    without = fit_rays(origin, d, r, 200.0, cfg, SafetyConfig())
    st = [a.status for a in without.axes]
    assert st.count("unbounded") == 1 and st.count("observed") == 2
    assert max(without.shape.sizes_m) == pytest.approx(cfg.size_bounds_m[1])


def test_free_space_seen_from_above_bounds_a_hidden_depth():
    # from 15 deg above, the rays passing over the top limit how deep the box can be
    truth = _truth(1.0, 1.5, 1.0, p=6.0, r=6.0)
    origin = np.array([-60.0 * math.cos(math.radians(15)), 0.0, 100.0 + 60.0 * math.sin(math.radians(15))])
    d, r = cast_beams(truth, origin, 200, 0.07, np.random.default_rng(4), "azel", 1.0)
    fit = fit_rays(origin, d, r, 200.0, FitConfig(range_sigma_m=0.07), SafetyConfig(max_semi_axis_m=5.0))
    assert score_shapes(truth, fit.shape, 20000, 0).coverage > 0.95
    assert max(a.size_m for a in fit.axes) < 2.5  # not grown to the 5 m prior


def test_border_silhouette_takes_each_gap_as_cast():
    truth = _truth(2.0, 2.0, 2.0)
    origin = np.array([-60.0, 0.0, 100.0])
    d, r = cast_beams(truth, origin, 200, 0.0, np.random.default_rng(0), "azel", 2.0)
    rays = RaySet.build(origin, d, r, 200.0)
    (so, sd, ss), near = border_silhouette(rays, 0.01)
    # elevation gaps are twice the azimuth gaps: two clusters of silhouette sigma
    up, side = np.abs(sd[:, 2]) > 3.0 * np.abs(sd[:, 1]), np.abs(sd[:, 1]) > 3.0 * np.abs(sd[:, 2])
    assert np.sum(up) >= 4 and np.sum(side) >= 4
    assert np.median(ss[up]) == pytest.approx(2.0 * np.median(ss[side]), rel=0.25)
    assert len(near[0]) >= len(so) // 2


def test_online_fitter_second_view_tightens_a_hidden_depth():
    truth = _truth(2.5, 1.0, 1.5, p=5.0, r=5.0)
    rng = np.random.default_rng(7)
    f = OnlineRayFitter(200.0, FitConfig(range_sigma_m=0.07), SafetyConfig(max_semi_axis_m=5.0))
    o1 = np.array([-60.0, 0.0, 100.0])
    first = f.add_scan(o1, *cast_beams(truth, o1, 200, 0.07, rng, "azel", 1.0))
    o2 = 60.0 * np.array([-math.cos(math.radians(35)), math.sin(math.radians(35)), 0.0]) + [0, 0, 100.0]
    second = f.add_scan(o2, *cast_beams(truth, o2, 200, 0.07, rng, "azel", 1.0))
    v1 = score_shapes(truth, first.shape, 20000, 0)
    v2 = score_shapes(truth, second.shape, 20000, 0)
    assert v1.coverage > 0.95 and v2.coverage > 0.95
    assert v2.volume_ratio < v1.volume_ratio
    assert all(a.status == "observed" for a in second.axes)


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match="fit_rays.ranges"):
        fit_rays(np.zeros(3), np.ones((4, 3)), np.ones(3), 100.0)
    with pytest.raises(ValueError, match="max_range_m"):
        fit_rays(np.zeros(3), np.ones((4, 3)), np.ones(4), -1.0)
    with pytest.raises(ValueError, match="need at least 5"):
        fit_rays(np.zeros(3), np.ones((6, 3)), [1.0, 1.0, np.nan, np.nan, np.nan, np.nan], 100.0)
    with pytest.raises(ValueError, match="SafetyConfig.max_semi_axis_m"):
        SafetyConfig(max_semi_axis_m=0.0)
    with pytest.raises(ValueError, match="cast_beams.pattern"):
        cast_beams(_truth(1, 1, 1), np.zeros(3), 10, 0.0, np.random.default_rng(0), "spiral")


def test_same_rays_same_fit():
    truth = _truth(1.5, 1.0, 2.0, yaw=0.4)
    origin = np.array([-60.0, 3.0, 101.0])
    d, r = cast_beams(truth, origin, 150, 0.1, np.random.default_rng(9), "gnomonic", 1.0)
    a = fit_rays(origin, d, r, 200.0, FitConfig(range_sigma_m=0.1), SafetyConfig(max_semi_axis_m=5.0), seed=3)
    b = fit_rays(origin, d, r, 200.0, FitConfig(range_sigma_m=0.1), SafetyConfig(max_semi_axis_m=5.0), seed=3)
    assert a.shape == b.shape and a.axes == b.axes


@pytest.mark.parametrize("sigma", [0.07, 0.2])
def test_a_narrow_boxy_face_seen_end_on_is_covered_whatever_class_is_chosen(sigma):
    # the case: a 5.1 x 1.2 m boxy footprint seen on its narrow face (the old fit called it round,
    # its curvature "fixed" the depth: coverage 0.025)
    truth = _truth(2.55, 0.6, 1.5, p=3.5, r=3.5)
    origin = np.array([-60.0, 0.0, 101.0])
    d, r = cast_beams(truth, origin, 200, sigma, np.random.default_rng(11), "azel", 2.0)
    fit = fit_rays(origin, d, r, 200.0, FitConfig(range_sigma_m=sigma), SafetyConfig(max_semi_axis_m=5.0))
    assert score_shapes(truth, fit.shape, 20000, 0).coverage > 0.95
    depth_axis = int(np.argmax(np.abs(fit.shape.rotation.T @ np.array([1.0, 0.0, 0.0]))[:2]))
    assert fit.axes[depth_axis].status == "bounded"


def test_an_estimate_free_space_refutes_is_replaced_by_the_box_of_the_hits():
    # a 9 m x 1 m bar seen from 35 deg above, and a wrong estimate of it: a 4.5 m disc (the study's failure
    # case). No shrink of the disc clears the misses beside the bar; the hits' box in the bar's principal
    # axis does, and holds the hits
    from sensors.shapes.rays import RaySet
    from sensors.shapes.safe_steps import _Constraints, _hits_box

    truth = _truth(4.5, 0.5, 0.9, p=6.0, r=6.0, yaw=0.5)
    origin = np.array([-49.0, 2.0, 135.0])
    sigma = 0.07
    d, r = cast_beams(truth, origin, 200, sigma, np.random.default_rng(1), "azel", 1.0)
    rays = RaySet.build(origin, d, r, 200.0)
    cons = _Constraints(rays, sigma, 3.0 * sigma)
    centre = np.array(truth.center_m)
    disc = (np.array([4.5, 4.5, 0.9]), np.array([1.0, 1.0, 6.0]))
    assert cons.depth(centre, 0.0, *disc) > 3.0 * sigma
    assert cons.depth(centre, 0.0, 0.6 * disc[0], disc[1]) > 3.0 * sigma
    view = origin - centre
    box = _hits_box(cons, rays.points, centre, 0.0, disc[1], view, 1.0)
    assert box is not None
    c, yaw, sizes, exps = box
    assert cons.depth(c, yaw, sizes, exps) <= 0.85 * 3.0 * sigma
    assert abs(math.remainder(yaw - 0.5, math.pi)) < math.radians(5)  # the bar's own axis
    grown = Superellipsoid(*(1.3 * sizes), exps[0], exps[1], exps[2], center_m=tuple(c), yaw_rad=yaw)
    assert np.mean(grown.contains(rays.points)) > 0.9


def test_more_cold_starts_never_raise_the_free_class_cost():
    from sensors.shapes.fitting import fit_superellipsoid

    truth = _truth(0.7, 2.8, 0.6, p=5.0, r=3.0, yaw=0.9)
    origin = np.array([-45.0, 40.0, 108.0])
    d, r = cast_beams(truth, origin, 200, 0.2, np.random.default_rng(8), "gnomonic", 2.0)
    h = np.isfinite(r)
    pts = origin + d[h] * r[h, None]
    cfg = FitConfig(range_sigma_m=0.2)
    one = fit_superellipsoid(pts, origin, cfg, estimate_only=True, misses=(np.tile(origin, (int((~h).sum()), 1)),
                             d[~h], np.full(int((~h).sum()), 200.0)))
    more = fit_superellipsoid(pts, origin, cfg, estimate_only=True, extra_starts=3,
                              misses=(np.tile(origin, (int((~h).sum()), 1)), d[~h], np.full(int((~h).sum()), 200.0)))
    assert not one.round_section and not more.round_section  # (both keep the free class here)
    assert more.cost <= one.cost + 1e-12
    # the point-cloud path (no extra starts) is untouched by the option's default
    a = fit_superellipsoid(pts, origin, cfg)
    b = fit_superellipsoid(pts, origin, cfg, extra_starts=0)
    assert a.shape == b.shape and a.cost == b.cost


def test_a_top_face_seen_at_a_grazing_angle_gets_its_depth_margin_along_the_rays():
    # a boxy 4.4 x 3.2 x 2.5 m obstacle seen nearly frontally from 13 deg below (2:1 az/el grid, sigma 0.2):
    # its bottom face makes the depth "observed", but the bottom face's back edge lies anywhere in a gap that
    # is gap / sin(13 deg) long along the depth; with the gap taken across the rays only, 2 of these 6
    # seeds covered less than 0.95 (0.89, 0.945)
    truth = Superellipsoid(2.2, 1.6, 1.25, 6.0, 6.0, 6.0, center_m=(0.0, 0.0, 100.0), yaw_rad=0.3)
    el, az = math.radians(-13.0), 0.3 + math.radians(1.0)
    origin = np.array(truth.center_m) + 60 * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az),
                                                       math.sin(el)])
    for seed in range(6):
        d, r = cast_beams(truth, origin, 200, 0.2, np.random.default_rng(seed), "azel", 2.0)
        fit = fit_rays(origin, d, r, 200.0, FitConfig(range_sigma_m=0.2), SafetyConfig(max_semi_axis_m=5.0))
        assert score_shapes(truth, fit.shape, 20000, 0).coverage > 0.95, seed
        assert fit.max_penetration_m <= 3.0 * 0.2


def test_new_safety_settings_name_the_field_on_bad_input():
    with pytest.raises(ValueError, match="SafetyConfig.min_sin_gap"):
        SafetyConfig(min_sin_gap=0.0)
    with pytest.raises(ValueError, match="SafetyConfig.extra_cold_starts"):
        SafetyConfig(extra_cold_starts=4)
    with pytest.raises(ValueError, match="SafetyConfig.silhouette_correlation"):
        SafetyConfig(silhouette_correlation=1.5)
    with pytest.raises(ValueError, match="SafetyConfig.cold_hit_residual"):
        SafetyConfig(cold_hit_residual="along")
    with pytest.raises(ValueError, match="SafetyConfig.exponent_family = 'q'"):
        SafetyConfig(exponent_family="q")


def test_a_q_apart_fit_a_miss_enters_deeper_is_not_chosen_whatever_its_evidence(monkeypatch):
    # the family choice may not make an estimate less safe: with every q-apart shape reported as entered by
    # a miss (10 tolerances deep), the p = q fit is kept although the BIC favours q apart
    import sensors.shapes.safe_family as fam

    truth, origin, d, r = _two_faces(2.0, 7.0, 0)
    cfg, saf = FitConfig(range_sigma_m=0.07), SafetyConfig(max_semi_axis_m=5.0)
    free = fit_rays(origin, d, r, 200.0, cfg, saf, seed=3)
    assert free.estimate.q != free.estimate.p
    real = fam._entry
    monkeypatch.setattr(fam, "_entry", lambda cons, sh: 10.0 * cons.tol if sh.q != sh.p else real(cons, sh))
    kept = fit_rays(origin, d, r, 200.0, cfg, saf, seed=3)
    tied = fit_rays(origin, d, r, 200.0, cfg, SafetyConfig(max_semi_axis_m=5.0, exponent_family="p=q"), seed=3)
    assert kept.fit.family_evidence == free.fit.family_evidence > 0.0
    assert kept.estimate == tied.estimate and kept.shape == tied.shape


def test_quarter_turned_yaws_swap_the_faces_and_half_turns_do_not():
    from sensors.shapes.safe_steps import _quarter_turned

    for a, b, want in ((0.0, 0.0, False), (math.pi / 2, 0.0, True), (math.pi, 0.0, False), (0.3 + math.pi / 2, 0.3, True),
                       (-math.pi / 2 + 0.1, 0.0, True), (math.pi / 4 - 0.01, 0.0, False), (3.0, -0.1, False)):
        assert _quarter_turned(a, b) == want and _quarter_turned(b, a) == want


def _two_faces(p, q, seed):
    """An oblique view (45 deg off both faces, 3 deg above) of a 3 x 2.5 x 3.5 m block, the ~200-hit az/el grid."""
    truth = Superellipsoid(3.0, 2.5, 3.5, p, q, 4.0, center_m=(20.0, -10.0, 100.0), yaw_rad=0.4)
    origin = np.asarray(truth.center_m) + 60.0 * np.array([math.cos(1.2), math.sin(1.2), 0.05])
    d, r = cast_beams(truth, origin, 200, 0.07, np.random.default_rng(seed), "azel", 1.0)
    return truth, origin, d, r


@pytest.mark.parametrize("seed", [0, 1])
def test_exponent_family_is_chosen_by_bic_and_kept_by_the_warm_refit(seed):
    # eq. 4.40's q is fitted apart from p only where the data pay for it: a block with a round x face
    # (p = 2) and a boxy y face (q = 7) takes q apart, a p = q = 4 block keeps p = q. The evidence is
    # the cost drop minus ln(N) / 2 (BIC, one parameter), on the same rows as the p = q fit.
    cfg, saf = FitConfig(range_sigma_m=0.07), SafetyConfig(max_semi_axis_m=5.0)
    for (p, q), apart in (((2.0, 7.0), True), ((4.0, 4.0), False)):
        truth, origin, d, r = _two_faces(p, q, seed)
        tied = fit_rays(origin, d, r, 200.0, cfg, SafetyConfig(max_semi_axis_m=5.0, exponent_family="p=q"), seed=3)
        chosen = fit_rays(origin, d, r, 200.0, cfg, saf, seed=3)
        assert (chosen.estimate.q != chosen.estimate.p) == apart
        assert tied.estimate.q == tied.estimate.p and math.isnan(tied.fit.family_evidence)
        drop = tied.fit.cost - (chosen.fit.cost if apart else tied.fit.cost)
        if apart:
            assert chosen.fit.family_evidence == pytest.approx(drop - 0.5 * math.log(chosen.fit.n_points), abs=1e-9)
            assert abs(chosen.estimate.q - chosen.estimate.p) > 2.0   # (or the same block turned 90 deg: p, q swapped)
            assert chosen.fit.cost <= tied.fit.cost   # nested models, started from the p = q fit
            cov = chosen.fit.covariance_data
            assert len(cov) == 10   # the margins use q's own std (index 9), p's (7) and r's (8)
            for k, e_est, e_safe in ((7, chosen.estimate.p, chosen.shape.p), (9, chosen.estimate.q, chosen.shape.q)):
                assert e_safe >= min(e_est + 2.0 * math.sqrt(cov[k, k]), 10.0) - 1e-9
            iou = [score_shapes(truth, f.estimate, 20000, 0).iou for f in (tied, chosen)]
            assert iou[1] > iou[0]
        else:
            assert chosen.fit.family_evidence <= 0.0 and chosen.estimate == tied.estimate
        # the warm refit keeps the family the cold fit chose
        online = OnlineRayFitter(200.0, cfg, saf, seed=3)
        online.add_scan(origin, d, r)
        d2, r2 = cast_beams(truth, origin, 200, 0.07, np.random.default_rng(seed + 10), "azel", 1.0)
        warm = online.add_scan(origin, d2, r2)
        assert (warm.estimate.q != warm.estimate.p) == apart
        assert ray_penetration_m(warm.shape.center_m, warm.shape.yaw_rad, warm.shape.sizes_m, warm.shape.exponents,
                                 np.broadcast_to(origin, d2[~np.isfinite(r2)].shape), d2[~np.isfinite(r2)],
                                 np.full(int(np.sum(~np.isfinite(r2))), 200.0)).max() <= 3.0 * 0.07 + 1e-9


def test_silhouette_rows_give_one_edge_the_information_of_one_gap():
    # four rays bracket one edge (side 0) and one another (side 1), each gap's sigma_q 0.1 m: with the
    # offsets fully correlated (rho = 1) side 0's rows sum to the information of one gap, 1 / 0.1^2; with
    # rho = 0 every row keeps its own (the residual is weight x d / sigma: the weight is divided out)
    o, d = np.zeros((5, 3)), np.tile([1.0, 0.0, 0.0], (5, 1))
    sil = (o, d, np.full(5, 0.5), np.array([0, 0, 0, 0, 1]), np.full(5, 0.1))
    for rho, info0 in ((1.0, 100.0), (0.0, 400.0), (0.5, 4.0 / (1.0 + 3.0 * 0.5) * 100.0)):
        _, _, s = _silhouette_rows(sil, rho, 0.5)
        w = 0.5 / s  # residual per metre of signed distance
        assert np.sum(w[:4] ** 2) == pytest.approx(info0)
        assert w[4] ** 2 == pytest.approx(100.0)  # one ray alone: its own gap


def test_border_silhouette_sides_are_the_gaps_grid_directions_without_the_range_floor():
    truth = _truth(2.0, 2.0, 2.0, p=8.0, r=8.0)
    origin = np.array([-60.0, 0.0, 100.0])
    d, r = cast_beams(truth, origin, 200, 0.0, np.random.default_rng(0), "azel", 2.0)
    rays = RaySet.build(origin, d, r, 200.0)
    (so, sd, ss, side, sq), _ = border_silhouette(rays, 1.0, with_sides=True)
    assert np.all(ss == 1.0) and np.all(sq < 0.2)  # floored at the range sigma / the gaps' own
    # each side is one edge of the square silhouette: its rays share their elevation (the edges above and
    # below) or their azimuth (the vertical edges); four sides
    assert len(np.unique(side)) == 4
    flat, upright = [], []
    for k in np.unique(side):
        m = side == k
        assert np.ptp(sd[m, 2]) < 1e-3 or np.ptp(sd[m, 1]) < 1e-3
        (flat if np.ptp(sd[m, 2]) < 1e-3 else upright).append(float(np.median(sq[m])))
    assert len(flat) == 2 and len(upright) == 2
    # the elevation step is twice the azimuth step: so are the gaps above and below
    assert np.mean(flat) == pytest.approx(2.0 * np.mean(upright), rel=0.1)
    (so3, sd3, ss3), _ = border_silhouette(rays, 1.0)
    assert np.array_equal(ss3, ss) and np.array_equal(sd3, sd)  # without sides: as before


def test_side_weighted_silhouette_tightens_the_edges_of_a_noisy_fit():
    # a 1.2 x 4 x 2 m boxy block seen obliquely from 4 deg above at sigma 0.2 m: the hits' noise is twice the
    # beam spacing's quantisation, so the edges are known better from where the beams stopped hitting than
    # from the returns. The silhouette rows weighted by the gap alone (one edge one gap, rho = 1) estimate
    # the narrow width and the height closer than the rows floored at the range sigma (as before this
    # change), in the mean over 8 scans, and give a higher IoU. One start (no extra cold starts): the
    # comparison is of the rows, not of the search.
    truth = Superellipsoid(0.6, 2.0, 1.0, 6.0, 6.0, 6.0, center_m=(0.0, 0.0, 100.0), yaw_rad=0.5)
    origin = np.array([-60.0, 0.0, 104.0])
    cfg = FitConfig(range_sigma_m=0.2)
    err, iou = {}, {}
    for rho in (None, 1.0):
        saf = SafetyConfig(max_semi_axis_m=5.0, silhouette_correlation=rho, cold_hit_residual=None,
                           extra_cold_starts=0)
        e, q = [], []
        for s in range(8):
            d, r = cast_beams(truth, origin, 200, 0.2, np.random.default_rng(s), "azel", 2.0)
            est = fit_rays(origin, d, r, 200.0, cfg, saf).estimate
            e.append([abs(math.log(min(est.a_m, est.b_m) / 0.6)), abs(math.log(est.c_m / 1.0))])
            q.append(score_shapes(truth, est, 20000, 1).iou)
        err[rho], iou[rho] = np.mean(e, axis=0), float(np.mean(q))
    assert np.all(err[1.0] < 0.8 * err[None])
    assert iou[1.0] > iou[None] + 0.03


def test_cold_estimate_is_the_along_beam_fit_unless_the_own_depth_test_finds_the_depth_loose():
    # two faces seen (depth observed): the cold estimate is the along-beam solve, not the fitter's own pipeline
    truth = _truth(2.0, 1.5, 2.5, p=3.0, r=5.0, yaw=0.6)
    origin = np.array([-60.0, -5.0, 104.0])
    cfg = FitConfig(range_sigma_m=0.2)
    d, r = cast_beams(truth, origin, 200, 0.2, np.random.default_rng(3), "azel", 1.0)
    beam = fit_rays(origin, d, r, 200.0, cfg, SafetyConfig(max_semi_axis_m=5.0))
    own = fit_rays(origin, d, r, 200.0, cfg, SafetyConfig(max_semi_axis_m=5.0, cold_hit_residual=None))
    same = fit_rays(origin, d, r, 200.0, cfg, SafetyConfig(max_semi_axis_m=5.0, cold_hit_residual="normal"))
    assert beam.fit.hit_residual == "beam" and not beam.fit.depth_unobserved
    assert beam.estimate != own.estimate
    assert same.estimate == own.estimate  # the config's own residual: nothing extra
    # the narrow boxy face end-on at 0.2 m: the own depth test finds the depth loose, so the
    # estimate is the own pipeline's (the along-beam solve alone fits it 0.33 m deep: coverage 0.82)
    truth = _truth(2.55, 0.6, 1.5, p=3.5, r=3.5)
    origin = np.array([-60.0, 0.0, 101.0])
    d, r = cast_beams(truth, origin, 200, 0.2, np.random.default_rng(11), "azel", 2.0)
    beam = fit_rays(origin, d, r, 200.0, cfg, SafetyConfig(max_semi_axis_m=5.0))
    own = fit_rays(origin, d, r, 200.0, cfg, SafetyConfig(max_semi_axis_m=5.0, cold_hit_residual=None))
    assert beam.fit.depth_unobserved and beam.estimate == own.estimate
    assert beam.axes[1].status == "bounded" and beam.axes[1].source == "prior"


def _ball_scans(centre, radius):
    """Six 1-deg az/el scans of a ball from an aircraft closing on it (the closed loop's rays fitter test)."""
    az, el = np.radians(np.arange(-6.0, 6.01, 1.0)), np.radians(np.arange(-5.0, 5.01, 1.0))
    O, D, R, S = [], [], [], []
    for k, t in enumerate(np.linspace(0.0, 1.0, 6)):
        o = np.array([0.5 * k, 15.0 * t, 100.0 + 0.2 * k])
        for a in az:
            for e in el:
                u = np.array([math.sin(a) * math.cos(e), math.cos(a) * math.cos(e), math.sin(e)])
                oc = o - centre
                b = float(oc @ u)
                disc = b * b - (float(oc @ oc) - radius * radius)
                O.append(o), D.append(u), S.append(k)
                R.append(-b - math.sqrt(disc) if disc >= 0 else math.nan)
    return np.array(O), np.array(D), np.array(R), np.array(S)


def test_a_cold_along_beam_estimate_that_sees_its_hits_from_outside_is_kept():
    """A 2 m ball scanned six times, one grid per scan: the along-beam estimate sits on the returns (its
    hits seen from outside, within the guard) and the safe fit holds the ball. The guard's failure case,
    the same ball with two scans' rays under one scan id (the closed loop's slots), settles 4 m in front
    of its returns: tests/encounter/test_ray_fitting.py fails without the guard."""
    import sensors.shapes.safe_fit as sf
    centre = np.array([0.0, 50.0, 100.0])
    O, D, R, S = _ball_scans(centre, 2.0)
    fit = fit_rays(O, D, R, 100.0, FitConfig(range_sigma_m=0.2), scan_ids=S, seed=3)
    pts = centre + np.random.default_rng(0).uniform(-2.0, 2.0, (20000, 3))
    pts = pts[np.linalg.norm(pts - centre, axis=1) <= 2.0]
    hits = ~np.isnan(R)
    inside = sf._seen_from_inside(fit.estimate, O[hits] + D[hits] * R[hits, None], D[hits], 0.2)
    assert float(np.mean(fit.shape.contains(pts))) >= 0.95 and inside <= sf.SEEN_FROM_INSIDE_MAX
    assert np.linalg.norm(np.asarray(fit.estimate.center_m) - centre) < 0.1


def _face_on(truth, el_deg, off_deg=1.0):
    """A sensor 60 m off ``truth`` along its local x axis (azimuth off by ``off_deg``), ``el_deg`` above."""
    el, az = math.radians(el_deg), truth.yaw_rad + math.radians(off_deg)
    return np.array(truth.center_m) + 60 * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az),
                                                     math.sin(el)])


@pytest.mark.parametrize("sizes, exps, el_deg, pattern, ratio, seeds", [
    ((1.72, 4.33, 1.17), (3.2, 2.9), -16.7, "azel", 2.0, range(3)),
    ((3.26, 4.67, 0.59), (6.7, 4.7), -15.3, "gnomonic", 1.0, range(3, 6)),
])
def test_a_plate_seen_face_on_from_below_keeps_its_face_margins_before_its_depth(sizes, exps, el_deg, pattern, ratio,
                                                                                 seeds):
    # a wide plate seen face-on from 15-17 deg below (sigma 0.2): its bottom face makes the depth "observed", and
    # a depth margin on the far side runs into the misses under the back edge exactly where a lower bottom would:
    # free space cannot give both. The axes across the line of sight (the face's width and height, which the
    # silhouette measures) take their margins first; with the axes in index order (depth first) seed 1 of the
    # first plate covered 0.83 and seed 4 of the second 0.91
    truth = Superellipsoid(*sizes, exps[0], exps[0], exps[1], center_m=(0.0, 0.0, 100.0), yaw_rad=0.3)
    origin = _face_on(truth, el_deg)
    for seed in seeds:
        d, r = cast_beams(truth, origin, 200, 0.2, np.random.default_rng(seed), pattern, ratio)
        fit = fit_rays(origin, d, r, 200.0, FitConfig(range_sigma_m=0.2), SafetyConfig(max_semi_axis_m=5.0))
        assert score_shapes(truth, fit.shape, 20000, 0).coverage >= 0.95, seed
        assert fit.max_penetration_m <= 3.0 * 0.2


def test_margin_order_puts_the_axes_across_the_line_of_sight_first():
    from sensors.shapes.safe_fit import _across_first

    rot = np.eye(3)
    assert _across_first(np.array([60.0, 1.0, -18.0]), rot) == [1, 2, 0]  # face-on along x from below
    assert _across_first(np.array([0.0, -60.0, 5.0]), rot) == [0, 2, 1]
    c, s = math.cos(0.3), math.sin(0.3)
    turned = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    assert _across_first(turned @ np.array([0.0, 60.0, 20.0]), turned) == [0, 2, 1]


def test_an_estimate_too_deep_for_the_free_space_is_thinned_along_the_view_not_across_it():
    # a 9.6 m wide, 1.5 m deep slab seen face-on from 13.6 deg above (gnomonic grid, sigma 0.2): the estimate's
    # depth is too long (the misses over the top face's back edge enter it). Shrinking the estimate about its
    # centre also cut its width and height below the face the rays saw (main: seeds 7 and 12 at azimuth
    # +1.24 deg covered 0.77 and 0.60; with the margins across the view first but that shrink, seeds 4, 5, 6
    # at -1 deg covered 0.44, 0.42, 0.90); the depth along the view alone is thinned first, the seen face kept
    truth = Superellipsoid(0.74, 4.80, 0.93, 7.8, 7.8, 4.9, center_m=(0.0, 0.0, 100.0), yaw_rad=0.3)
    for off, seed in ((1.24, 7), (1.24, 12), (-1.0, 4), (-1.0, 5), (-1.0, 6)):
        origin = _face_on(truth, 13.6, off)
        d, r = cast_beams(truth, origin, 200, 0.2, np.random.default_rng(seed), "gnomonic", 1.0)
        fit = fit_rays(origin, d, r, 200.0, FitConfig(range_sigma_m=0.2), SafetyConfig(max_semi_axis_m=5.0))
        assert score_shapes(truth, fit.shape, 20000, 0).coverage >= 0.95, (off, seed)
        assert fit.max_penetration_m <= 3.0 * 0.2
        # the width (across the view) is at least the truth's: the seen face was not shrunk
        assert np.max(fit.shape.sizes_m[:2]) >= 4.8, (off, seed)


@pytest.mark.parametrize("sizes, exps, el_deg, sigma, pattern, seeds", [
    # a 4.8 x 1.4 m footprint of elliptic section, 6.3 m tall, seen face-on from 8 and 16 deg above: main covered
    # 0.949, 0.926 (sigma 0.07) and 0.916, 0.918 (sigma 0.2)
    ((0.70, 2.39, 3.17), (1.0, 6.7), 8.0, 0.07, "gnomonic", (4, 5)),
    ((0.70, 2.39, 3.17), (1.0, 6.7), 8.0, 0.2, "gnomonic", (5,)),
    ((0.70, 2.39, 3.17), (1.0, 6.7), 16.0, 0.2, "gnomonic", (1,)),
    # a deep block (depth / width 2.6) seen from 14 deg above: with the face's axes taking their margins whole
    # first and the depth what was left, seeds 7 and 8 covered 0.94 and 0.87 (its depth fitted 1.74 of 2.07 m)
    ((2.07, 0.79, 0.95), (3.9, 2.2), 13.9, 0.2, "gnomonic", (7, 8)),
])
def test_free_space_shares_the_margins_among_the_axes_before_any_takes_all_of_its_own(sizes, exps, el_deg, sigma,
                                                                                       pattern, seeds):
    truth = Superellipsoid(*sizes, exps[0], exps[0], exps[1], center_m=(0.0, 0.0, 100.0), yaw_rad=0.3)
    origin = _face_on(truth, el_deg)
    for seed in seeds:
        d, r = cast_beams(truth, origin, 200, sigma, np.random.default_rng(seed), pattern, 1.0)
        fit = fit_rays(origin, d, r, 200.0, FitConfig(range_sigma_m=sigma), SafetyConfig(max_semi_axis_m=5.0))
        assert score_shapes(truth, fit.shape, 20000, 0).coverage >= 0.95, seed
        assert fit.max_penetration_m <= 3.0 * sigma


def _pitching_band(truth, seed, sigma):
    """Seven level lidar sweeps (0.25 deg in azimuth over +-9 deg) from 40 m, the scan plane pitching
    -1.8 .. 1.8 deg (+- 0.2 deg): a band of +-1.3 m of hits across a face taller than it, misses beside
    the face only (none above or below it)."""
    rng = np.random.default_rng(seed)
    o = np.array([0.0, 0.0, 100.0])
    D, S = [], []
    for k, pitch in enumerate(np.linspace(-1.8, 1.8, 7) + rng.uniform(-0.2, 0.2)):
        e = math.radians(pitch)
        for a in np.radians(np.arange(-9.0, 9.0, 0.25) + rng.uniform(0.0, 0.25)):
            D.append([math.cos(a) * math.cos(e), math.sin(a) * math.cos(e), math.sin(e)])
            S.append(k)
    D = np.array(D)
    O = np.tile(o, (len(D), 1))
    r = truth.intersect_rays(O, D)
    r = np.where(np.isfinite(r), r + rng.normal(0.0, sigma, len(r)), np.nan)
    return O, D, r, np.array(S)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_flat_face_cut_by_a_band_of_hits_without_misses_above_or_below_is_not_observed_vertically(seed):
    """A 6 m wide, 8 m tall plate seen face-on by a pitching scan plane: the band of hits (+-1.3 m) is flat,
    and no ray passes above or below the plate, so its height is hidden (step 2), grown to the prior, and
    the shape holds the plate. On main the band's sigma-0.2 fit called the height "observed" (1.7 m with
    its margin, no miss above or below) and held 0.43 of the plate. Its width, closed by the misses beside
    it, stays observed."""
    truth = Superellipsoid(0.4, 3.0, 4.0, 10.0, 10.0, 10.0, center_m=(40.0, 0.0, 100.0))
    O, D, r, S = _pitching_band(truth, seed, 0.2)
    fit = fit_rays(O, D, r, 100.0, FitConfig(range_sigma_m=0.2), SafetyConfig(max_semi_axis_m=5.0), scan_ids=S,
                   seed=seed)
    assert fit.axes[1].status == "observed"  # the width: misses on both sides
    assert fit.axes[2].status != "observed" and fit.axes[2].size_m >= 4.0
    assert score_shapes(truth, fit.shape, 20000, 1).coverage >= 0.95
    assert fit.max_penetration_m <= 3.0 * 0.2


def test_a_safe_shape_that_lets_its_own_hits_out_is_caught_by_the_final_check(monkeypatch):
    """Step 7: a defect injected into step 3 (the margins return the estimate at 0.6 x, moved 0.5 m
    sideways: a shape that lets most of its returns out). The final check finds the safe shape holding
    less than OWN_HITS_MIN of its own hits (pulled 3 sigma in) and replaces it by the box of it and of
    them: the 2 m ball's hits are held and free space is kept. Without the check (main) the shape is
    returned as built."""
    import sensors.shapes.safe_fit as sf
    real = sf._margins

    def short(*args, **kwargs):
        c, s_, e = real(*args, **kwargs)
        return c + np.array([0.5, 0.0, 0.0]), 0.6 * s_, e

    monkeypatch.setattr(sf, "_margins", short)
    centre = np.array([0.0, 50.0, 100.0])
    O, D, R, S = _ball_scans(centre, 2.0)
    fit = fit_rays(O, D, R, 100.0, FitConfig(range_sigma_m=0.07), scan_ids=S, seed=3)
    hits = ~np.isnan(R)
    pts = O[hits] + D[hits] * R[hits, None]
    c = np.asarray(fit.shape.center_m)
    n = np.linalg.norm(pts - c, axis=1, keepdims=True)
    held = float(np.mean(fit.shape.contains(c + (pts - c) * (1.0 - 3.0 * 0.07 / n))))
    ball = centre + np.random.default_rng(0).uniform(-2.0, 2.0, (20000, 3))
    ball = ball[np.linalg.norm(ball - centre, axis=1) <= 2.0]
    assert held >= 0.9  # sf.OWN_HITS_MIN
    assert fit.max_penetration_m <= 3.0 * 0.07
    assert float(np.mean(fit.shape.contains(ball))) >= 0.95
