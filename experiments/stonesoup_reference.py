"""Stone Soup's GNN tracker as an outside reference for ``experiments.benchmark_multitarget``.

Stone Soup (the UK Dstl's open tracking framework, ``pip install stonesoup``, an optional benchmark
dependency in the ``bench`` extra) is assembled from its own components with the settings of the
project's shipped ``[tracking]`` table (head_on.toml):

- motion: nearly constant velocity per axis (``ConstantVelocity``), white-acceleration PSD q = 1 m^2/s^3;
- measurement: ``CartesianToElevationBearingRange`` (elevation, bearing, range; the radar at the origin
  looking along +x, so bearing = atan2(y, x) and elevation = asin(z / r) as ``sensors.detection``), EKF
  predictor and updater;
- association: ``GNNWith2DAssignment`` over a Mahalanobis ``DistanceHypothesiser`` whose missed distance
  is the chi-square gate of probability 0.9999 in 3 dimensions;
- initiation: ``MultiMeasurementInitiator`` with 3 points (the prior's velocity sigma 20 m/s), a
  tentative track dropped 0.5 s after its last update; confirmed tracks dropped after 5 s of coasting
  (``UpdateTimeDeleter``).

``StoneSoupGNN`` has the calls the benchmark makes on a ``TrackManager`` (``update(detections)``,
``predict(t_s)``, ``tracks`` with ``track_id`` and ``position_m``), so both trackers see the same
detections in the same order. Nothing of Stone Soup is copied into the project; it is only called.
"""

from __future__ import annotations

import datetime
import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

EPOCH = datetime.datetime(2026, 1, 1)


def available() -> bool:
    """Whether Stone Soup is installed (the ``bench`` extra)."""
    try:
        import stonesoup  # noqa: F401
    except ImportError:
        return False
    return True


def version() -> str:
    import stonesoup

    return str(stonesoup.__version__)


@dataclass(frozen=True)
class TrackView:
    """One reported track: its id and its position [m]."""

    track_id: int
    position_m: np.ndarray


class StoneSoupGNN:
    """Stone Soup's GNN multi-target tracker with matched settings (module docstring)."""

    def __init__(self, sigmas: tuple[float, float, float], process_noise_psd: float = 1.0,
                 initial_velocity_sigma_mps: float = 20.0, gate_probability: float = 0.9999,
                 confirm_updates: int = 3, tentative_coast_s: float = 0.5, max_coast_s: float = 5.0) -> None:
        from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
        from stonesoup.deleter.time import UpdateTimeDeleter
        from stonesoup.hypothesiser.distance import DistanceHypothesiser
        from stonesoup.initiator.simple import MultiMeasurementInitiator
        from stonesoup.measures import Mahalanobis
        from stonesoup.models.measurement.nonlinear import CartesianToElevationBearingRange
        from stonesoup.models.transition.linear import CombinedLinearGaussianTransitionModel, ConstantVelocity
        from stonesoup.predictor.kalman import ExtendedKalmanPredictor
        from stonesoup.types.state import GaussianState
        from stonesoup.updater.kalman import ExtendedKalmanUpdater

        s_r, s_az, s_el = (float(x) for x in sigmas)
        self.measurement_model = CartesianToElevationBearingRange(
            ndim_state=6, mapping=(0, 2, 4), noise_covar=np.diag([s_el ** 2, s_az ** 2, s_r ** 2]))
        transition = CombinedLinearGaussianTransitionModel([ConstantVelocity(process_noise_psd)] * 3)
        predictor = ExtendedKalmanPredictor(transition)
        self.updater = ExtendedKalmanUpdater(self.measurement_model)
        gate = math.sqrt(chi2.ppf(gate_probability, 3))
        hypothesiser = DistanceHypothesiser(predictor, self.updater, measure=Mahalanobis(), missed_distance=gate)
        self.associator = GNNWith2DAssignment(hypothesiser)
        self.deleter = UpdateTimeDeleter(datetime.timedelta(seconds=max_coast_s))
        v2 = initial_velocity_sigma_mps ** 2
        prior = GaussianState(np.zeros((6, 1)), np.diag([0.0, v2, 0.0, v2, 0.0, v2]))
        self.initiator = MultiMeasurementInitiator(
            prior_state=prior, measurement_model=self.measurement_model,
            deleter=UpdateTimeDeleter(datetime.timedelta(seconds=tentative_coast_s)),
            data_associator=GNNWith2DAssignment(DistanceHypothesiser(predictor, self.updater, measure=Mahalanobis(),
                                                                     missed_distance=gate)),
            updater=self.updater, min_points=confirm_updates)
        self._tracks: set = set()
        self._ids: dict[str, int] = {}
        self._pending: list = []

    def update(self, detections) -> None:
        """Queue one scan's detections (``sensors.detection.Detection``, spherical (r, az, el) at the origin)."""
        self._pending = list(detections)

    def predict(self, t_s: float) -> None:
        """Run one scan at t_s [s] with the queued detections (Stone Soup's MultiTargetTracker step)."""
        from stonesoup.types.detection import Detection as SSDetection

        time = EPOCH + datetime.timedelta(seconds=float(t_s))
        dets = {SSDetection(np.array([[d.value[2]], [d.value[1]], [d.value[0]]]), timestamp=time,
                            measurement_model=self.measurement_model) for d in self._pending}
        self._pending = []
        associations = self.associator.associate(self._tracks, dets, time)
        used = set()
        for track, hyp in associations.items():
            if hyp:
                track.append(self.updater.update(hyp))
                used.add(hyp.measurement)
            else:
                track.append(hyp.prediction)
        self._tracks -= self.deleter.delete_tracks(self._tracks)
        self._tracks |= self.initiator.initiate(dets - used, time)

    @property
    def tracks(self) -> list[TrackView]:
        """The confirmed tracks (Stone Soup reports a track once its initiator has confirmed it)."""
        out = []
        for tr in self._tracks:
            tid = self._ids.setdefault(tr.id, len(self._ids) + 1)  # Stone Soup's uuid -> 1, 2, ...
            out.append(TrackView(tid, np.asarray(tr.state_vector, dtype=float).ravel()[[0, 2, 4]]))
        return sorted(out, key=lambda v: v.track_id)
