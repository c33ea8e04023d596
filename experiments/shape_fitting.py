"""Superellipsoid obstacles recovered from range returns: the thesis's lidar baseline vs the fitter.

``python -m experiments.shape_fitting --out DIR [--quick]``

Seeded trials. Truths (thesis eq. 4.40):

- box-like, p = q = r = 4: half width b ~ U(2, 4) m, half depth
  a = b exp(U(ln 3/4, ln 4/3)) (footprint aspect within 4:3), half height c ~ U(2, 5) m;
- cylinder-like, p = q = 1, r = 10 (vertical axis): radius a = b ~ U(1.5, 3.5) m,
  half height c ~ U(2, 5) m;

random yaw, seen from 60 m (sensor height within +-3 m of the centre):
obliquely (sensor azimuth 45 deg +- 10 deg from a face normal: two faces) or
frontally (+- 3 deg: one face). A scanning lidar casts a regular
azimuth-elevation grid (random phase) whose spacing is set so that about 200
beams hit; returns are exact ray-superellipsoid intersections
(``Superellipsoid.intersect_rays``) plus Gaussian range noise sigma = 0.07 or
0.2 m along the beam. Per trial: scan 1 -> baseline (``LidarReconstructor``)
and cold fit; scan 2 -> warm-started refit of the accumulated cloud (from the
same place for oblique trials, timed; from 30 deg further round the obstacle
for frontal trials, scored as "after a second view"). Scores by seeded Monte
Carlo (``sensors.shapes.scoring``, 20000 samples per shape).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # "one core": no BLAS threads in the fits
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import dataclasses  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from experiments.intervals import wilson  # noqa: E402
from experiments.report import Report, finish, pyplot, save_figure, study_parser, write_csv  # noqa: E402
from experiments.results import Check, Finding, verdicts, write_results  # noqa: E402
from sensors.shapes.fitting import FitConfig, OnlineShapeFitter  # noqa: E402
from sensors.shapes.reconstruction import LidarReconstructor  # noqa: E402
from sensors.shapes.scoring import score_shapes  # noqa: E402
from sensors.shapes.synthetic import RANGE_M, random_truth, scan_superellipsoid, sensor_position  # noqa: E402,F401

N_RETURNS = 200
SIGMAS_M = (0.07, 0.2)
KINDS = ("box", "cylinder")
VIEWS = ("oblique", "frontal")
SECOND_VIEW_DEG = 30.0
SCORE_SAMPLES = 20000
MARGIN_SIGMAS = 1.65








def run_trial(kind: str, view: str, sigma_m: float, seed_seq: np.random.SeedSequence) -> dict[str, Any]:
    rng = np.random.default_rng(seed_seq)
    truth = random_truth(kind, rng)
    face = truth.yaw_rad + rng.integers(0, 4) * math.pi / 2  # a face normal
    if view == "oblique":
        az = face + math.radians(45.0 + rng.uniform(-10.0, 10.0))
    else:
        az = face + math.radians(rng.uniform(-3.0, 3.0))
    origin1 = sensor_position(truth, az, rng)
    pts1 = scan_superellipsoid(truth, origin1, N_RETURNS, sigma_m, rng)
    cfg = FitConfig(range_sigma_m=sigma_m)
    fitter = OnlineShapeFitter(cfg, seed=int(rng.integers(2**31)))
    baseline = LidarReconstructor()
    t0 = time.process_time()
    base1 = baseline.update(pts1, origin1)
    t_base = time.process_time() - t0
    fit1 = fitter.add_scan(pts1, origin1)
    s_f1 = score_shapes(truth, fit1.shape, SCORE_SAMPLES, rng.integers(2**31))
    s_b1 = score_shapes(truth, base1, SCORE_SAMPLES, rng.integers(2**31))
    # the same fit with a one-sided 95 % margin (1.65 sigma on each size): the planner's option
    grown = dataclasses.replace(fit1.shape, **{k: v * math.exp(MARGIN_SIGMAS * e) for k, v, e in zip(
        ("a_m", "b_m", "c_m"), (fit1.shape.a_m, fit1.shape.b_m, fit1.shape.c_m), fit1.size_std_rel)})
    s_m1 = score_shapes(truth, grown, SCORE_SAMPLES, rng.integers(2**31))
    # second scan: same place (oblique) or 30 deg further round (frontal)
    if view == "oblique":
        origin2 = origin1
    else:
        sign = 1.0 if rng.uniform() < 0.5 else -1.0
        origin2 = sensor_position(truth, az + sign * math.radians(SECOND_VIEW_DEG), rng)
    pts2 = scan_superellipsoid(truth, origin2, N_RETURNS, sigma_m, rng)
    base2 = baseline.update(pts2, origin2)
    fit2 = fitter.add_scan(pts2, origin2)
    s_f2 = score_shapes(truth, fit2.shape, SCORE_SAMPLES, rng.integers(2**31))
    s_b2 = score_shapes(truth, base2, SCORE_SAMPLES, rng.integers(2**31))
    return {
        "kind": kind, "view": view, "sigma_m": sigma_m,
        "n_returns_1": len(pts1), "n_returns_2": len(pts2),
        "truth_a_m": truth.a_m, "truth_b_m": truth.b_m, "truth_c_m": truth.c_m,
        "fit_iou": s_f1.iou, "fit_coverage": s_f1.coverage, "fit_volume_ratio": s_f1.volume_ratio,
        "fit_time_cold_ms": 1e3 * fit1.time_s, "fit_nfev_cold": fit1.nfev,
        "margin_iou": s_m1.iou, "margin_coverage": s_m1.coverage, "margin_volume_ratio": s_m1.volume_ratio,
        "fit_depth_std_m": fit1.depth_std_m, "fit_safe_depth": fit1.safe_depth_used,
        "fit2_safe_depth": fit2.safe_depth_used,
        "base_iou": s_b1.iou, "base_coverage": s_b1.coverage, "base_volume_ratio": s_b1.volume_ratio,
        "base_time_ms": 1e3 * t_base,
        "fit2_iou": s_f2.iou, "fit2_coverage": s_f2.coverage, "fit2_volume_ratio": s_f2.volume_ratio,
        "fit_time_warm_ms": 1e3 * fit2.time_s, "fit_nfev_warm": fit2.nfev,
        "base2_iou": s_b2.iou, "base2_coverage": s_b2.coverage, "base2_volume_ratio": s_b2.volume_ratio,
        "iou_mc_se": s_f1.iou_se,
        "_truth": truth, "_fit": fit1.shape, "_base": base1, "_pts": pts1, "_origin": origin1,
    }


def _cell_summary(rows: list[dict[str, Any]], prefix: str) -> dict[str, float]:
    iou = np.array([r[f"{prefix}_iou"] for r in rows])
    cov = np.array([r[f"{prefix}_coverage"] for r in rows])
    vr = np.array([r[f"{prefix}_volume_ratio"] for r in rows])
    return {
        "n": len(rows), "iou_median": float(np.median(iou)), "iou_p10": float(np.percentile(iou, 10)),
        "frac_iou_gt_0.8": float(np.mean(iou > 0.8)), "coverage_median": float(np.median(cov)),
        "frac_safe": float(np.mean((cov >= 0.95) & (vr <= 2.0))),
        "volume_ratio_median": float(np.median(vr)), "volume_ratio_max": float(np.max(vr)),
    }


def _plot_iou(out: Path, rows: list[dict[str, Any]]) -> str:
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.0), sharey=True)
    for ax, view in zip(axes, VIEWS):
        data, labels = [], []
        for kind in KINDS:
            for sigma in SIGMAS_M:
                sel = [r for r in rows if r["kind"] == kind and r["view"] == view and r["sigma_m"] == sigma]
                if not sel:
                    continue
                data += [[r["base_iou"] for r in sel], [r["fit_iou"] for r in sel]]
                labels += [f"{kind[:3]} {sigma:g}\nbaseline", f"{kind[:3]} {sigma:g}\nfitter"]
                if view == "frontal":
                    data.append([r["fit2_iou"] for r in sel])
                    labels.append(f"{kind[:3]} {sigma:g}\n2nd view")
        ax.boxplot(data, showfliers=True)
        ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=6, rotation=90)
        ax.set_title(f"{view} view, 60 m, ~200 returns")
        ax.axhline(0.8, color="grey", lw=0.8, ls="--")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("IoU with the true shape")
    save_figure(fig, out / "iou_distributions.png")
    return "iou_distributions.png"


def _plot_cross_section(out: Path, row: dict[str, Any], name: str) -> str:
    plt = pyplot()
    truth, fit, base, pts = row["_truth"], row["_fit"], row["_base"], row["_pts"]
    c = np.asarray(truth.center_m)
    ext = 1.6 * truth.bounding_radius_m
    xs = np.linspace(c[0] - ext, c[0] + ext, 300)
    ys = np.linspace(c[1] - ext, c[1] + ext, 300)
    X, Y = np.meshgrid(xs, ys)
    grid = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, c[2])])
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    for shape, col, lab in ((truth, "k", "truth"), (fit, "tab:blue", "fitter"), (base, "tab:red", "baseline")):
        ax.contour(X, Y, shape.gamma(grid).reshape(X.shape), levels=[1.0], colors=col)
        ax.plot([], [], color=col, label=lab)
    near = np.abs(pts[:, 2] - c[2]) < 0.5
    ax.plot(pts[near, 0], pts[near, 1], ".", ms=3, color="tab:green", label="returns |dz| < 0.5 m")
    o = row["_origin"]
    d = (o[:2] - c[:2]) / np.linalg.norm(o[:2] - c[:2])
    ax.annotate("", xy=c[:2] + d * ext * 0.7, xytext=c[:2] + d * ext * 0.98,
                arrowprops=dict(arrowstyle="<-", color="grey"))
    ax.set_aspect("equal")
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_title(f"{row['kind']}, {row['view']}, sigma {row['sigma_m']:g} m: IoU fit "
                 f"{row['fit_iou']:.3f}, baseline {row['base_iou']:.3f}", fontsize=8)
    ax.legend(fontsize=7, loc="upper left")
    save_figure(fig, out / name)
    return name


def run(out_dir: str | Path, quick: bool = False, seed: int = 0) -> dict[str, Any]:
    """Run the study, write results.json, trials.csv, summary.csv, PNGs and report.md; return results."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n_trials = 6 if quick else 40
    root = np.random.SeedSequence(seed)
    cells = [(k, v, s) for k in KINDS for v in VIEWS for s in SIGMAS_M]
    children = root.spawn(len(cells))
    rows: list[dict[str, Any]] = []
    for (kind, view, sigma), child in zip(cells, children):
        for ss in child.spawn(n_trials):
            rows.append(run_trial(kind, view, sigma, ss))

    def sel(view=None, sigma=None, kind=None):
        return [r for r in rows if (view is None or r["view"] == view)
                and (sigma is None or r["sigma_m"] == sigma) and (kind is None or r["kind"] == kind)]

    summary = []
    for kind, view, sigma in cells:
        for who, prefix in (("baseline", "base"), ("fitter", "fit"), ("fitter + 1.65 sigma margin", "margin"),
                            ("baseline 2nd scan", "base2"), ("fitter 2nd scan", "fit2")):
            summary.append({"kind": kind, "view": view, "sigma_m": sigma, "method": who,
                            **_cell_summary(sel(view, sigma, kind), prefix)})
    figures: dict[str, Any] = {"cells": summary}
    checks: list[Check] = []
    iou_o07 = np.array([r["fit_iou"] for r in sel("oblique", 0.07)])
    iou_o20 = np.array([r["fit_iou"] for r in sel("oblique", 0.2)])
    fr = sel("frontal")
    safe = np.array([(r["fit_coverage"] >= 0.95) and (r["fit_volume_ratio"] <= 2.0) for r in fr])
    iou_2nd = np.array([r["fit2_iou"] for r in fr])
    warm = np.array([r["fit_time_warm_ms"] for r in rows])
    checks += [
        Check("oblique sigma 0.07 m: median IoU", float(np.median(iou_o07)), ">= 0.97", "-",
              bool(np.median(iou_o07) >= 0.97)),
        Check("oblique sigma 0.07 m: fraction of trials with IoU > 0.8", float(np.mean(iou_o07 > 0.8)),
              ">= 0.95", "-", bool(np.mean(iou_o07 > 0.8) >= 0.95)),
        Check("oblique sigma 0.2 m: median IoU", float(np.median(iou_o20)), ">= 0.85", "-",
              bool(np.median(iou_o20) >= 0.85)),
        Check("oblique sigma 0.2 m: fraction of trials with IoU > 0.8", float(np.mean(iou_o20 > 0.8)),
              ">= 0.80", "-", bool(np.mean(iou_o20 > 0.8) >= 0.80)),
        Finding("frontal: fraction of trials with coverage >= 0.95 and volume <= 2x true", float(np.mean(safe)),
                ">= 0.95", "-", bool(np.mean(safe) >= 0.95)),
        Check("frontal: the trials do not refute the 0.95 safe fraction (upper end of its 95 % Wilson interval)",
              wilson(int(np.sum(safe)), len(safe))[1], ">= 0.95", "-", bool(wilson(int(np.sum(safe)), len(safe))[1] >= 0.95)),
        Check("frontal, after a second view 30 deg apart: median IoU", float(np.median(iou_2nd)), ">= 0.9",
              "-", bool(np.median(iou_2nd) >= 0.9)),
        Finding("warm-started fit time, median", float(np.median(warm)), "<= 20", "ms",
              bool(np.median(warm) <= 20.0)),
        Finding("warm-started fit time, 90th percentile", float(np.percentile(warm, 90)), "<= 50", "ms",
              bool(np.percentile(warm, 90) <= 50.0)),
    ]
    cold = np.array([r["fit_time_cold_ms"] for r in rows])
    figures.update({
        "n_trials_per_cell": n_trials,
        "fit_time_warm_ms_median": float(np.median(warm)), "fit_time_warm_ms_p90": float(np.percentile(warm, 90)),
        "fit_time_cold_ms_median": float(np.median(cold)), "fit_time_cold_ms_p90": float(np.percentile(cold, 90)),
        "baseline_time_ms_median": float(np.median([r["base_time_ms"] for r in rows])),
        "returns_per_scan_median": float(np.median([r["n_returns_1"] for r in rows])),
        "iou_monte_carlo_se_median": float(np.median([r["iou_mc_se"] for r in rows])),
        "oblique_0.07_iou_median_baseline": float(np.median([r["base_iou"] for r in sel("oblique", 0.07)])),
        "oblique_0.2_iou_median_baseline": float(np.median([r["base_iou"] for r in sel("oblique", 0.2)])),
        "frontal_safe_fraction_baseline": float(np.mean([(r["base_coverage"] >= 0.95) and (r["base_volume_ratio"] <= 2)
                                                         for r in fr])),
        "frontal_2nd_view_iou_median_baseline": float(np.median([r["base2_iou"] for r in fr])),
        "margin_sigmas": MARGIN_SIGMAS,
        "frontal_safe_fraction_with_margin": float(np.mean([(r["margin_coverage"] >= 0.95)
                                                            and (r["margin_volume_ratio"] <= 2) for r in fr])),
        "oblique_0.07_iou_median_with_margin": float(np.median([r["margin_iou"] for r in sel("oblique", 0.07)])),
        "oblique_0.2_iou_median_with_margin": float(np.median([r["margin_iou"] for r in sel("oblique", 0.2)])),
    })
    csv_rows = [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]
    write_csv(out / "trials.csv", csv_rows)
    write_csv(out / "summary.csv", summary)
    img1 = _plot_iou(out, rows)
    ex_o = sel("oblique", 0.07, "box")[0]
    ex_f = sel("frontal", 0.2, "cylinder")[0]
    img2 = _plot_cross_section(out, ex_o, "cross_section_oblique_box.png")
    img3 = _plot_cross_section(out, ex_f, "cross_section_frontal_cylinder.png")
    inputs = {"seed": seed, "quick": quick, "range_m": RANGE_M, "n_returns": N_RETURNS, "sigmas_m": SIGMAS_M,
              "kinds": KINDS, "views": VIEWS, "second_view_deg": SECOND_VIEW_DEG,
              "score_samples": SCORE_SAMPLES, "fit_config": dataclasses.asdict(FitConfig())}
    path = write_results(out, "shape_fitting", inputs, figures, checks)
    rep = Report("Superellipsoid obstacles from range returns: baseline vs fitter")
    rep.paragraph(__doc__.split("\n\n", 1)[1])
    rep.table(summary, ["kind", "view", "sigma_m", "method", "n", "iou_median", "iou_p10", "frac_iou_gt_0.8",
                        "coverage_median", "frac_safe", "volume_ratio_median", "volume_ratio_max"],
              caption="Per cell (frac_safe: coverage >= 0.95 and volume <= 2x true; "
                      "'2nd scan' is the same place for oblique, 30 deg round for frontal)")
    rep.paragraph(f"Fit CPU time (one thread): warm-started median {figures['fit_time_warm_ms_median']:.1f} ms, "
                  f"p90 {figures['fit_time_warm_ms_p90']:.1f} ms; cold (two starts) median "
                  f"{figures['fit_time_cold_ms_median']:.1f} ms. Monte Carlo standard error of an IoU: "
                  f"median {figures['iou_monte_carlo_se_median']:.4f}.")
    rep.image(img1, "IoU distributions").image(img2, "oblique box cross-section").image(img3, "frontal cylinder")
    rep.checks(checks)
    rep.write(out)
    return {"results_path": str(path), "figures": figures, **verdicts(checks)}


def main(argv: list[str] | None = None) -> int:
    args = study_parser("python -m experiments.shape_fitting", __doc__.split("\n")[0],
                        quick="6 trials per cell instead of 40").parse_args(argv)
    return finish(run(args.out, quick=args.quick, seed=args.seed), args.out)


if __name__ == "__main__":
    raise SystemExit(main())
