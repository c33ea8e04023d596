"""Multi-target track management: initiation, GNN association, coasting, deletion.

``TrackManager`` implements the ``Tracker`` protocol for any number of
tracks. Per batch of detections (grouped by measurement time, oldest
first): every track is predicted to the batch time, detections are
associated with tracks by gated global nearest neighbour
(sensors.tracking.association), paired tracks are updated, and each
unpaired detection starts a *tentative* track unless it lies within the
wider exclusion gate (probability ``exclusion_probability``) of an existing
track (so an outlier of a tracked obstacle does not spawn a twin). A
tentative track is confirmed after ``confirm_updates`` updates; only
confirmed tracks are reported. A track with no detection in a batch coasts
on prediction alone (this is what happens while its obstacle is outside
every sensor's field of view); a confirmed track is deleted after
``max_coast_s`` without an update, a tentative one after
``tentative_max_coast_s``.

Score confirmation (``score``, a sensors.tracking.score.TrackScore; default None keeps the
update count above): each track carries its log-likelihood-ratio score, raised by each
detection it is given and lowered by each scan of the sensor that last updated it in which it
got none (counted only for SPHERICAL scans: a radar reports every target in view each scan,
while a lidar or rangefinder scan covers part of the field of view); a tentative track is
confirmed at the SPRT's upper threshold and deleted at its lower one. ``sensor_scores`` gives
particular sensors their own test (a second radar's field of view) or the update count (None:
beam sensors, whose returns walk over an extended obstacle and fit no point-target likelihood);
a track is confirmed by the rule of the sensor whose detection it takes. The exclusion gate and
the joining of detections of one batch near a track started from an earlier one of it stay as
they are: with the score test and the GNN's non-assignment cost two targets 1-2 m apart
across the line of sight at 60 m get two tracks (tests/sensors/tracking/test_tracking_score.py);
skipping the exclusion gate for radar points was tried and gave duplicate tracks on large
obstacles in the closed loop, whose radar point (the nearest surface point) moves over them.

``predict(t)`` only moves the tracker clock; ``tracks`` reports every
track predicted to it, while the filters stay at their last measurement
time, so detections that arrive late (time stamped t_s, delivered at
t_s + latency) still update them in order. Detections older than a track's
last update (true out-of-sequence) are not used for that track. Speed: LOS-EKF
tracks confirmed by count live in array mode (sensors.tracking.track_rows: one
compiled call per batch); otherwise one detection and Cartesian filters take
``_update_one`` (per-track kernels, no cost matrix), larger batches stacked arrays.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from sensors.detection import Detection, Frame
from sensors.tracking import kalman
from sensors.tracking.association import chi2_threshold, chi2_thresholds, gnn_associate
from sensors.tracking.converted import Conversion, ConvertedMeasurementFilter, batch_update, world_mo1998
from sensors.tracking.gating import costs, costs_one, radar_costs
from sensors.tracking.kalman import CVKalmanFilter
from sensors.tracking.score import TrackScore
from sensors.tracking.track import Track, TrackFilter
from sensors.tracking.track_rows import ArrayMode
from sensors.tracking.validation import check_finite, check_positive, check_spd

# Filters with a Cartesian CV state, predicted, gated and updated with stacked arrays.
_CARTESIAN = (CVKalmanFilter, ConvertedMeasurementFilter)

FilterFactory = Callable[[Detection], "TrackFilter | None"]


def default_filter_factory(q_psd: float = 1.0, initial_velocity_sigma_mps: float = 20.0) -> FilterFactory:
    """Radar (SPHERICAL) or Cartesian (WORLD) -> the line-of-sight EKF (``Conversion.LOS_EKF``,
    the project's recommended radar filter, consistent in the 0.05 rad stress case; takes both);
    WORLD_STATE (ADS-B) -> linear CV KF.

    Other frames (IMAGE needs a focal length: pass a factory building a
    CameraEKF) start no track. An ADS-B track and a radar track of the same
    aircraft are not merged (no track-to-track fusion here).
    """

    def make(det: Detection) -> TrackFilter | None:
        if det.frame in (Frame.SPHERICAL, Frame.WORLD):
            return ConvertedMeasurementFilter(Conversion.LOS_EKF, q_psd, initial_velocity_sigma_mps)
        if det.frame is Frame.WORLD_STATE:
            return CVKalmanFilter(q_psd, initial_velocity_sigma_mps)
        return None

    make.spherical_los = (float(q_psd), float(initial_velocity_sigma_mps))   # (TrackManager's array mode)
    return make


@dataclass(eq=False)
class _Entry:
    track_id: int
    filter: TrackFilter
    t_created_s: float
    t_last_update_s: float
    n_updates: int
    coasting: bool = False
    confirmed: bool = False
    score: float = 0.0
    sensor_id: str = ""


class TrackManager:
    """Tracker over many obstacles (implements sensors.tracking.track.Tracker).

    Args:
        filter_factory: builds an (uninitialised) filter for a detection that
            starts a track, or None to ignore it; default
            ``default_filter_factory()``.
        gate_probability: chi-square gate probability for association.
        exclusion_probability: wider gate inside which an unpaired detection
            does not start a new track.
        confirm_updates: updates (including the first) before a track is reported.
        max_coast_s: coast time [s] after which a confirmed track is deleted.
        tentative_max_coast_s: the same for tentative tracks [s].
        coast_after_s: a track is reported as coasting once the tracker clock
            is this far past its last update [s] (or it missed the last batch).
        score: SPRT confirmation settings (module docstring); None: confirm after
            ``confirm_updates`` updates.
        sensor_scores: with ``score``, the rule of particular sensors by sensor id: their own
            TrackScore (e.g. a second radar's field of view and clutter), or None: their detections
            confirm by update count (``confirm_updates``), as beam sensors should (module docstring);
            a detection of any other sensor uses ``score``.
        arrays: array mode while it applies (``sensors.tracking.track_rows``: the same tracks, one compiled
            call per batch); False: the per-track objects throughout (the reference).
    """

    def __init__(
        self,
        filter_factory: FilterFactory | None = None,
        gate_probability: float = 0.9999,
        exclusion_probability: float = 1.0 - 1e-9,
        confirm_updates: int = 3,
        max_coast_s: float = 5.0,
        tentative_max_coast_s: float = 0.5,
        coast_after_s: float = 0.1,
        score: TrackScore | None = None,
        sensor_scores: Mapping[str, TrackScore | None] | None = None,
        arrays: bool = True,
    ) -> None:
        for name, p in (("gate_probability", gate_probability), ("exclusion_probability", exclusion_probability)):
            if not (isinstance(p, float) and 0.0 < p < 1.0):
                raise ValueError(f"TrackManager.{name} = {p!r}: must be a probability in (0, 1)")
        if exclusion_probability < gate_probability:
            raise ValueError(
                f"TrackManager.exclusion_probability = {exclusion_probability!r}: must be >= gate_probability"
            )
        if isinstance(confirm_updates, bool) or not isinstance(confirm_updates, int) or confirm_updates < 1:
            raise ValueError(f"TrackManager.confirm_updates = {confirm_updates!r}: must be an integer >= 1")
        self.filter_factory = filter_factory or default_filter_factory()
        self.gate_probability = gate_probability
        self.exclusion_probability = exclusion_probability
        self.confirm_updates = confirm_updates
        self.max_coast_s = check_positive("TrackManager", "max_coast_s", max_coast_s)
        self.tentative_max_coast_s = check_positive("TrackManager", "tentative_max_coast_s", tentative_max_coast_s)
        self.coast_after_s = check_positive("TrackManager", "coast_after_s", coast_after_s, allow_zero=True)
        if score is not None and not isinstance(score, TrackScore):
            raise ValueError(f"TrackManager.score = {score!r}: must be a TrackScore or None")
        self.score = score
        self.sensor_scores = dict(sensor_scores or {})
        for sid, sc in self.sensor_scores.items():
            if score is None or not (sc is None or isinstance(sc, TrackScore)):
                raise ValueError(f"TrackManager.sensor_scores[{sid!r}] = {sc!r}: must be a TrackScore or None, "
                                 "and needs score set")
        self._objs: list[_Entry] = []
        self._next_id = 1
        self.t_s = -math.inf
        self.n_tracks_created = 0
        self.n_out_of_sequence = 0   # detections older than a track's last update, dropped (see update)
        self._rows = ArrayMode.for_manager(self, arrays)

    @property
    def _entries(self) -> list[_Entry]:
        """The per-track objects (asked for in array mode: made from the rows, and array mode left for good)."""
        if self._rows is not None:
            self._objs, self._rows = [_Entry(*r[:7], 0.0, r[7]) for r in self._rows.leave()], None
        return self._objs

    @_entries.setter
    def _entries(self, entries: list[_Entry]) -> None:
        self._objs = entries

    def predict(self, t_s: float) -> None:
        """Advance the tracker clock to t_s [s]: ``tracks`` then reports states predicted to t_s.

        The filters themselves stay at their last measurement time, so
        detections delivered late (t_s - latency) can still update them.
        A time before the tracker's raises ValueError.
        """
        if not math.isfinite(t_s) or t_s < self.t_s:
            raise ValueError(f"TrackManager.t_s = {t_s!r}: must be finite and >= the tracker time {self.t_s!r} s")
        self.t_s = float(t_s)
        self._prune()

    def update(self, detections: list[Detection]) -> None:
        """Fold in detections (any number, any sensors); grouped by t_s, oldest first.

        A detection stamped before a track's last update (a slower or later sensor) that falls in
        that track's exclusion gate is dropped and counted (``n_out_of_sequence``): the filters do
        not retrodict, and it must not start a second track on the same obstacle."""
        if len(detections) == 1:
            self._update_group(float(detections[0].t_s), detections)
            return
        groups: dict[float, list[Detection]] = {}
        for d in detections:
            groups.setdefault(float(d.t_s), []).append(d)
        for t in sorted(groups):
            self._update_group(t, groups[t])

    def _update_group(self, t: float, dets: list[Detection]) -> None:
        if self._rows is not None and self._rows.update(t, dets):
            return
        newer = [e for e in self._entries if e.filter.t_s > t]
        if newer:   # out of sequence: older than some track's last update (a late sensor)
            dets = [d for d in dets if not self._explained_by_newer(newer, d, t)]
            if not dets:
                return
        live = [e for e in self._entries if e.filter.t_s <= t]
        if len(dets) == 1 and all([isinstance(e.filter, _CARTESIAN) for e in live]):
            self._update_one(t, live, dets[0])
        else:
            self._update_many(t, live, dets)

    def _update_many(self, t: float, live: list[_Entry], dets: list[Detection]) -> None:
        """Predict ``live`` to t, gate them against ``dets`` with a cost matrix, GNN, update, initiate."""
        cart = [e for e in live if isinstance(e.filter, _CARTESIAN)]
        other = [e for e in live if not isinstance(e.filter, _CARTESIAN)]
        kalman.batch_predict([e.filter for e in cart], t)
        for e in other:
            e.filter.predict(t)
        live = cart + other
        self.t_s = max(self.t_s, t)
        fast = None if other else radar_costs(cart, dets)   # a radar scan: one compiled call
        if fast is not None:
            d2, R, sig = fast
            dim = None   # 3 for every pair: made below only if a detection is left unassigned
        else:
            d2, dim, R = costs(cart, other, dets)
            sig = None
        assoc = gnn_associate(d2, 3 if fast is not None else dim, self.gate_probability)
        updated = set()
        batches: dict[Conversion, tuple[list, list, list]] = {}
        for i, j in assoc.pairs:
            e = live[i]
            counted = self._counted(dets[j].sensor_id)
            if not counted:
                self._score_hit(e, dets[j], float(d2[i, j]), R[j] if i < len(cart) else None)
            if isinstance(e.filter, ConvertedMeasurementFilter) and dets[j].frame is Frame.SPHERICAL:
                fs, ds, ss = batches.setdefault(e.filter.conversion, ([], [], []))
                fs.append(e.filter)
                ds.append(dets[j])
                ss.append(None if sig is None else tuple(sig[j].tolist()))
            else:
                e.filter.update(dets[j])
            e.t_last_update_s = t
            e.n_updates += 1
            e.coasting = False
            if counted and e.n_updates >= self.confirm_updates:
                e.confirmed = True
            updated.add(id(e))
        for fs, ds, ss in batches.values():
            batch_update(fs, ds, None if sig is None else ss)
        for e in live:
            if id(e) not in updated:
                e.coasting = True
        if self.score is not None:
            self._score_misses(live, updated, dets)
        if assoc.unassigned_detections:
            if dim is None:
                dim = np.full(d2.shape, 3, dtype=int)
            excl = chi2_thresholds(self.exclusion_probability, dim) if d2.size else None
            new: list[_Entry] = []
            for j in assoc.unassigned_detections:
                if d2.shape[0] and np.any(d2[:, j] <= excl[:, j]):
                    continue
                if self._join_new_track(new, dets[j]):
                    continue
                e = self._start(dets[j])
                if e is not None:
                    new.append(e)
        self._prune()

    def _update_one(self, t: float, live: list[_Entry], det: Detection) -> None:
        """``_update_group`` for one detection and Cartesian-state tracks only (every sensor tick of
        one return): the same prediction, gate, nearest-neighbour pick, update and initiation,
        with per-track floats instead of cost matrices (one detection: GNN = cheapest gated track)."""
        kalman.batch_predict([e.filter for e in live], t)
        self.t_s = max(self.t_s, t)
        d2, sig, R = costs_one(live, det) if live else ([], None, None)
        gate = chi2_threshold(self.gate_probability, 3)
        best, best_d2 = -1, math.inf
        for i, v in enumerate(d2):
            if v <= gate and v < best_d2:  # the first of equal minima, as np.argmin
                best, best_d2 = i, v
        for i, e in enumerate(live):
            if i != best:
                e.coasting = True
        if best >= 0:
            e = live[best]
            f = e.filter
            counted = self._counted(det.sensor_id)
            if not counted:
                self._score_hit(e, det, best_d2, R)
            if sig is not None and type(f) is ConvertedMeasurementFilter and f.conversion is Conversion.LOS_EKF:
                f._update_los(det, *sig)  # f.update(det) without validating det a second time
            else:
                f.update(det)  # for one track batch_update is f.update
            e.t_last_update_s = t
            e.n_updates += 1
            e.coasting = False
            if counted and e.n_updates >= self.confirm_updates:
                e.confirmed = True
        if self.score is not None:
            self._score_misses(live, {id(live[best])} if best >= 0 else set(), [det])
        if best < 0:
            excl = chi2_threshold(self.exclusion_probability, 3)
            if not any(v <= excl for v in d2):
                self._start(det)
        self._prune()

    def _score_hit(self, e: _Entry, det: Detection, d2: float, R: np.ndarray | None) -> None:
        """Raise e's score by the detection it takes (score.TrackScore.hit; called before the
        update, at the prediction): S = P_pos + R of the Cartesian gate with the clutter density per
        m^3 there, or the filter's own innovation covariance (R None: the spherical EKF) with the
        density per m rad^2 (a camera's image-plane clutter is not modelled: the Cartesian formula
        is used); confirm at the upper threshold."""
        sc = self._score_of(det.sensor_id)
        if R is not None:
            S = e.filter.P[:3, :3] + R
        else:
            _, S = e.filter.innovation(det)
        if S.shape == (3, 3):
            (a, b, c), (d, e_, f), (g, h, i) = S.tolist()
            det_s = a * (e_ * i - f * h) - b * (d * i - f * g) + c * (d * h - e_ * g)
            sign, logdet = (1.0, math.log(det_s)) if det_s > 0.0 else (0.0, 0.0)
        else:
            sign, logdet = np.linalg.slogdet(S)
        if R is None and det.frame is Frame.SPHERICAL:  # S in (r, az, el): the clutter density there
            log_beta = sc.log_spherical_density
        elif det.frame is Frame.SPHERICAL:
            r, _, el = det.value.tolist()
            log_beta = sc.log_density(r, el)
        else:
            log_beta = sc.log_density(float(np.linalg.norm(det.value[:3] - det.sensor_position_m)), 0.0)
        e.score += sc.hit(d2, logdet if sign > 0 else 0.0, S.shape[0], log_beta)
        e.sensor_id = det.sensor_id
        if e.score >= sc.confirm_threshold:
            e.confirmed = True

    def _score_of(self, sensor_id: str) -> TrackScore | None:
        """The SPRT settings of a sensor's detections (``sensor_scores``, else ``score``); None: by count."""
        return self.sensor_scores.get(sensor_id, self.score) if self.sensor_scores else self.score

    def _counted(self, sensor_id: str) -> bool:
        """Whether this sensor's detections confirm a track by update count (no score for it)."""
        return self._score_of(sensor_id) is None

    def _score_misses(self, live: list[_Entry], updated: set[int], dets: list[Detection]) -> None:
        """Lower the score of each tentative track that a SPHERICAL scan of the sensor that last
        updated it did not update (score.TrackScore.miss) and delete it at the lower threshold."""
        scanned = {d.sensor_id for d in dets if d.frame is Frame.SPHERICAL and not self._counted(d.sensor_id)}
        if not scanned:
            return
        dead = set()
        for e in live:
            if not e.confirmed and id(e) not in updated and e.sensor_id in scanned:
                sc = self._score_of(e.sensor_id)
                e.score += sc.miss(self.gate_probability)
                if e.score <= sc.delete_threshold:
                    dead.add(id(e))
        if dead:
            self._entries = [e for e in self._entries if id(e) not in dead]

    def _explained_by_newer(self, newer: list[_Entry], det: Detection, t: float) -> bool:
        """Whether an out-of-sequence detection (stamped t, before the last update of the ``newer``
        tracks) falls inside the exclusion gate of one of them, its state propagated back to t by the
        constant-velocity model (no retrodiction: such a detection is dropped and counted in
        ``n_out_of_sequence``, never allowed to start a second track on the same obstacle). A
        detection that no Cartesian gate can judge (a camera's) is dropped and counted too."""
        if det.frame is Frame.SPHERICAL:
            z, R = world_mo1998(det)
        elif det.frame in (Frame.WORLD, Frame.WORLD_STATE):
            z = check_finite("TrackManager", "detection.value", det.value)[:3]
            R = check_spd("TrackManager", "detection.covariance", det.covariance)[:3, :3]
        else:
            self.n_out_of_sequence += 1
            return True
        excl = chi2_threshold(self.exclusion_probability, 3)
        for e in newer:
            x, P = getattr(e.filter, "x", None), getattr(e.filter, "P", None)
            if x is None or np.shape(x) != (6,):
                continue
            dt = e.filter.t_s - t
            pos = x[:3] - dt * x[3:]
            Ppp = P[:3, :3] - dt * (P[:3, 3:] + P[3:, :3]) + dt * dt * P[3:, 3:]
            nu = z - pos
            if float(nu @ np.linalg.solve(Ppp + R, nu)) <= excl:
                self.n_out_of_sequence += 1
                return True
        return False

    def _join_new_track(self, new: list[_Entry], det: Detection) -> bool:
        """A detection of this batch near a track started from an earlier one of the batch joins it."""
        for e in new:
            try:
                nu, S = e.filter.innovation(det)
            except ValueError:
                continue
            d2 = float(nu @ np.linalg.solve(S, nu))
            if d2 <= chi2_threshold(self.exclusion_probability, nu.shape[0]):
                if d2 <= chi2_threshold(self.gate_probability, nu.shape[0]):
                    if not self._counted(det.sensor_id):
                        self._score_hit(e, det, d2, None)
                    e.filter.update(det)
                    e.n_updates += 1
                    if self._counted(det.sensor_id) and e.n_updates >= self.confirm_updates:
                        e.confirmed = True
                return True
        return False

    def _start(self, det: Detection) -> _Entry | None:
        if (e := self._make_entry(det)) is not None:
            self._entries.append(e)
        return e

    def _make_entry(self, det: Detection) -> _Entry | None:
        """A new track's entry (numbered and counted; ``_start`` adds it)."""
        f = self.filter_factory(det)
        if f is None:
            return None
        f.initialise(det)
        e = _Entry(self._next_id, f, float(det.t_s), float(det.t_s), 1, sensor_id=det.sensor_id)
        e.confirmed = (self.confirm_updates <= 1 if self._counted(det.sensor_id)
                       else self._score_of(det.sensor_id).confirm_threshold <= 0.0)
        self._next_id += 1
        self.n_tracks_created += 1
        return e

    def _adopt(self, new: list[_Entry]) -> None:
        """Array mode's new entries of a batch, in order (array mode left if the rows cannot hold one); prune."""
        if not self._rows.add(new):
            self._entries.extend(new)
        self._prune()

    def _prune(self) -> None:
        if self._rows is not None:
            self._rows.prune()
            return
        keep = []
        for e in self._entries:
            limit = self.max_coast_s if e.confirmed else self.tentative_max_coast_s
            if self.t_s - e.t_last_update_s <= limit:
                keep.append(e)
        self._entries = keep

    def _snapshot(self, e: _Entry) -> Track:
        f = e.filter
        t = max(self.t_s, f.t_s)
        if t > f.t_s and isinstance(f, _CARTESIAN):
            x, P = kalman.predict(f.x, f.P, t - f.t_s, f.q_psd)
            if x.dtype == np.float64 and P.dtype == np.float64:   # new arrays, the track's own: no copy
                return self._track(e, x, P, t)
        elif t > f.t_s:
            g = copy.deepcopy(f)
            g.predict(t)
            x, P = g.x, g.P
        else:
            x, P = f.x, f.P
        return self._track(e, np.array(x, dtype=float), np.array(P, dtype=float), t)

    def _track(self, e: _Entry, x: np.ndarray, P: np.ndarray, t: float) -> Track:
        """Track(...) of these fields, its ``__dict__`` filled at once (a frozen dataclass without
        ``__post_init__``: what its ``__init__`` stores, without one ``object.__setattr__`` per field)."""
        tr = object.__new__(Track)
        tr.__dict__.update(
            track_id=e.track_id,
            state=x,
            covariance=P,
            t_s=float(t),
            t_last_update_s=e.t_last_update_s,
            n_updates=e.n_updates,
            age_s=float(t) - e.t_created_s,
            coasting=e.coasting or t - e.t_last_update_s > self.coast_after_s,
            confirmed=e.confirmed,
        )
        return tr

    @property
    def tracks(self) -> list[Track]:
        """Confirmed tracks (snapshots)."""
        if self._rows is not None:
            return self._rows.tracks(True)
        return [self._snapshot(e) for e in self._entries if e.confirmed]

    @property
    def all_tracks(self) -> list[Track]:
        """Confirmed and tentative tracks (snapshots)."""
        if self._rows is not None:
            return self._rows.tracks(False)
        return [self._snapshot(e) for e in self._entries]
