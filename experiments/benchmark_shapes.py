"""Speed of the shape pipeline on one core: ``python -m experiments.benchmark_shapes [--repeats N]``.

Prints CPU times (``time.process_time``, single-threaded BLAS) of:
Superellipsoid.gamma / surface_distance_lower_bound on 100 000 points,
intersect_rays for 1 000 beams, mesh(1 cm), the baseline reconstruction, a
cold fit and a warm-started refit (200 + 200 returns at 60 m, sigma 0.07 m,
box-like obstacle seen obliquely; as ``OnlineShapeFitter`` runs it, and from
a bare ``init``), the safe fit of rays as cast (``fit_rays``, hits and misses
of an azimuth/elevation grid, cold and warm over two scans; warm also on a block whose faces differ in
roundness, p = 2, q = 7, which the cold fit takes with q apart), and clustering
of 2 000 returns. Then JSBSim's C172 in the same process (``experiments.jsbsim_reference``) and the
warm refits scaled to the issues' 2-core machine by it (issue 19's line: fit_rays warm refit <= 20 ms there).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before numpy is imported (BLAS reads it at load)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from experiments import jsbsim_reference  # noqa: E402
from experiments.report import study_parser  # noqa: E402
from sensors.shapes.clustering import euclidean_clusters  # noqa: E402
from sensors.shapes.fitting import FitConfig, fit_superellipsoid  # noqa: E402
from sensors.shapes.reconstruction import LidarReconstructor  # noqa: E402
from sensors.shapes.safe_fit import SafetyConfig, fit_rays  # noqa: E402
from sensors.shapes.synthetic import cast_beams, scan_superellipsoid  # noqa: E402
from uavsim.world.superellipsoid import Superellipsoid  # noqa: E402


def _cpu_ms(fn, repeats: int) -> tuple[float, float]:
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        times.append(1e3 * (time.process_time() - t0))
    return float(np.median(times)), float(np.percentile(times, 90))


def _scaled(fns: dict, repeats: int, rounds: int = 5) -> None:
    """The warm refits on the issues' machine: in each round JSBSim's C172 (60 s) then each refit's median,
    scaled by that round's JSBSim CPU factor (``jsbsim_reference.on_issue_machine``); the median over the
    rounds (a machine whose speed drifts within a run shifts both figures of a round alike)."""
    names = [n for n in fns if "warm refit" in n]
    got: dict[str, list[float]] = {n: [] for n in names}
    factors = []
    for _ in range(rounds):
        ref = jsbsim_reference.c172_flight(repeats=1)
        if not ref.get("available"):
            print(jsbsim_reference.describe(ref))
            return
        factors.append(ref["rtf_cpu"])
        for n in names:
            got[n].append(jsbsim_reference.on_issue_machine(_cpu_ms(fns[n], repeats)[0], ref))
    print(f"scaled to the issues' machine (JSBSim's C172 {jsbsim_reference.ISSUE_MACHINE_RTF:.0f} x there; here "
          f"{min(factors):.0f}-{max(factors):.0f} x CPU over {rounds} rounds, each beside its refits):")
    for n in names:
        v = got[n]
        print(f"  {n:45s} median {float(np.median(v)):6.1f} ms  (rounds {min(v):.1f}-{max(v):.1f})")


def main(argv: list[str] | None = None) -> int:
    ap = study_parser("python -m experiments.benchmark_shapes", __doc__.split("\n")[0], out="none", quick=None,
                      seed=None)
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    s = Superellipsoid(3.0, 2.5, 3.5, 4, 4, 4, center_m=(100.0, 50.0, 80.0), yaw_rad=0.4)
    pts = rng.uniform(-10, 10, (100_000, 3)) + np.asarray(s.center_m)
    origin = np.asarray(s.center_m) + 60 * np.array([math.cos(1.2), math.sin(1.2), 0.0])
    dirs = (np.asarray(s.center_m) + rng.uniform(-4, 4, (1000, 3))) - origin
    scan1 = scan_superellipsoid(s, origin, 200, 0.07, rng)
    scan2 = scan_superellipsoid(s, origin, 200, 0.07, rng)
    both = np.vstack([scan1, scan2])
    ids = np.repeat([0, 1], [len(scan1), len(scan2)])
    cfg = FitConfig(range_sigma_m=0.07)
    first = fit_superellipsoid(scan1, origin, cfg)
    # rays as cast (hits and misses, azimuth/elevation grid): the safe fit, cold and warm (2 scans)
    (d1, r1), (d2, r2) = (cast_beams(s, origin, 200, 0.07, rng, "azel", 1.0) for _ in range(2))
    saf = SafetyConfig(max_semi_axis_m=5.0)
    border0: dict = {}  # the first scan's silhouette, as OnlineRayFitter keeps it
    ray_first = fit_rays(origin, d1, r1, 200.0, cfg, saf, scan_ids=np.zeros(len(r1), int), silhouette_cache=border0)
    dd, rr, rid = np.vstack([d1, d2]), np.concatenate([r1, r2]), np.repeat([0, 1], [len(r1), len(r2)])
    # the same block with a round x face and a boxy y face (p = 2, q = 7): its cold fit takes q apart (BIC)
    s2 = Superellipsoid(3.0, 2.5, 3.5, 2, 7, 4, center_m=s.center_m, yaw_rad=0.4)
    (e1, t1), (e2, t2) = (cast_beams(s2, origin, 200, 0.07, rng, "azel", 1.0) for _ in range(2))
    border1: dict = {}
    q_first = fit_rays(origin, e1, t1, 200.0, cfg, saf, scan_ids=np.zeros(len(t1), int), silhouette_cache=border1)
    q_label = "q apart" if q_first.estimate.q != q_first.estimate.p else "p = q (BIC)"
    ee, tt, tid = np.vstack([e1, e2]), np.concatenate([t1, t2]), np.repeat([0, 1], [len(t1), len(t2)])
    cloud = np.vstack([rng.normal(c, 1.0, (500, 3)) for c in rng.uniform(-200, 200, (4, 3))])
    rows = [
        ("gamma, 1e5 points", lambda: s.gamma(pts)),
        ("surface_distance_lower_bound, 1e5 points", lambda: s.surface_distance_lower_bound(pts)),
        ("intersect_rays, 1000 beams", lambda: s.intersect_rays(origin, dirs)),
        ("mesh(max_chord_error_m=0.01)", lambda: s.mesh(0.01)),
        ("baseline reconstruction, 200 returns", lambda: LidarReconstructor().update(scan1, origin)),
        ("cold fit, 200 returns", lambda: fit_superellipsoid(scan1, origin, cfg)),
        # the OnlineShapeFitter path (what the experiment times): after a depth-observed fit the
        # warm refit runs with the along-beam residual directly
        ("warm refit, 400 returns (online fitter)", lambda: fit_superellipsoid(
            both, origin, cfg, init=first.estimate, scan_ids=ids,
            hit_residual=None if first.safe_depth_used else cfg.polish_residual or None)),
        # a bare init (e.g. uavsim.encounter.closed_loop): normal-distance solve, then the along-beam polish
        ("warm refit, 400 returns (bare init)", lambda: fit_superellipsoid(both, origin, cfg, init=first.estimate,
                                                                            scan_ids=ids)),
        ("fit_rays cold, 1 scan (~200 hits + misses)", lambda: fit_rays(origin, d1, r1, 200.0, cfg, saf)),
        ("fit_rays warm refit, 2 scans (OnlineRayFitter)", lambda: fit_rays(
            origin, dd, rr, 200.0, cfg, saf, init=ray_first.estimate, scan_ids=rid,
            hit_residual=None if ray_first.fit.safe_depth_used else cfg.polish_residual or None,
            silhouette_cache=dict(border0))),  # the new scan's silhouette is computed in each repetition
        (f"fit_rays warm refit, p 2 q 7 block ({q_label})", lambda: fit_rays(
            origin, ee, tt, 200.0, cfg, saf, init=q_first.estimate, scan_ids=tid,
            hit_residual=None if q_first.fit.safe_depth_used else cfg.polish_residual or None,
            silhouette_cache=dict(border1))),
        ("euclidean_clusters, 2000 returns", lambda: euclidean_clusters(cloud, 1.5)),
    ]
    print(f"{'operation':45s} {'median ms':>10s} {'p90 ms':>8s}   (CPU time, one thread)")
    for name, fn in rows:
        med, p90 = _cpu_ms(fn, args.repeats)
        print(f"{name:45s} {med:10.2f} {p90:8.2f}")
    _scaled(dict(rows), args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
