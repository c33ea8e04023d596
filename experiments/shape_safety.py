"""Safe superellipsoid fits on a broad obstacle distribution: ``fit_rays`` (hits and misses as cast).

``python -m experiments.shape_safety --out DIR [--quick] [--seed N] [--independent-exponents] [--free-q]
[--exponent-family p=q]``

The distribution (every figure of this study holds for it, and only for it):

- truths (thesis eq. 4.40, p = q: the fitter's horizontally symmetric family):
  semi-axes a, b, c each log-uniform in [0.5, 5] m (horizontal aspect up to
  10), exponents p = q and r each uniform in [1, 8], yaw uniform;
- seen from 60 m at an elevation uniform in [-20, 20] deg, **frontally**
  (azimuth within +-3 deg of a face normal, any of the four faces, so the
  hidden depth / visible width spans 0.1-10) or **obliquely** (azimuth 15-75
  deg from a face normal);
- beam grids: azimuth/elevation (a scanning lidar) or gnomonic, with the
  elevation step 1 or 2 times the other (random), sized for about 200 hits,
  covering the obstacle plus half its angular extent on each side (the
  misses); exact ray-superellipsoid intersections plus Gaussian range noise
  sigma = 0.07 or 0.2 m; the sensor's reach 200 m;
- the fitter: ``fit_rays`` with the prior size limit of the class
  (``SafetyConfig.max_semi_axis_m`` = 5 m, the distribution's largest
  semi-axis) and the defaults otherwise (each cold fit chooses p = q or q
  apart from p by BIC; ``--exponent-family p=q``: always p = q).

Per trial: scan 1 -> cold fit (its safe shape and its estimate scored; the
point-cloud fitter ``fit_superellipsoid`` with its defaults on the same hits
is scored beside it);
scan 2 from the same place -> warm refit (timed, CPU). Scores: seeded Monte
Carlo IoU / coverage (``sensors.shapes.scoring``, 20000 samples per solid,
eq. 4.40 inside test), exact volume ratio, and the deepest entry of any miss
ray into the safe shape (``rays.ray_penetration_m`` with 200 samples per
ray, an upper bound of the depth).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import math  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
from scipy.stats import binom  # noqa: E402

from experiments.intervals import wilson  # noqa: E402
from experiments.report import Report, finish, pyplot, save_figure, study_parser, write_csv  # noqa: E402
from experiments.results import Check, Finding, verdicts, write_results  # noqa: E402
from sensors.shapes.fit_config import FitConfig  # noqa: E402
from sensors.shapes.fitting import fit_superellipsoid  # noqa: E402
from sensors.shapes.rays import ray_penetration_m  # noqa: E402
from sensors.shapes.safe_fit import OnlineRayFitter, SafetyConfig  # noqa: E402
from sensors.shapes.scoring import score_shapes  # noqa: E402
from sensors.shapes.synthetic import cast_beams  # noqa: E402
from uavsim.world.superellipsoid import Superellipsoid  # noqa: E402

RANGE_M = 60.0
MAX_RANGE_M = 200.0
N_HITS = 200
SIGMAS_M = (0.07, 0.2)
VIEWS = ("frontal", "oblique")
SIZE_RANGE_M = (0.5, 5.0)
EXP_RANGE = (1.0, 8.0)
ELEVATION_DEG = 20.0
SCORE_SAMPLES = 20000
DEPTH_BINS = (0.0, 0.6, 4.0 / 3.0, 2.0, 1e9)
ASPECT_BINS = (1.0, 2.0, 4.0, 10.01)


def random_obstacle(rng: np.random.Generator, independent_exponents: bool = False) -> Superellipsoid:
    """One truth of the documented distribution (module docstring); ``independent_exponents``: p, q and r
    each uniform in ``EXP_RANGE`` (eq. 4.40's three; outside the fitter's p = q family)."""
    lo, hi = (math.log(v) for v in SIZE_RANGE_M)
    a, b, c = np.exp(rng.uniform(lo, hi, 3))
    if independent_exponents:
        p, q, r = rng.uniform(*EXP_RANGE, 3)
    else:
        p, r = rng.uniform(*EXP_RANGE, 2)
        q = p
    center = (float(rng.uniform(-500, 500)), float(rng.uniform(-500, 500)), float(rng.uniform(50, 150)))
    return Superellipsoid(a, b, c, p, q, r, center_m=center, yaw_rad=float(rng.uniform(-math.pi, math.pi)))


def run_trial(view: str, sigma_m: float, seed_seq: np.random.SeedSequence,
              independent_exponents: bool = False, free_q: bool = False,
              exponent_family: str = "select") -> dict[str, Any]:
    rng = np.random.default_rng(seed_seq)
    truth = random_obstacle(rng, independent_exponents)
    k = int(rng.integers(0, 4))
    face = truth.yaw_rad + k * math.pi / 2
    off = rng.uniform(-3.0, 3.0) if view == "frontal" else rng.choice([-1, 1]) * rng.uniform(15.0, 75.0)
    az = face + math.radians(off)
    el = math.radians(rng.uniform(-ELEVATION_DEG, ELEVATION_DEG))
    origin = np.asarray(truth.center_m) + RANGE_M * np.array([math.cos(el) * math.cos(az),
                                                              math.cos(el) * math.sin(az), math.sin(el)])
    pattern = "azel" if rng.uniform() < 0.5 else "gnomonic"
    ratio = float(rng.choice([1.0, 2.0]))
    d1, r1 = cast_beams(truth, origin, N_HITS, sigma_m, rng, pattern, ratio)
    fitter = OnlineRayFitter(MAX_RANGE_M, FitConfig(range_sigma_m=sigma_m, independent_q=free_q),
                             SafetyConfig(max_semi_axis_m=SIZE_RANGE_M[1], exponent_family=exponent_family),
                             seed=int(rng.integers(2**31)))
    f1 = fitter.add_scan(origin, d1, r1)
    s_safe = score_shapes(truth, f1.shape, SCORE_SAMPLES, rng.integers(2**31))
    s_est = score_shapes(truth, f1.estimate, SCORE_SAMPLES, rng.integers(2**31))
    miss = ~np.isfinite(r1)
    sh = f1.shape
    pen = ray_penetration_m(sh.center_m, sh.yaw_rad, sh.sizes_m, sh.exponents, np.broadcast_to(origin, d1[miss].shape),
                            d1[miss], np.full(int(miss.sum()), MAX_RANGE_M), samples=200, refine=16)
    # the point-cloud fitter (fit_superellipsoid with its defaults: 4/3 safe depth, capped margin) on the hits
    old = fit_superellipsoid(origin + d1[~miss] * r1[~miss, None], origin, FitConfig(range_sigma_m=sigma_m),
                             seed=int(rng.integers(2**31))).shape
    s_old = score_shapes(truth, old, SCORE_SAMPLES, rng.integers(2**31))
    d2, r2 = cast_beams(truth, origin, N_HITS, sigma_m, rng, pattern, ratio)
    f2 = fitter.add_scan(origin, d2, r2)
    depth_axis = 0 if k % 2 == 0 else 1  # the truth's axis along the view (frontal)
    depth_w = truth.sizes_m[depth_axis] / truth.sizes_m[1 - depth_axis]
    return {
        "view": view, "sigma_m": sigma_m, "pattern": pattern, "el_to_az": ratio,
        "elevation_deg": math.degrees(el), "azimuth_off_deg": off,
        "a_m": truth.a_m, "b_m": truth.b_m, "c_m": truth.c_m, "p": truth.p, "r": truth.r,
        "depth_to_width": float(depth_w), "aspect": float(max(truth.a_m, truth.b_m) / min(truth.a_m, truth.b_m)),
        "n_hits": f1.n_hits, "n_misses": f1.n_misses,
        "estimate_iou": s_est.iou, "estimate_coverage": s_est.coverage,
        "safe_iou": s_safe.iou, "safe_coverage": s_safe.coverage, "safe_volume_ratio": s_safe.volume_ratio,
        "old_iou": s_old.iou, "old_coverage": s_old.coverage, "old_volume_ratio": s_old.volume_ratio,
        "miss_penetration_m": float(np.max(pen)) if len(pen) else 0.0,
        "miss_penetration_sigmas": (float(np.max(pen)) if len(pen) else 0.0) / sigma_m,
        "axes": "/".join(a.status[0] for a in f1.axes), "round": f1.fit.round_section,
        "q_apart": bool(f1.estimate.q != f1.estimate.p), "family_evidence": f1.fit.family_evidence,
        "time_cold_ms": 1e3 * f1.time_s, "time_warm_ms": 1e3 * f2.time_s,
        "warm_safe_coverage": score_shapes(truth, f2.shape, SCORE_SAMPLES, rng.integers(2**31)).coverage,
        "iou_mc_se": s_est.iou_se,
    }


def _median_ci(x: np.ndarray) -> tuple[float, float]:
    """Distribution-free 95 % interval of a median (binomial order statistics)."""
    x = np.sort(np.asarray(x, float))
    n = len(x)
    if n < 3:
        return float(x[0]), float(x[-1])
    lo = int(binom.ppf(0.025, n, 0.5))
    hi = int(binom.isf(0.025, n, 0.5))
    return float(x[max(lo - 1, 0)]), float(x[min(hi, n - 1)])


def summarise(rows: list[dict[str, Any]], **labels) -> dict[str, Any]:
    n = len(rows)
    iou = np.array([r["estimate_iou"] for r in rows])
    siou = np.array([r["safe_iou"] for r in rows])
    cov = np.array([r["safe_coverage"] for r in rows])
    vr = np.array([r["safe_volume_ratio"] for r in rows])
    k08, k95 = int(np.sum(iou > 0.8)), int(np.sum(cov >= 0.95))
    return {**labels, "n": n,
            "iou_median": float(np.median(iou)), "iou_median_lo": _median_ci(iou)[0],
            "iou_median_hi": _median_ci(iou)[1],
            "share_iou_gt_0.8": k08 / n, "share_iou_lo": wilson(k08, n)[0], "share_iou_hi": wilson(k08, n)[1],
            "safe_iou_median": float(np.median(siou)),
            "share_coverage_ge_0.95": k95 / n, "share_cov_lo": wilson(k95, n)[0], "share_cov_hi": wilson(k95, n)[1],
            "coverage_median": float(np.median(cov)), "coverage_min": float(np.min(cov)),
            "volume_ratio_median": float(np.median(vr)), "volume_ratio_lo": _median_ci(vr)[0],
            "volume_ratio_hi": _median_ci(vr)[1], "volume_ratio_p90": float(np.percentile(vr, 90)),
            "miss_penetration_max_sigmas": float(max(r["miss_penetration_sigmas"] for r in rows)),
            "n_entered_beyond_3_sigma": int(sum(r["miss_penetration_sigmas"] > 3.0 for r in rows)),
            "old_fitter_share_coverage_ge_0.95": float(np.mean([r["old_coverage"] >= 0.95 for r in rows])),
            "old_fitter_volume_ratio_median": float(np.median([r["old_volume_ratio"] for r in rows])),
            "old_fitter_iou_median": float(np.median([r["old_iou"] for r in rows]))}


def _binned(rows, key, edges, view=None):
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = [r for r in rows if lo <= r[key] < hi and (view is None or r["view"] == view)]
        if sel:
            out.append(summarise(sel, **{"view": view or "all", key: f"{lo:g}-{min(hi, 10):g}"}))
    return out


def _plot(out: Path, rows: list[dict[str, Any]]) -> str:
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.5))
    for view, col in zip(VIEWS, ("tab:red", "tab:blue")):
        sel = [r for r in rows if r["view"] == view]
        axes[0].scatter([r["depth_to_width"] for r in sel], [r["safe_coverage"] for r in sel], s=8, color=col,
                        label=view)
        axes[1].scatter([r["depth_to_width"] for r in sel], [r["safe_volume_ratio"] for r in sel], s=8, color=col)
    axes[0].axhline(0.95, color="grey", ls="--", lw=0.8)
    axes[0].set_ylabel("coverage of the true volume (safe shape)")
    axes[1].set_ylabel("volume ratio (safe / true)")
    for ax in axes[:2]:
        ax.set_xscale("log")
        ax.set_xlabel("true depth / width along the view")
        ax.grid(True, alpha=0.3)
    axes[1].set_yscale("log")
    axes[0].legend(fontsize=8)
    data, labels = [], []
    for view in VIEWS:
        for s in SIGMAS_M:
            data.append([r["estimate_iou"] for r in rows if r["view"] == view and r["sigma_m"] == s])
            labels.append(f"{view}\n{s:g} m")
    axes[2].boxplot(data)
    axes[2].set_xticks(range(1, len(labels) + 1), labels, fontsize=7)
    axes[2].set_ylabel("IoU of the estimate")
    axes[2].axhline(0.8, color="grey", ls="--", lw=0.8)
    axes[2].grid(True, alpha=0.3)
    save_figure(fig, out / "safety.png")
    return "safety.png"


def run(out_dir: str | Path, quick: bool = False, seed: int = 0, independent_exponents: bool = False,
        free_q: bool = False, exponent_family: str = "select") -> dict[str, Any]:
    """Run the study, write results.json, trials.csv, summary.csv, safety.png and report.md
    (``independent_exponents``: ``random_obstacle``'s; ``free_q``: the ray fitter always fits q apart from p,
    ``FitConfig.independent_q``; ``exponent_family``: ``SafetyConfig.exponent_family``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n_trials = 8 if quick else 100
    cells = [(v, s) for v in VIEWS for s in SIGMAS_M]
    rows: list[dict[str, Any]] = []
    for (view, sigma), child in zip(cells, np.random.SeedSequence(seed).spawn(len(cells))):
        rows += [run_trial(view, sigma, ss, independent_exponents, free_q, exponent_family)
                 for ss in child.spawn(n_trials)]
    cell_rows = [summarise([r for r in rows if r["view"] == v and r["sigma_m"] == s], view=v, sigma_m=s)
                 for v, s in cells]
    by_view = {v: summarise([r for r in rows if r["view"] == v], view=v, sigma_m="both") for v in VIEWS}
    by_depth = _binned(rows, "depth_to_width", DEPTH_BINS, "frontal")
    by_aspect = _binned(rows, "aspect", ASPECT_BINS)
    warm = np.array([r["time_warm_ms"] for r in rows])
    cold = np.array([r["time_cold_ms"] for r in rows])
    pen = max(r["miss_penetration_sigmas"] for r in rows)
    checks: list[Check] = []
    for v in VIEWS:
        c = by_view[v]
        k = round(c["share_coverage_ge_0.95"] * c["n"])
        checks.append(Finding(f"{v}: share of fits with coverage >= 0.95", c["share_coverage_ge_0.95"],
                              ">= 0.95", "-", c["share_coverage_ge_0.95"] >= 0.95))
        checks.append(Check(f"{v}: the trials do not refute the 0.95 coverage share (upper end of its 95 % "
                            "Wilson interval)", wilson(k, c["n"])[1], ">= 0.95", "-", wilson(k, c["n"])[1] >= 0.95))
        checks.append(Finding(f"{v}: median volume ratio of the safe shape", c["volume_ratio_median"], "<= 2", "-",
                              c["volume_ratio_median"] <= 2.0))
    checks.append(Check("deepest entry of a miss ray into a safe shape", pen, "<= 3", "sigma", pen <= 3.0 + 1e-6))
    for s, target in ((0.07, 0.95), (0.2, 0.9)):
        c = next(c for c in cell_rows if c["view"] == "oblique" and c["sigma_m"] == s)
        checks.append(Finding(f"oblique sigma {s:g} m: median IoU of the estimate", c["iou_median"],
                              f">= {target:g}", "-", c["iou_median"] >= target))
        checks.append(Finding(f"oblique sigma {s:g} m: median IoU of the safe shape", c["safe_iou_median"],
                              f">= {target:g}", "-", c["safe_iou_median"] >= target))
    checks.append(Finding("warm refit time (fit_rays, 2 scans), median", float(np.median(warm)), "<= 20", "ms",
                          float(np.median(warm)) <= 20.0))
    figures = {"n_trials_per_cell": n_trials, "cells": cell_rows, "by_view": list(by_view.values()),
               "frontal_by_depth_to_width": by_depth, "by_aspect": by_aspect,
               "time_warm_ms_median": float(np.median(warm)), "time_warm_ms_p90": float(np.percentile(warm, 90)),
               "time_cold_ms_median": float(np.median(cold)),
               "hits_per_scan_median": float(np.median([r["n_hits"] for r in rows])),
               "iou_monte_carlo_se_median": float(np.median([r["iou_mc_se"] for r in rows])),
               "share_q_apart": {v: float(np.mean([r["q_apart"] for r in rows if r["view"] == v])) for v in VIEWS},
               "axis_status_counts": {s: sum(1 for r in rows if r["axes"] == s) for s in sorted({r["axes"] for r in rows})}}
    write_csv(out / "trials.csv", rows)
    write_csv(out / "summary.csv", cell_rows + list(by_view.values()) + by_depth + by_aspect)
    img = _plot(out, rows)
    inputs = {"seed": seed, "quick": quick, "range_m": RANGE_M, "max_range_m": MAX_RANGE_M, "n_hits": N_HITS,
              "sigmas_m": SIGMAS_M, "views": VIEWS, "size_range_m": SIZE_RANGE_M, "exponent_range": EXP_RANGE,
              "elevation_deg": ELEVATION_DEG, "score_samples": SCORE_SAMPLES,
              "exponents": "p, q, r independent" if independent_exponents else "p = q",
              "fitted_exponents": "p, q, r (independent_q)" if free_q else (
                  "p = q or q apart, BIC per obstacle" if exponent_family == "select" else "p = q, r"),
              "safety": SafetyConfig(max_semi_axis_m=SIZE_RANGE_M[1], exponent_family=exponent_family).__dict__}
    path = write_results(out, "shape_safety", inputs, figures, checks)
    rep = Report("Safe superellipsoid fits on a broad obstacle distribution")
    rep.paragraph(__doc__.split("\n\n", 1)[1])
    cols = ["view", "sigma_m", "n", "iou_median", "iou_median_lo", "iou_median_hi", "share_iou_gt_0.8",
            "safe_iou_median", "share_coverage_ge_0.95", "share_cov_lo", "share_cov_hi", "coverage_median",
            "volume_ratio_median", "volume_ratio_lo", "volume_ratio_hi", "volume_ratio_p90",
            "miss_penetration_max_sigmas", "n_entered_beyond_3_sigma", "old_fitter_share_coverage_ge_0.95",
            "old_fitter_volume_ratio_median", "old_fitter_iou_median"]
    rep.table(cell_rows + list(by_view.values()), cols,
              caption="Per view and noise (iou: the estimate; coverage, volume ratio, safe_iou: the safe shape; "
                      "_lo/_hi: 95 % intervals, Wilson for shares, order statistics for medians; old_fitter: "
                      "fit_superellipsoid with its defaults on the same hits, for comparison)")
    rep.table(by_depth, ["view", "depth_to_width"] + cols[2:], caption="Frontal fits by true depth / width")
    rep.table(by_aspect, ["view", "aspect"] + cols[2:], caption="All fits by horizontal aspect")
    rep.paragraph(f"Fit CPU time: warm refit median {figures['time_warm_ms_median']:.1f} ms (p90 "
                  f"{figures['time_warm_ms_p90']:.1f}), cold median {figures['time_cold_ms_median']:.1f} ms. "
                  "Share of cold estimates with q apart from p: "
                  + ", ".join(f"{v} {x:.2f}" for v, x in figures["share_q_apart"].items()) + ".")
    rep.image(img, "coverage, volume ratio and IoU")
    rep.checks(checks)
    rep.write(out)
    return {"results_path": str(path), "figures": figures, **verdicts(checks)}


def main(argv: list[str] | None = None) -> int:
    ap = study_parser("python -m experiments.shape_safety", __doc__.split("\n")[0],
                      quick="8 trials per cell instead of 100")
    ap.add_argument("--free-q", action="store_true",
                    help="the ray fitter fits q apart from p (FitConfig.independent_q: 10 parameters)")
    ap.add_argument("--exponent-family", choices=("select", "p=q"), default="select",
                    help="the ray fitter's cold fits: p = q or q apart chosen by BIC (default), or always p = q")
    ap.add_argument("--independent-exponents", action="store_true",
                    help="draw p, q and r each uniform in [1, 8] (eq. 4.40's three; the fitter's family is p = q)")
    args = ap.parse_args(argv)
    return finish(run(args.out, quick=args.quick, seed=args.seed, independent_exponents=args.independent_exponents,
                      free_q=args.free_q, exponent_family=args.exponent_family),
                  args.out)


if __name__ == "__main__":
    raise SystemExit(main())
