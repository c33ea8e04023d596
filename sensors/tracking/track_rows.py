"""TrackManager's array mode: its LOS-EKF tracks as rows of arrays, updated by compiled kernels.

A track manager whose tracks are all line-of-sight EKFs (``ConvertedMeasurementFilter`` with
``Conversion.LOS_EKF``: what ``default_filter_factory`` and the closed loop's ``los_ekf`` tracker
build for a radar or laser return) and that confirms by update count keeps them here, one row each
in the order of its entries (the layout of ``sensors.tracking.rows_kernels``). A batch of SPHERICAL
detections then takes one compiled call (``rows_update_one`` for one detection,
``rows_update_scan`` for a radar scan) instead of a Python loop over the tracks: prediction, gate,
assignment, LOS-EKF update, coasting, confirmation and pruning, with the one-track kernels of the
object path in its order, so the tracks are the object path's bit for bit
(tests/sensors/tracking/test_track_rows.py). What needs Python stays in the manager's own code:
starting a track (the filter factory), joining a detection to a track started earlier in its scan,
the solver of a contested assignment.

``TrackManager`` leaves array mode for good (its entries made from the rows, ``leave``) at the first
batch that needs the general path: another frame, a detection older than a track's filter, a detection
that fails the compiled checks, a new filter other than the rows' LOS-EKF. A manager with score
confirmation never enters it.
"""

from __future__ import annotations

import math

import numpy as np

from sensors.detection import Detection, Frame
from sensors.tracking import rows_kernels as _rk
from sensors.tracking.association import chi2_threshold, chi2_thresholds, gnn_associate
from sensors.tracking.converted import Conversion, ConvertedMeasurementFilter, spherical_sigmas
from sensors.tracking.gating import costs
from sensors.tracking.kernels import c64, radar_gate
from sensors.tracking.track import Track

_CAP = 16


class ArrayMode:
    """The rows of a ``TrackManager`` (``owner``) in array mode, ``n`` of them in use: X (6,) state
    [m, m/s], P (6, 6), F = (filter time, last update, creation) [s], I = (updates, track id, sensor),
    B = (coasting, confirmed); the sensor, of the track's first detection, as its index in ``sensors``.

    ``q_psd``, ``sigma0``: the LOS-EKF's process noise [m^2/s^3] and initial velocity sigma [m/s], as
    the owner's filter factory declares them (``spherical_los``). The owner's settings are read once
    (they are its constructor's arguments)."""

    def __init__(self, owner, q_psd: float, sigma0: float) -> None:
        self.owner, self.q_psd, self.sigma0 = owner, float(q_psd), float(sigma0)
        self.n = 0
        self.t_max = -math.inf   # the latest filter time of any row (each batch predicts every row to its time)
        self.sensors: list[str] = []   # the sensor ids met, by index (I[:, 2])
        # the kernels' par: q, gate, exclusion gate, confirm updates, coast limits, the tracker time
        self.par = np.array([self.q_psd, chi2_threshold(owner.gate_probability, 3),
                             chi2_threshold(owner.exclusion_probability, 3), owner.confirm_updates,
                             owner.max_coast_s, owner.tentative_max_coast_s, 0.0])
        self._alloc(_CAP)

    @staticmethod
    def for_manager(owner, arrays: bool) -> ArrayMode | None:
        """The owner's array mode, or None where it does not apply (asked off, a score, a factory that
        does not declare ``spherical_los``)."""
        los = getattr(owner.filter_factory, "spherical_los", None)
        if not arrays or owner.score is not None or owner.sensor_scores or los is None:
            return None
        return ArrayMode(owner, *los)

    def _alloc(self, cap: int) -> None:
        old = getattr(self, "X", None) is not None and (self.X, self.P, self.F, self.I, self.B)
        self.X, self.P = np.zeros((cap, 6)), np.zeros((cap, 6, 6))
        # (B and keep as bytes: a compiled caller that holds their addresses reads them so, uint8)
        self.F, self.I, self.B = np.zeros((cap, 3)), np.zeros((cap, 3), np.int64), np.zeros((cap, 2), np.uint8)
        self.keep = np.zeros(cap, np.uint8)
        self._Ts, self._idx = np.empty(cap), np.empty(cap, np.int64)
        if old:
            for new, o in zip((self.X, self.P, self.F, self.I, self.B), old):
                new[:self.n] = o[:self.n]

    # ------------------------------------------------------------ rows
    def prune(self) -> None:
        """``TrackManager._prune`` of the rows (order kept)."""
        if self.n:
            o = self.owner
            self.n = (_rk.rows_prune(self.X, self.P, self.F, self.I, self.B, self.keep, self.n, o.t_s, o.max_coast_s,
                                     o.tentative_max_coast_s))

    def add(self, new: list) -> bool:
        """New entries (made by the owner) as the last rows, in order; False (nothing added) if one is not
        a LOS-EKF of the rows' settings."""
        for e in new:
            f = e.filter
            if not (type(f) is ConvertedMeasurementFilter and f.conversion is Conversion.LOS_EKF
                    and f.q_psd == self.q_psd and f.initial_velocity_sigma_mps == self.sigma0
                    and f.x.shape == (6,) and f.P.shape == (6, 6)):
                return False
        for e in new:
            if self.n == self.X.shape[0]:
                self._alloc(2 * self.n)
            i, f = self.n, e.filter
            self.X[i], self.P[i] = f.x, f.P
            self.F[i] = (f.t_s, e.t_last_update_s, e.t_created_s)
            if e.sensor_id not in self.sensors:
                self.sensors.append(e.sensor_id)
            self.I[i] = (e.n_updates, e.track_id, self.sensors.index(e.sensor_id))
            self.B[i] = (e.coasting, e.confirmed)
            self.n += 1
            self.t_max = max(self.t_max, f.t_s)
        return True

    def leave(self) -> list[tuple]:
        """The rows as the owner's entries would hold them: (track id, filter, created, last update,
        updates, coasting, confirmed, sensor id) each, the filter a LOS-EKF of its own copies."""
        out = []
        for i in range(self.n):
            f = ConvertedMeasurementFilter(Conversion.LOS_EKF, self.q_psd, self.sigma0)
            t_f, t_u, t_c = self.F[i].tolist()
            n_u, tid, sensor = self.I[i].tolist()
            co, cf = self.B[i].tolist()
            f.x, f.P, f.t_s, f.initialised = self.X[i].copy(), self.P[i].copy(), t_f, True
            out.append((tid, f, t_c, t_u, n_u, bool(co), bool(cf), self.sensors[sensor]))
        return out

    # ------------------------------------------------------------ updates
    def update(self, t: float, dets: list[Detection]) -> bool:
        """``TrackManager._update_group`` in array mode; False (nothing changed) where the batch needs the
        object path: a detection not SPHERICAL, or older than a row, or failing the compiled checks."""
        for d in dets:
            if d.frame is not Frame.SPHERICAL:
                return False
        if not math.isfinite(t) or (t < self.t_max and self.n and float(self.F[:self.n, 0].max()) > t):
            return False
        return self._one(t, dets[0]) if len(dets) == 1 else self._scan(t, dets)

    def _batch_done(self, t: float) -> None:
        o = self.owner
        o.t_s = max(o.t_s, t)
        self.t_max = max(self.t_max, t)

    def _one(self, t: float, det: Detection) -> bool:
        """``_update_one``: one compiled call, then the start of a track if one is due."""
        val, cov = c64(det.value), c64(det.covariance)
        if val.shape != (3,) or cov.shape != (3, 3):
            return False
        o, par = self.owner, self.par
        par[6] = o.t_s
        best, m, pruned = _rk.rows_update_one(self.X, self.P, self.F, self.I, self.B, self.keep, self.n, t, val, cov,
                                              c64(det.sensor_position_m), c64(det.sensor_rotation), par)
        if best == -2:   # the object path judges it (its checks raise, naming the field; its state as it leaves it)
            return False
        self._batch_done(t)
        self.n = m
        if pruned:
            return True
        e = o._make_entry(det)   # (best == -1: no track took it and none is near it)
        o._adopt([] if e is None else [e])
        return True

    def _scan(self, t: float, dets: list[Detection]) -> bool:
        """``_update_many`` of a scan: at most 16 detections and 64 pairs (where ``gating.radar_costs`` takes
        it) in one compiled call unless its assignment needs the solver; else every row predicted in one
        call and gated as ``_update_many`` gates stacked tracks (``radar_gate``, or ``gating.costs``)."""
        n, k = self.n, len(dets)
        stacked = None
        if n and k <= 16 and n * k <= 64:
            try:
                val = np.array([d.value for d in dets], dtype=np.float64)
                cov = np.array([d.covariance for d in dets], dtype=np.float64)
            except ValueError:
                val = cov = None
            if val is not None and val.shape == (k, 3) and cov.shape == (k, 3, 3):
                stacked = (val, cov, np.array([d.sensor_position_m for d in dets], dtype=np.float64),
                           np.array([d.sensor_rotation for d in dets], dtype=np.float64))
        if stacked is not None:
            self.par[6] = self.owner.t_s
            d2, flag = np.empty((n, k)), np.empty(k, np.int64)
            status, m, pruned = _rk.rows_update_scan(self.X, self.P, self.F, self.I, self.B, self.keep, n, t, *stacked,
                                                     self.par, d2, flag, False)
            if status == 1:
                self._batch_done(t)
                self.n = m
                if not pruned:
                    self._start(dets, np.flatnonzero(flag == 2).tolist())
                return True
            if status == 2:   # the rows predicted and gated: the solver assigns
                self._batch_done(t)
                self._assign(t, dets, d2, None, None)
                return True
        _rk.rows_predict(self.X, self.P, self.F, n, t, self.q_psd)
        self._batch_done(t)
        if stacked is not None:
            ok, _, _, sig, d2 = radar_gate(*stacked, self.X[:n], self.P[:n])
            if ok:
                self._assign(t, dets, d2, sig, None)
                return True
        d2, dim, _ = costs(self._views(), [], dets)
        self._assign(t, dets, d2, None, dim)
        return True

    def _assign(self, t: float, dets: list[Detection], d2: np.ndarray, sig: np.ndarray | None,
                dim: np.ndarray | None) -> None:
        """The rest of ``_update_many``, the rows predicted to t and gated: d2, and a radar scan's sigmas
        (``radar_gate``) or the pairs' measurement dimensions (``gating.costs``) or neither (3)."""
        n, o = self.n, self.owner
        assoc = gnn_associate(d2, 3 if dim is None else dim, o.gate_probability)
        pairs = assoc.pairs
        sigs = ([tuple(sig[j].tolist()) for _, j in pairs] if sig is not None
                else [spherical_sigmas("batch_update", dets[j]) for _, j in pairs])
        self.B[:n, 0] = True   # (coasting unless taken below)
        for (i, j), (sr, sa, se) in zip(pairs, sigs):
            d = dets[j]
            _rk.rows_take(self.X, self.P, self.F, self.I, self.B, i, c64(d.value), sr, sa, se, c64(d.sensor_position_m),
                          c64(d.sensor_rotation), t, o.confirm_updates)
        left = assoc.unassigned_detections
        if left:
            excl = chi2_thresholds(o.exclusion_probability, np.full(d2.shape, 3, dtype=int) if dim is None else dim) \
                if d2.size else None
            left = [j for j in left if not (d2.shape[0] and np.any(d2[:, j] <= excl[:, j]))]
        self._start(dets, left)

    def _start(self, dets: list[Detection], js: list[int]) -> None:
        """Detections js of a scan (ascending) start tracks or join one started earlier in it; then prune."""
        o, new = self.owner, []
        for j in js:
            if not o._join_new_track(new, dets[j]):
                e = o._make_entry(dets[j])
                if e is not None:
                    new.append(e)
        o._adopt(new)

    def _views(self) -> list:
        """The rows as entries for ``gating.costs`` (each ``.filter`` a LOS-EKF whose x and P are the row's)."""
        out = []
        for i in range(self.n):
            f = object.__new__(ConvertedMeasurementFilter)
            f.x, f.P = self.X[i], self.P[i]
            e = _RowEntry()
            e.filter = f
            out.append(e)
        return out

    # ------------------------------------------------------------ snapshots
    def tracks(self, confirmed_only: bool) -> list[Track]:
        """``TrackManager._snapshot`` of the rows: each at max(tracker time, its filter time), the states
        of one compiled call (``rows_snapshot``) in new arrays, the same fields."""
        n, o = self.n, self.owner
        Xs, Ps, Ts, idx = np.empty((n, 6)), np.empty((n, 6, 6)), self._Ts, self._idx
        k = _rk.rows_snapshot(self.X, self.P, self.F, self.B, n, o.t_s, self.q_psd, confirmed_only, Xs, Ps, Ts, idx)
        if not k:
            return []
        F, I, B = self.F[:n].tolist(), self.I[:n].tolist(), self.B[:n].tolist()
        out, after = [], o.coast_after_s
        for m, (i, t) in enumerate(zip(idx[:k].tolist(), Ts[:k].tolist())):
            _, t_u, t_c = F[i]
            n_u, tid, _ = I[i]
            co, cf = B[i]
            tr = object.__new__(Track)   # (its fields in __dict__ at once, as TrackManager._track)
            tr.__dict__.update(track_id=tid, state=Xs[m], covariance=Ps[m], t_s=t, t_last_update_s=t_u,
                               n_updates=n_u, age_s=t - t_c, coasting=bool(co) or t - t_u > after, confirmed=bool(cf))
            out.append(tr)
        return out


class _RowEntry:
    """An entry-like holder of a row's filter view (``ArrayMode._views``)."""

    filter: ConvertedMeasurementFilter
