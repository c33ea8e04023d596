"""Multi-target tracking in clutter: ``python -m experiments.benchmark_multitarget [--seeds N] [--quick]``.

The scenario of issue 17: one radar at the origin looking along +x with the uSharp Patch's
field of view (120 m, 50 x 30 deg) and noise (sensors.devices.presets, sigma_r 0.073 m,
sigma_angle 1.2 mrad); per seed 3-8 targets for 10 s, all inside the field of view: one pair
crossing 1-3 m apart at mid-run (two pairs from 6 targets), one or two in 2 m/s^2 level turns,
the rest straight; each target detected with probability 0.9 per scan; Poisson clutter (0, 1
or 5 per scan) uniform in range, azimuth and elevation over the field of view. The same seed
gives the same targets and target detections at every clutter level (separate streams).

The tracker is ``uavsim.encounter.components.tracker_for`` (the closed loop's own construction)
on the head_on scenario's [tracking] table with the LOS_EKF, once with the shipped "updates"
confirmation and once with ``confirmation = "score"`` (P_D 0.9, the clutter rate per scan,
floored at 0.1). Printed per rate (10 and 90 Hz), clutter level and confirmation: GOSPA
(c 10 m, p 1, alpha 2; mean over scans and seeds, sensors.consistency.gospa) with its
localisation / missed / false parts, false confirmed track ids per 10 s (confirmed ids never
assigned to a target), mean missed targets per scan, track-id changes per run, and the mean
cost of one TrackManager.update [ms]; then the cost for exactly 5 targets at clutter 1. No
assertions: the issue's acceptance figures are printed beside the measured ones.
"""

from __future__ import annotations

import math
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import uavsim
from experiments.report import study_parser
from sensors.consistency import false_track_ids, gospa, track_id_changes
from sensors.detection import Detection, Frame
from sensors.devices.presets import preset
from sensors.tracking.scenario import radar_detection
from uavsim.encounter.components import sensor_models, tracker_for
from uavsim.encounter.scenario import load_scenario, with_value

DURATION_S = 10.0
P_D = 0.9
TURN_MPS2 = 2.0
DESIGN_CLUTTER = 5.0  # false alarms per scan the score test is set for, at every clutter level
RADAR = preset("usharp_patch")
SIGMAS = (RADAR.sigma_range_m, RADAR.sigma_angle_rad, RADAR.sigma_angle_rad)
R_MAX, HALF_W, HALF_H = float(RADAR.max_range_m), math.radians(RADAR.fov_h_deg) / 2, math.radians(RADAR.fov_v_deg) / 2
SENSOR, ROT = np.zeros(3), np.eye(3)
CLOCK = time.perf_counter


def in_view(p: np.ndarray, margin_m: float = 3.0) -> bool:
    """All points p (n, 3) inside the field of view, margin_m [m] in from its range and faces."""
    r = np.linalg.norm(p, axis=1)
    az, el = np.arctan2(p[:, 1], p[:, 0]), np.arcsin(p[:, 2] / r)
    return bool(np.all((r > 10.0) & (r < R_MAX - margin_m) & (np.abs(az) * r < HALF_W * r - margin_m)
                       & (np.abs(el) * r < HALF_H * r - margin_m)))


def _centre(rng) -> np.ndarray:
    r, az, el = rng.uniform(35.0, 90.0), rng.uniform(-0.5, 0.5) * HALF_W, rng.uniform(-0.5, 0.5) * HALF_H
    return r * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


def _velocity(rng, speed: float) -> np.ndarray:
    h, g = rng.uniform(-math.pi, math.pi), rng.uniform(-0.3, 0.3)
    return speed * np.array([math.cos(g) * math.cos(h), math.cos(g) * math.sin(h), math.sin(g)])


def make_targets(rng: np.random.Generator, t: np.ndarray, n: int | None = None) -> np.ndarray:
    """True positions (n_scans, n_targets, 3) [m] at times t [s] (module docstring)."""
    n = int(rng.integers(3, 9)) if n is None else n
    tc = 0.5 * DURATION_S
    out: list[np.ndarray] = []
    n_pairs = 1 + (n >= 6)
    n_turns = 1 + (n >= 5)
    while len(out) < n:
        k = len(out)
        if k < 2 * n_pairs:  # a crossing pair: closest approach d at tc, offsets across both velocities
            c, d = _centre(rng), rng.uniform(1.0, 3.0)
            v1, v2 = _velocity(rng, rng.uniform(2.0, 5.0)), _velocity(rng, rng.uniform(2.0, 5.0))
            nrm = np.cross(v1, v2)
            if np.linalg.norm(nrm) < 0.3 * np.linalg.norm(v1) * np.linalg.norm(v2):
                continue  # nearly parallel: not a crossing
            nrm /= np.linalg.norm(nrm)
            a = c + 0.5 * d * nrm + np.outer(t - tc, v1)
            b = c - 0.5 * d * nrm + np.outer(t - tc, v2)
            if in_view(a) and in_view(b):
                out += [a, b]
        elif k < 2 * n_pairs + n_turns:  # a level turn at TURN_MPS2, speed v, radius v^2 / a
            c, v = _centre(rng), rng.uniform(3.0, 6.0)
            rho, w = v * v / TURN_MPS2, TURN_MPS2 / v * rng.choice([-1.0, 1.0])
            ph = w * t + rng.uniform(-math.pi, math.pi)
            p = c + np.column_stack([rho * np.cos(ph), rho * np.sin(ph), rng.uniform(-0.5, 0.5) * t])
            if in_view(p):
                out.append(p)
        else:
            p = _centre(rng) + np.outer(t - tc, _velocity(rng, rng.uniform(1.0, 5.0)))
            if in_view(p):
                out.append(p)
    return np.stack(out, axis=1)


def clutter(rng: np.random.Generator, t_s: float, rate: float) -> list[Detection]:
    """Poisson(rate) false alarms uniform in (range, azimuth, elevation) over the field of view."""
    n = int(rng.poisson(rate)) if rate > 0 else 0
    val = np.column_stack([rng.uniform(0.5, R_MAX, n), rng.uniform(-HALF_W, HALF_W, n), rng.uniform(-HALF_H, HALF_H, n)])
    cov = np.diag(np.square(SIGMAS))
    return [Detection(t_s=t_s, sensor_id="radar_nose", frame=Frame.SPHERICAL, value=v, covariance=cov,
                      sensor_position_m=SENSOR, sensor_rotation=ROT) for v in val]


def _tracker(clutter_rate: float, confirmation: str):
    s = load_scenario(Path(uavsim.__file__).parent / "scenarios" / "head_on.toml")
    s = with_value(s, "tracking.confirmation", confirmation)
    s = with_value(s, "tracking.score_p_detection", P_D)
    s = with_value(s, "tracking.score_false_alarms_per_scan", DESIGN_CLUTTER)
    return tracker_for(s, sensor_models(s, [np.random.default_rng(0)]))


@dataclass
class Run:
    gospa: float
    localisation: float
    missed: float
    false: float
    n_missed: float
    false_ids: int
    id_changes: int
    cost_s: float


def run(seed: int, rate_hz: float, clutter_rate: float, confirmation: str, n_targets: int | None = None) -> Run:
    """One seeded run: mean GOSPA parts over the scans, false ids, id changes, mean update cost [s].
    ``confirmation`` "updates" or "score" (the project's TrackManager) or "stonesoup" (the reference)."""
    ss = np.random.SeedSequence([seed, int(rate_hz)])
    r_truth, r_det, r_clut = (np.random.default_rng(c) for c in ss.spawn(3))
    t = np.arange(int(round(DURATION_S * rate_hz))) / rate_hz
    truth = make_targets(r_truth, t, n_targets)
    if confirmation == "stonesoup":
        from experiments.stonesoup_reference import StoneSoupGNN

        tm = StoneSoupGNN(SIGMAS)
    else:
        tm = _tracker(clutter_rate, confirmation)
    g = np.zeros(4)
    n_missed = 0
    cost = 0.0
    reported, assigned, by_target = [], [], []
    for k, tk in enumerate(t):
        dets = [radar_detection(r_det, tk, p, SENSOR, ROT, SIGMAS, "radar_nose", i)
                for i, p in enumerate(truth[k]) if r_det.random() < P_D]
        dets += clutter(r_clut, tk, clutter_rate)
        order = r_clut.permutation(len(dets))  # the tracker must not rely on the order
        dets = [dets[i] for i in order]
        t0 = CLOCK()
        tm.update(dets)
        tm.predict(tk)
        cost += CLOCK() - t0
        tracks = tm.tracks
        est = np.array([tr.position_m for tr in tracks]).reshape(-1, 3)
        res = gospa(truth[k], est, c=10.0, p=1.0)
        g += (res.distance, res.localisation, res.missed, res.false)
        n_missed += res.n_missed
        ids = [tr.track_id for tr in tracks]
        reported.append(ids)
        assigned.append([ids[j] for _, j in res.pairs])
        by_target.append({i: ids[j] for i, j in res.pairs})
    n = len(t)
    changes = sum(track_id_changes(by_target).values())
    return Run(*(g / n), n_missed / n, len(false_track_ids(reported, assigned)), changes, cost / n)


def main(argv: list[str] | None = None) -> int:
    p = study_parser("python -m experiments.benchmark_multitarget", "Multi-target tracking in clutter",
                     out="none", quick="5 seeds, 10 Hz only", seed=None)
    p.add_argument("--seeds", type=int, default=20, help="runs per row (default 20)")
    p.add_argument("--stonesoup", action="store_true",
                   help="also run Stone Soup's GNN tracker on the same detections (experiments.stonesoup_reference; "
                        "pip install stonesoup, in the bench extra)")
    p.add_argument("--cpu", action="store_true",
                   help="time with process CPU time instead of wall-clock (steadier on a shared, overloaded machine)")
    a = p.parse_args(argv)
    global CLOCK
    CLOCK = time.process_time if a.cpu else time.perf_counter
    seeds = range(5 if a.quick else a.seeds)
    rates = (10.0,) if a.quick else (10.0, 90.0)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
          f"{os.cpu_count()} cpus, load {load:.1f}, clock {'process CPU' if a.cpu else 'wall'}; "
          f"{len(seeds)} seeds x {DURATION_S:.0f} s")
    if a.stonesoup:
        from experiments import stonesoup_reference

        if not stonesoup_reference.available():
            print("--stonesoup: Stone Soup is not installed (pip install stonesoup, or the project's bench extra)")
            return 2
        print(f"reference: Stone Soup {stonesoup_reference.version()} GNN (experiments.stonesoup_reference)")
    print("acceptance (issue 17): GOSPA at clutter 1 within 5 % of clutter 0, at clutter 5 < 8; "
          "<= 1 false confirmed track per 10 s at clutter 5; < 2 ms per scan (5 targets, clutter 1)")
    hdr = (f"{'rate':>5} {'clutter':>7} {'confirm':>8} {'GOSPA':>7} {'(loc':>6} {'miss':>6} {'false)':>7} "
           f"{'false/10s':>9} {'missed':>6} {'id chg':>6} {'ms/scan':>7}")
    for rate in rates:
        print(hdr)
        for conf in ("updates", "score") + (("stonesoup",) if a.stonesoup else ()):
            base = None
            for lam in (0.0, 1.0, 5.0):
                runs = [run(s, rate, lam, conf) for s in seeds]
                m = {f: float(np.mean([getattr(r, f) for r in runs])) for f in Run.__dataclass_fields__}
                per10 = sum(r.false_ids for r in runs) / (len(runs) * DURATION_S / 10.0)
                base = m["gospa"] if base is None else base
                rel = f" ({100 * (m['gospa'] / base - 1):+.1f} %)" if lam > 0 else ""
                print(f"{rate:5.0f} {lam:7.0f} {conf:>8} {m['gospa']:7.2f} {m['localisation']:6.2f} "
                      f"{m['missed']:6.2f} {m['false']:7.2f} {per10:9.2f} {m['n_missed']:6.2f} "
                      f"{m['id_changes']:6.2f} {1e3 * m['cost_s']:7.3f}{rel}")
        five = [run(s, rate, 1.0, "score", n_targets=5).cost_s for s in seeds]
        print(f"{rate:5.0f} Hz, 5 targets, clutter 1, score: {1e3 * float(np.mean(five)):.3f} ms per scan "
              f"(worst seed {1e3 * max(five):.3f} ms)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
