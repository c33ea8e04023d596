"""Speed of the trackers: ``python -m experiments.benchmark_tracking [--repeat N]``.

Prints (no assertions; targets from issue 4: predict + update <= 15 us per
track, 50 tracks updated in <= 0.3 ms, and the closed loop's 90 Hz radar with
5 obstacles):

1. one track, array level: kalman.predict + kalman.update_position;
2. one track, filter objects fed with Detections (predict + update), per variant;
3. 50 tracks at once with stacked arrays: predict + decorrelated conversion + update;
4. TrackManager, 5 obstacles per 90 Hz radar scan (association included), and
   the implied real-time factor of the tracker alone;
5. TrackManager, one detection per call (the closed loop's pattern: each
   sensor tick hands over its one return), 5 obstacles seen in turn at 90 Hz.
"""

from __future__ import annotations

import os
import platform
import time

import numpy as np

from experiments.report import study_parser
from sensors.tracking import kalman
from sensors.tracking.converted import Conversion, ConvertedMeasurementFilter, convert
from sensors.tracking.ekf import SphericalEKF
from sensors.tracking.kalman import CVKalmanFilter
from sensors.tracking.manager import TrackManager
from sensors.tracking.scenario import radar_detection, world_detection

DT = 1.0 / 90.0


CLOCK = time.perf_counter


def _best_of(fn, n: int, repeat: int) -> float:
    """Best mean time per call [s] over ``repeat`` batches of ``n`` calls (clock: CLOCK)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = CLOCK()
        for _ in range(n):
            fn()
        best = min(best, (CLOCK() - t0) / n)
    return best


def bench_array_single(repeat: int) -> float:
    x, P = np.zeros(6), np.eye(6)
    z, R = np.ones(3), np.eye(3) * 0.01

    def step():
        xp, Pp = kalman.predict(x, P, DT, 1.0)
        kalman.update_position(xp, Pp, z, R)

    return _best_of(step, 2000, repeat)


def bench_filter_objects(repeat: int) -> dict[str, float]:
    rng = np.random.default_rng(0)
    out = {}
    n = 1000
    radar = [radar_detection(rng, k * DT, np.array([60.0 - 0.1 * k, 2.0, 1.0]), np.zeros(3), np.eye(3)) for k in range(n + 1)]
    world = [world_detection(rng, k * DT, np.array([60.0 - 0.1 * k, 2.0, 1.0])) for k in range(n + 1)]
    makers = {"cv_kf(world)": (lambda: CVKalmanFilter(), world), "ekf(radar)": (lambda: SphericalEKF(), radar)}
    for c in Conversion:
        makers[f"{c.value}(radar)"] = (lambda c=c: ConvertedMeasurementFilter(c), radar)
    for name, (make, dets) in makers.items():
        best = float("inf")
        for _ in range(repeat):
            f = make()
            f.initialise(dets[0])
            t0 = CLOCK()
            for d in dets[1:]:
                f.predict(d.t_s)
                f.update(d)
            best = min(best, (CLOCK() - t0) / n)
        out[name] = best
    return out


def bench_batch(n_tracks: int, repeat: int) -> float:
    rng = np.random.default_rng(1)
    X = np.zeros((n_tracks, 6))
    X[:, :3] = rng.uniform([20, -20, -10], [110, 20, 10], (n_tracks, 3))
    P = np.broadcast_to(np.eye(6), (n_tracks, 6, 6)).copy()
    meas = np.stack([np.linalg.norm(X[:, :3], axis=1), np.arctan2(X[:, 1], X[:, 0]), np.zeros(n_tracks)], axis=1)
    sensor = np.zeros(3)

    def step():
        Xp, Pp = kalman.predict(X, P, DT, 1.0)
        z, R = convert(Conversion.DECORRELATED, meas[:, 0], meas[:, 1], meas[:, 2], 0.073, 1.5e-3, 1.5e-3,
                       Xp[:, :3] - sensor, Pp[:, :3, :3])
        kalman.update_position(Xp, Pp, z + sensor, R)

    return _best_of(step, 200, repeat)


def bench_manager(repeat: int, n_obstacles: int = 5, n_scans: int = 270) -> float:
    best = float("inf")
    for r in range(repeat):
        rng = np.random.default_rng(r)
        p0 = np.column_stack([np.linspace(40, 110, n_obstacles), np.linspace(-20, 20, n_obstacles), np.zeros(n_obstacles)])
        v = np.array([-10.0, 0.0, 0.0])
        scans = []
        for k in range(n_scans):
            t = k * DT
            sensor = np.array([8.0 * t, 0.0, 0.0])
            scans.append([radar_detection(rng, t, p + v * t, sensor, np.eye(3)) for p in p0])
        tm = TrackManager()
        t0 = CLOCK()
        for dets in scans:
            tm.update(dets)
        best = min(best, (CLOCK() - t0) / n_scans)
        assert len(tm.tracks) == n_obstacles
    return best


def bench_manager_single(repeat: int, n_obstacles: int = 5, n_calls: int = 900) -> float:
    """Mean time of one TrackManager.update call with one detection [s]."""
    best = float("inf")
    for r in range(repeat):
        rng = np.random.default_rng(r)
        p0 = np.column_stack([np.linspace(40, 110, n_obstacles), np.linspace(-20, 20, n_obstacles), np.zeros(n_obstacles)])
        v = np.array([-10.0, 0.0, 0.0])
        calls = []
        for k in range(n_calls):
            t = k * DT
            sensor = np.array([8.0 * t, 0.0, 0.0])
            calls.append([radar_detection(rng, t, p0[k % n_obstacles] + v * t, sensor, np.eye(3))])
        tm = TrackManager()
        t0 = CLOCK()
        for dets in calls:
            tm.update(dets)
        best = min(best, (CLOCK() - t0) / n_calls)
        assert len(tm.tracks) == n_obstacles
    return best


def main(argv: list[str] | None = None) -> int:
    p = study_parser("python -m experiments.benchmark_tracking", "Tracker speed benchmark", out="none", quick=None,
                     seed=None)
    p.add_argument("--repeat", type=int, default=5, help="batches per figure; the best is reported")
    p.add_argument("--cpu", action="store_true",
                   help="time with process CPU time instead of wall-clock (steadier on a shared, overloaded machine)")
    a = p.parse_args(argv)
    global CLOCK
    CLOCK = time.process_time if a.cpu else time.perf_counter
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
          f"{os.cpu_count()} cpus, load {load:.1f}, clock {'process CPU' if a.cpu else 'wall'}")
    print(f"1. one track, arrays: predict + update_position      {1e6 * bench_array_single(a.repeat):8.2f} us  (target <= 15 us)")
    print("2. one track, filter objects with Detections (predict + update):")
    for name, s in bench_filter_objects(a.repeat).items():
        print(f"   {name:28s} {1e6 * s:8.2f} us")
    t50 = bench_batch(50, a.repeat)
    print(f"3. 50 tracks stacked: predict + decorrelated conversion + update  {1e3 * t50:6.3f} ms  "
          f"({1e6 * t50 / 50:.2f} us per track; target <= 0.3 ms)")
    ts = bench_manager(max(1, a.repeat // 2))
    print(f"4. TrackManager, 5 obstacles per 90 Hz scan: {1e3 * ts:6.3f} ms per scan -> tracker alone "
          f"{DT / ts:6.1f} x real time")
    t1 = bench_manager_single(max(1, a.repeat // 2))
    print(f"5. TrackManager, one detection per call, 5 tracks: {1e6 * t1:6.1f} us per call")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
