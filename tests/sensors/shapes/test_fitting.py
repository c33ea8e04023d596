"""The free-space-aware superellipsoid fitter: recovery, safety on one face, warm start, bad input."""

import math

import numpy as np
import pytest

from sensors.shapes.fitting import FitConfig, OnlineShapeFitter, fit_superellipsoid, signed_distance_local
from sensors.shapes.scoring import score_shapes
from sensors.shapes.synthetic import scan_superellipsoid
from uavsim.world.superellipsoid import Superellipsoid


def _truth_box():
    return Superellipsoid(3.0, 2.5, 3.5, 4, 4, 4, center_m=(200.0, -100.0, 80.0), yaw_rad=0.4)


def _origin(truth, az_from_face_deg, dz=1.0):
    az = truth.yaw_rad + math.radians(az_from_face_deg)
    return np.asarray(truth.center_m) + np.array([60 * math.cos(az), 60 * math.sin(az), dz])


def test_signed_distance_is_exact_on_faces_and_first_order_near_the_surface():
    sizes, exps = np.array([3.0, 2.0, 1.0]), np.array([4.0, 4.0, 4.0])
    x = np.array([[3.2, 0, 0], [0, 1.9, 0], [0, 0, 1.5]])
    assert np.allclose(signed_distance_local(x, sizes, exps), [0.2, -0.1, 0.5], atol=1e-9)
    # an ellipsoid, near its surface: compare to the exact distance along the normal
    s = Superellipsoid(3, 2, 1, 1, 1, 1)
    rng = np.random.default_rng(0)
    n = rng.normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    y = s.surface_points_local(n)
    g = 2 * y / s.sizes_m**2
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    d = rng.uniform(-0.02, 0.02, 200)
    est = signed_distance_local(y + d[:, None] * g, s.sizes_m, s.exponents)
    assert np.allclose(est, d, atol=2e-3)


def test_oblique_view_recovers_the_box():
    truth = _truth_box()
    rng = np.random.default_rng(3)
    origin = _origin(truth, 45.0)
    pts = scan_superellipsoid(truth, origin, 200, 0.07, rng)
    res = fit_superellipsoid(pts, origin, FitConfig(range_sigma_m=0.07))
    sc = score_shapes(truth, res.shape, 20000, 1)
    assert sc.iou > 0.9 and not res.safe_depth_used
    assert res.n_points == len(pts) and res.nfev > 0


def test_one_face_gives_a_safe_shape_and_a_second_view_tightens_it():
    truth = _truth_box()
    rng = np.random.default_rng(4)
    o1 = _origin(truth, 0.0)
    fitter = OnlineShapeFitter(FitConfig(range_sigma_m=0.07), seed=1)
    r1 = fitter.add_scan(scan_superellipsoid(truth, o1, 200, 0.07, rng), o1)
    s1 = score_shapes(truth, r1.shape, 20000, 1)
    assert r1.safe_depth_used
    assert s1.coverage > 0.95 and s1.volume_ratio < 2.0  # covers the obstacle, not inflated
    # the estimate before the safe prior is the one warm starts use
    assert r1.estimate is not None and r1.estimate.volume_m3 < r1.shape.volume_m3
    o2 = _origin(truth, 30.0)
    r2 = fitter.add_scan(scan_superellipsoid(truth, o2, 200, 0.07, rng), o2)
    s2 = score_shapes(truth, r2.shape, 20000, 1)
    assert s2.iou > 0.9 and s2.iou > score_shapes(truth, r1.shape, 20000, 1).iou


def test_circular_cylinder_is_selected_for_round_returns():
    truth = Superellipsoid(2.0, 2.0, 4.0, 1, 1, 10, center_m=(0.0, 0.0, 50.0), yaw_rad=1.0)
    rng = np.random.default_rng(5)
    origin = np.array([60.0, 0.0, 51.0])
    res = fit_superellipsoid(scan_superellipsoid(truth, origin, 200, 0.07, rng), origin,
                             FitConfig(range_sigma_m=0.07))
    assert res.shape.p == pytest.approx(1.0, abs=1e-6)
    assert res.shape.a_m == pytest.approx(res.shape.b_m, rel=0.02)
    assert score_shapes(truth, res.shape, 20000, 1).iou > 0.9


def test_fits_are_deterministic():
    truth = _truth_box()
    pts = scan_superellipsoid(truth, _origin(truth, 40.0), 200, 0.2, np.random.default_rng(9))
    a = fit_superellipsoid(pts, _origin(truth, 40.0), FitConfig(range_sigma_m=0.2))
    b = fit_superellipsoid(pts, _origin(truth, 40.0), FitConfig(range_sigma_m=0.2))
    assert a.shape == b.shape


def test_bad_input_raises():
    with pytest.raises(ValueError, match="non-empty"):
        fit_superellipsoid(np.zeros((0, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="origins"):
        fit_superellipsoid(np.ones((10, 3)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="finite"):
        fit_superellipsoid(np.full((10, 3), np.nan), np.zeros(3))
    with pytest.raises(ValueError, match="FitConfig.range_sigma_m"):
        FitConfig(range_sigma_m=0.0)
    with pytest.raises(ValueError, match="FitConfig.exponent_bounds"):
        FitConfig(exponent_bounds=(0.5, 4.0))


def test_coverage_margin_grows_uncertain_fits_only():
    truth = Superellipsoid(2.0, 2.0, 3.0, 1, 1, 10, center_m=(0.0, 0.0, 50.0))
    origin = np.array([60.0, 0.0, 51.0])
    pts = scan_superellipsoid(truth, origin, 200, 0.2, np.random.default_rng(6))
    plain = fit_superellipsoid(pts, origin, FitConfig(range_sigma_m=0.2, coverage_confidence_sigmas=0.0))
    grown = fit_superellipsoid(pts, origin, FitConfig(range_sigma_m=0.2))
    assert plain.coverage_margin_rel == 0.0 and grown.coverage_margin_rel >= 0.0
    m = max(0.0, 1.65 * grown.volume_std_rel + math.log(0.95))
    assert grown.coverage_margin_rel == pytest.approx(m)
    assert grown.shape.volume_m3 == pytest.approx(plain.shape.volume_m3 * math.exp(m), rel=1e-6)
    assert all(0 < v < 0.5 for v in grown.size_std_rel)


def test_along_beam_residual_is_unbiased_where_the_normal_distance_is_not():
    """At the true shape, returns with range noise along the beam: the mean normal distance of a
    grazing return is sigma^2 (1 - cos^2) kappa / 2 > 0; the along-beam residual's mean is ~0."""
    from sensors.shapes.fitting import beam_distance_local

    s = Superellipsoid(2.5, 2.5, 50.0, 1, 1, 10)  # a tall cylinder, mid-height band
    rng = np.random.default_rng(0)
    origin = np.array([60.0, 0.0, 0.0])
    n = 50_000
    ang = rng.uniform(-0.9, 0.9, n) * math.asin(2.5 / 60.0)  # incidence up to ~64 deg
    beams = -np.column_stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)])
    r = s.intersect_rays(origin, beams)
    sigma = 0.2
    eta = rng.normal(0.0, sigma, n)
    pts = origin + beams * (r + eta)[:, None]
    d_normal = signed_distance_local(pts, s.sizes_m, s.exponents)
    d_beam = beam_distance_local(pts, beams, s.sizes_m, s.exponents, 0.2, steps=2, reach_m=3 * sigma)
    se = sigma / math.sqrt(n)
    # expected normal-distance bias: sigma^2 E[sin^2 incidence] / (2 R) = 0.04 x 0.27 / 5 = 0.0022 m
    assert np.mean(d_normal) > 0.0015 and np.mean(d_normal) > 2 * se
    assert abs(np.mean(d_beam)) < 2 * se  # measured: 0.0000
    assert np.percentile(np.abs(d_beam + eta), 99) < 0.01 * sigma  # it is the (negated) range error itself
    assert np.std(d_normal) < 0.9 * sigma  # the normal distance's std is sigma x cos(incidence)


@pytest.mark.slow
def test_frontal_cylinder_size_bias_noise_free_vs_noisy():
    """Many seeds, frontal cylinders at sigma 0 and 0.2 m (margin off): the along-beam polish removes
    the radius shortfall of the normal-distance residual. Measured medians of log(radius / true):
    noise-free -0.0003; sigma 0.2: normal -0.0125, along-beam +0.0015."""
    from sensors.shapes.synthetic import random_truth, sensor_position

    def bias(sigma, polish, n=30):
        out = []
        for k in range(n):
            rng = np.random.default_rng(1000 + k)
            truth = random_truth("cylinder", rng)
            az = truth.yaw_rad + rng.integers(0, 4) * math.pi / 2 + math.radians(rng.uniform(-3, 3))
            o = sensor_position(truth, az, rng)
            pts = scan_superellipsoid(truth, o, 200, sigma, rng)
            cfg = FitConfig(range_sigma_m=max(sigma, 0.02), coverage_confidence_sigmas=0.0, polish_residual=polish)
            est = fit_superellipsoid(pts, o, cfg).estimate
            out.append(math.log(math.sqrt(est.a_m * est.b_m) / truth.a_m))
        return float(np.median(out))

    clean = bias(0.0, "beam")
    assert abs(clean) < 0.002
    normal, beam = bias(0.2, ""), bias(0.2, "beam")
    assert normal < clean - 0.006  # the normal-distance residual: ~1 % small
    assert abs(beam - clean) < abs(normal - clean) / 2


def _rangefinder_returns(truth, n, sigma, rng):
    """A laser rangefinder on an aircraft flying past at 25 m/s, ~80 m away: n returns over 1 s."""
    t = np.linspace(0.0, 1.0, n)
    org = np.column_stack([80.0 + 0 * t, -12.5 + 25.0 * t, 30.0 + rng.uniform(-5, 5) + 0 * t])
    aim = np.asarray(truth.center_m) + np.array([0.0, 0.0, 5.0]) + rng.normal(0, 1.0, (n, 3))
    d = aim - org
    d /= np.linalg.norm(d, axis=1)[:, None]
    r = truth.intersect_rays(org, d)
    ok = np.isfinite(r)
    return org[ok] + d[ok] * (r[ok] + rng.normal(0, sigma, ok.sum()))[:, None], org[ok]


def test_sparse_returns_give_bounded_fits_without_warnings():
    """3-30 returns (rangefinder hits over a second, radar detections): sizes stay at obstacle scale.

    Before the size prior and the capped coverage margin these fits reached the 500 m size bound
    (the closed loop saw shapes ~1000 m tall) and overflowed; now every size is within
    ``size_bounds_m`` and the bounding radius within a few times the truth's.
    """
    import warnings

    tower = Superellipsoid(3.0, 3.0, 20.0, 1, 1, 10, center_m=(0.0, 0.0, 20.0))
    cfg = FitConfig(range_sigma_m=0.3)
    worst = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for k in range(25):
            rng = np.random.default_rng(k)
            pts, org = _rangefinder_returns(tower, int(rng.integers(5, 31)), 0.3, rng)
            if len(pts) < 5:
                continue
            res = fit_superellipsoid(pts, org, cfg, seed=k)
            assert np.all(res.shape.sizes_m <= cfg.size_bounds_m[1])
            worst = max(worst, res.shape.bounding_radius_m)
        # radar-like: a few detections of a small aircraft, metres of noise, one origin each
        plane = Superellipsoid(4.0, 4.0, 1.0, 1, 1, 1, center_m=(300.0, 50.0, 100.0))
        for k in range(15):
            rng = np.random.default_rng(100 + k)
            n = int(rng.integers(5, 12))
            org = np.column_stack([rng.uniform(-20, 20, n), rng.uniform(-20, 20, n), np.full(n, 100.0)])
            pts = np.asarray(plane.center_m) + rng.normal(0.0, 2.0, (n, 3))
            res = fit_superellipsoid(pts, org, FitConfig(range_sigma_m=2.0), seed=k)
            assert res.shape.bounding_radius_m < 60.0
            assert np.all(np.isfinite(res.shape.center_m))
    assert worst < 3 * tower.bounding_radius_m


def test_new_config_fields_are_validated():
    for kw, name in ((dict(size_prior_log_sigma=-1.0), "size_prior_log_sigma"), (dict(size_prior_m=0.0), "size_prior_m"),
                     (dict(beam_min_cos=0.0), "beam_min_cos"), (dict(beam_steps=0), "beam_steps"),
                     (dict(hit_residual="gauge"), "hit_residual"), (dict(polish_residual="x"), "polish_residual"),
                     (dict(coverage_margin_max_rel=-0.1), "coverage_margin_max_rel")):
        with pytest.raises(ValueError, match=f"FitConfig.{name}"):
            FitConfig(**kw)


@pytest.mark.parametrize("n_par", [9, 10])
def test_compiled_residuals_agree_with_the_numpy_reference(n_par):
    """fit_kernel.residuals_one (what the solver uses) = _Problem.residuals_batch to 1e-12 (relative),
    and fit_kernel.jacobian_exact = central differences, in every mode (normal / along-beam hits,
    circular tie, safe depth), with silhouettes; with p = q (9 parameters) and q apart (10)."""
    from sensors.shapes import fitting as F

    truth = Superellipsoid(3.0, 2.5, 3.5, 4, 4, 4, center_m=(20.0, -10.0, 8.0), yaw_rad=0.4)
    rng = np.random.default_rng(1)
    o = np.array([60.0, 30.0, 9.0])
    pts = scan_superellipsoid(truth, o, 200, 0.07, rng)
    cfg = FitConfig(range_sigma_m=0.07)
    org = np.broadcast_to(o, pts.shape).copy()
    inv = np.zeros(len(pts), int)
    prob = F._Problem(pts, org, cfg, F._silhouette_rays(pts, org, inv, cfg), (pts, org, inv))
    assert prob.n_sil > 0
    for safe in (False, True):
        if safe:
            prob.use_safe_mode()
        for mode in ("normal", "beam"):
            for tie in (0.0, 200.0):
                prob.hit_mode, prob.tie_weight = mode, tie
                for _ in range(5):
                    th = np.concatenate([np.asarray(truth.center_m) + rng.normal(0, 0.5, 3),
                                         np.log(truth.sizes_m) + rng.normal(0, 0.2, 3),
                                         [0.4 + rng.normal(0, 0.2)], rng.uniform(1, 6, n_par - 7)])
                    ref = prob.residuals_batch(th[None])
                    r = prob.residuals(th).copy()
                    assert np.all(np.abs(r - ref[0]) <= 1e-12 * (1.0 + np.abs(ref[0])))
                    # the exact Jacobian against central differences (a few entries sit on a kink:
                    # a hinge, a clip or the floored incidence, where differences straddle two branches)
                    jac = prob.jacobian(th)
                    jc = np.empty_like(jac)
                    assert jac.shape == (len(r), n_par)
                    for k in range(n_par):
                        e = np.zeros(n_par)
                        e[k] = 1e-5 * max(1.0, abs(th[k]))
                        jc[:, k] = (prob.residuals(th + e) - prob.residuals(th - e)) / (2 * e[k])
                    close = np.abs(jac - jc) <= 1e-4 * (1e-3 + np.abs(jc))
                    assert np.mean(close) > 0.998 and np.all(close[-5:])  # (a wrong column: >= 10 % off)


def test_q_fitted_apart_from_p_follows_two_faces_of_different_roundness():
    # eq. 4.40's three exponents: a block with a round x-face (p = 2) and a boxy y-face (q = 7) seen
    # obliquely. With q apart (FitConfig.independent_q) the fit finds q well above p; the p = q family
    # fits one exponent between them; a p = q truth still fits q close to p.
    rng = np.random.default_rng(5)
    for truth, want in ((Superellipsoid(3.0, 2.5, 3.5, 2, 7, 4, center_m=(20.0, -10.0, 8.0), yaw_rad=0.4), "apart"),
                        (Superellipsoid(3.0, 2.5, 3.5, 4, 4, 4, center_m=(20.0, -10.0, 8.0), yaw_rad=0.4), "equal")):
        o = np.asarray(truth.center_m) + 60 * np.array([math.cos(1.2), math.sin(1.2), 0.05])
        pts = np.vstack([scan_superellipsoid(truth, o, 200, 0.02, rng) for _ in range(2)])
        free = fit_superellipsoid(pts, o, FitConfig(range_sigma_m=0.02, independent_q=True)).estimate
        tied = fit_superellipsoid(pts, o, FitConfig(range_sigma_m=0.02)).estimate
        assert tied.p == tied.q
        if want == "apart":
            assert free.q - free.p > 2.0 and abs(free.p - 2.0) < abs(tied.p - 2.0)
        else:
            assert abs(free.q - free.p) < 1.0


def test_compiled_solver_matches_scipy_least_squares():
    """fit_solver.solve_trf (the port of SciPy's trf) finds scipy.optimize.least_squares's solution
    (x to 1e-5 in the log-size / exponent parameters, cost to 1e-7 relative) on cold starts of box and
    round fits solved to convergence; iteration counts are SciPy's business and are not compared."""
    from scipy.optimize import least_squares

    from sensors.shapes import fitting as F
    from sensors.shapes.fit_solver import solve_trf

    rng = np.random.default_rng(2)
    for trial in range(6):
        round_ = trial % 2 == 1
        truth = (Superellipsoid(2.0, 2.0, 4.0, 1, 1, 10, center_m=(20.0, -10.0, 8.0)) if round_ else
                 Superellipsoid(3.0, 2.5, 3.5, 4, 4, 4, center_m=(20.0, -10.0, 8.0), yaw_rad=0.4))
        az = rng.uniform(0, 2 * math.pi)
        o = np.asarray(truth.center_m) + 60 * np.array([math.cos(az), math.sin(az), 0.02])
        sigma = 0.2 if trial % 3 == 0 else 0.07
        pts = scan_superellipsoid(truth, o, 200, sigma, rng)
        cfg = FitConfig(range_sigma_m=sigma)
        org = np.broadcast_to(o, pts.shape).copy()
        inv = np.zeros(len(pts), int)
        prob = F._Problem(pts, org, cfg, F._silhouette_rays(pts, org, inv, cfg), (pts, org, inv))
        prob.hit_mode = "beam" if trial % 4 == 1 else "normal"
        prob.tie_weight = 200.0 if round_ else 0.0
        lb = np.array([-np.inf] * 3 + [math.log(0.05)] * 3 + [-np.inf, 1.0, 1.0])
        ub = np.array([np.inf] * 3 + [math.log(500.0)] * 3 + [np.inf, 1 + 1e-9 if round_ else 10.0, 10.0])
        th0 = np.clip(F._cold_starts(prob, pts, org, cfg)[int(round_)], lb, ub)
        # Both solved to convergence from the same start: the same minimum (solution and cost within
        # the tolerances), whatever SciPy's release does to its iteration count on the way.
        ref = least_squares(prob.residuals, th0, jac=prob.jacobian, bounds=(lb, ub), method="trf", x_scale="jac",
                            max_nfev=400, xtol=1e-12, ftol=1e-12, gtol=1e-10)
        x, cost, _, jac, nfev, status = solve_trf(th0, lb, ub, 1e-12, 1e-12, 1e-10, 400, prob._kernel_args())
        assert status > 0 and ref.status > 0, (status, ref.status)   # both converged
        assert cost == pytest.approx(ref.cost, rel=1e-7, abs=1e-10)
        assert np.allclose(x, ref.x, rtol=0, atol=1e-5)
        assert np.allclose(jac, prob.jacobian(x), rtol=1e-8, atol=1e-8)   # the Jacobian at the solution


def test_warm_up_and_a_cold_along_beam_fit_run():
    """warm_up loads the kernels; a cold along-beam fit then calls the Jacobian kernel from Python as
    well as from the compiled solver (a returned array failed to box when loaded from the cache)."""
    from sensors.shapes.fitting import warm_up

    warm_up()
    truth = _truth_box()
    origin = _origin(truth, 45.0)
    pts = scan_superellipsoid(truth, origin, 200, 0.07, np.random.default_rng(3))
    res = fit_superellipsoid(pts, origin, FitConfig(range_sigma_m=0.07), hit_residual="beam")
    assert res.hit_residual == "beam" and math.isfinite(res.depth_std_m)
