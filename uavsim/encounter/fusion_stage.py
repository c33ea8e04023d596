"""Window fusion of detections seen by several sensors (thesis eqs 5.1-5.7 through sensors.fusion), between
the sensors and the tracker of an encounter."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from sensors.detection import Detection, Frame
from sensors.fusion import FusionMethod, make_fusion, relative_measurement
from uavsim.encounter.outputs import world_point
from uavsim.flight.runner import Runner


class FusionStage:
    """Buffers detections (``add``); every fusion window (``tick``, a runner hook) groups the window's
    detections by world point within ``fusion_radius_m``, pairs the sensors' detections of a group newest
    first (each used once), fuses each set into one WORLD detection with the fusion rule of the nearest
    track, and hands the result and the unpaired detections to ``track``."""

    def __init__(self, method: str, radius_m: float, tracker: Any, track: Callable[[list[Detection]], Any]) -> None:
        self.method = FusionMethod(method)
        self.radius_m = float(radius_m)
        self.tracker, self.track = tracker, track
        self.rules: dict[int, Any] = {}
        self.buffer: list[Detection] = []
        self.n_fused = 0  # fused detections given to the tracker
        self.n_superseded = 0  # detections replaced by a fused one

    def add(self, dets: list[Detection]) -> None:
        self.buffer.extend(dets)

    def tick(self, t_s: float, runner: Runner) -> None:
        """Fuse the window's detections of one obstacle seen by several sensors (sensors.fusion).

        Adapter: sensors.fusion measures each detection relative to its own
        sensor's position, so detections from sensors at different mounts
        (nose, wing tips 1.9 m apart) would be averaged about different
        origins. Each is therefore first re-expressed as a WORLD point whose
        reference is the aircraft CG (sensor_position_m = CG), so every
        relative vector shares one origin and position = CG + relative is
        the world point.
        """
        if not self.buffer:
            return
        dets, self.buffer = self.buffer, []
        cg = runner.position
        pts = np.array([world_point(d) for d in dets])
        groups: list[list[int]] = []
        for j in range(len(dets)):
            for g in groups:
                if np.linalg.norm(pts[j] - pts[g[0]]) <= self.radius_m:
                    g.append(j)
                    break
            else:
                groups.append([j])
        out: list[Detection] = []
        v = runner.velocity
        for g in groups:
            per: dict[str, list[int]] = {}
            for j in sorted(g, key=lambda k: dets[k].t_s):
                per.setdefault(dets[j].sensor_id, []).append(j)
            n = min(len(x) for x in per.values()) if len(per) >= 2 else 0
            used: set[int] = set()
            for i in range(1, n + 1):  # pair the sensors' detections newest first, each used once
                members = [x[-i] for x in per.values()]
                used.update(members)
                t_f = max(dets[j].t_s for j in members)
                cg_f = cg - v * (runner.time_s - t_f)  # the CG at the fused time
                common = []
                for j in members:
                    rel, cov = relative_measurement(dets[j])
                    common.append(Detection(dets[j].t_s, dets[j].sensor_id, Frame.WORLD,
                                            dets[j].sensor_position_m + rel, cov, sensor_position_m=cg_f))
                f = self._rule(pts[g[0]], t_s).fuse(common, cg_f)
                out.append(Detection(f.t_s, "fusion", Frame.WORLD, f.position_m, f.covariance, sensor_position_m=cg_f))
                self.n_fused += 1
                self.n_superseded += len(members)
            out.extend(dets[j] for j in g if j not in used)
        if out:
            self.track(out)

    def _rule(self, point: np.ndarray, t_s: float) -> Any:
        """The fusion rule of the track nearest ``point`` (the weighted filter keeps per-obstacle history)."""
        best, best_d = None, self.radius_m * 2.0
        for tr in self.tracker.tracks:
            d = float(np.linalg.norm(tr.position_m + tr.velocity_mps * (t_s - tr.t_s) - point))
            if d <= best_d:
                best, best_d = tr.track_id, d
        if best is None:
            return make_fusion(self.method)
        if best not in self.rules:
            self.rules[best] = make_fusion(self.method)
        return self.rules[best]
