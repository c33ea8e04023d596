"""Linear constant-velocity Kalman filter in 3-D (thesis eqs 4.1-4.5, 4.15-4.16 in 3-D).

State (x, y, z, vx, vy, vz) in the world frame [m, m/s]. Process noise is
continuous white-noise acceleration with power spectral density ``q_psd``
[m^2/s^3] on each axis, discretised exactly:
``Q = q [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]`` (the same as
``filterpy.common.Q_continuous_white_noise(2, dt, q, block_size=3)``).
The thesis's 2-D state (4.15) gains z and vz; nothing else changes.

The low-level functions ``predict`` and ``update_position`` broadcast over
leading dimensions, so the same code updates one track ((6,), (6, 6)) or a
stack of N tracks ((N, 6), (N, 6, 6)) in one call; F and Q are cached per
(dt, q).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from sensors.detection import Detection, Frame
from sensors.tracking.kernels import c64, cv_predict_into, cv_predict_many
from sensors.tracking.validation import check_finite, check_positive, check_spd, check_time_step

_I3 = np.eye(3)


@lru_cache(maxsize=256)
def transition(dt_s: float) -> np.ndarray:
    """Constant-velocity state transition Phi (6, 6) for a step of dt_s [s] (eq. 4.15 in 3-D)."""
    F = np.eye(6)
    F[0, 3] = F[1, 4] = F[2, 5] = dt_s
    F.setflags(write=False)
    return F


def inv3(S: np.ndarray) -> np.ndarray:
    """Inverse of a 3x3 matrix (or a stack (..., 3, 3)) by the adjugate formula.

    Several times faster than numpy.linalg.inv for these sizes; the caller
    guarantees S is positive definite (an innovation covariance).
    """
    if S.ndim == 2:
        (a, b, c), (d, e, f), (g, h, i) = S.tolist()
        A = e * i - f * h
        B = f * g - d * i
        C = d * h - e * g
        r = 1.0 / (a * A + b * B + c * C)
        return np.array(
            [
                [A * r, (c * h - b * i) * r, (b * f - c * e) * r],
                [B * r, (a * i - c * g) * r, (c * d - a * f) * r],
                [C * r, (b * g - a * h) * r, (a * e - b * d) * r],
            ]
        )
    a, b, c = S[..., 0, 0], S[..., 0, 1], S[..., 0, 2]
    d, e, f = S[..., 1, 0], S[..., 1, 1], S[..., 1, 2]
    g, h, i = S[..., 2, 0], S[..., 2, 1], S[..., 2, 2]
    A = e * i - f * h
    B = f * g - d * i
    C = d * h - e * g
    r = 1.0 / (a * A + b * B + c * C)
    out = np.empty_like(S)
    out[..., 0, 0], out[..., 1, 0], out[..., 2, 0] = A * r, B * r, C * r
    out[..., 0, 1], out[..., 1, 1], out[..., 2, 1] = (c * h - b * i) * r, (a * i - c * g) * r, (b * g - a * h) * r
    out[..., 0, 2], out[..., 1, 2], out[..., 2, 2] = (b * f - c * e) * r, (c * d - a * f) * r, (a * e - b * d) * r
    return out


@lru_cache(maxsize=256)
def process_noise(dt_s: float, q_psd: float) -> np.ndarray:
    """White-noise-acceleration process noise Q (6, 6) for a step of dt_s [s], PSD q [m^2/s^3]."""
    Q = np.zeros((6, 6))
    Q[:3, :3] = _I3 * (q_psd * dt_s**3 / 3.0)
    Q[:3, 3:] = Q[3:, :3] = _I3 * (q_psd * dt_s**2 / 2.0)
    Q[3:, 3:] = _I3 * (q_psd * dt_s)
    Q.setflags(write=False)
    return Q


def predict(x: np.ndarray, P: np.ndarray, dt_s: float, q_psd: float) -> tuple[np.ndarray, np.ndarray]:
    """Kalman prediction (eqs 4.4-4.5) over dt_s [s]; x (..., 6), P (..., 6, 6).

    One track (x (6,), P (6, 6), float64) takes the compiled ``kernels.cv_predict`` (the same
    algebra written by blocks); a stack takes ``F P F^T + Q`` with arrays.
    """
    if x.ndim == 1 and P.ndim == 2:
        xn, Pn = _empty(6), _empty((6, 6))
        cv_predict_into(c64(x), c64(P), float(dt_s), float(q_psd), xn, Pn)
        return xn, Pn
    F = transition(dt_s)
    return x @ F.T, F @ P @ F.T + process_noise(dt_s, q_psd)


def update_position(
    x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Kalman update (eqs 4.1-4.3) with a Cartesian position measurement, H = [I 0].

    Args: x (..., 6), P (..., 6, 6), z (..., 3) [m], R (..., 3, 3) [m^2].
    Returns: (x+, P+, innovation nu (..., 3), innovation covariance S (..., 3, 3)).
    """
    if x.ndim == 1:
        PHt = P[:, :3]
        S = P[:3, :3] + R
        nu = z - x[:3]
        K = PHt @ inv3(S)
        x_new = x + K @ nu
        P_new = P - K @ PHt.T
        return x_new, 0.5 * (P_new + P_new.T), nu, S
    PHt = P[..., :, :3]
    S = P[..., :3, :3] + R
    nu = z - x[..., :3]
    K = PHt @ inv3(S)
    x_new = x + (K @ nu[..., None])[..., 0]
    P_new = P - K @ np.swapaxes(PHt, -1, -2)
    P_new = 0.5 * (P_new + np.swapaxes(P_new, -1, -2))
    return x_new, P_new, nu, S


def update_linear(
    x: np.ndarray, P: np.ndarray, nu: np.ndarray, H: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """General Kalman/EKF update (eqs 4.1-4.3, 4.11) given the innovation nu = z - h(x).

    Args: x (..., n), P (..., n, n), nu (..., m), H (..., m, n), R (..., m, m).
    Returns: (x+, P+, S).
    """
    Ht = np.swapaxes(H, -1, -2)
    PHt = P @ Ht
    S = H @ PHt + R
    K = PHt @ np.linalg.inv(S)
    x_new = x + (K @ nu[..., None])[..., 0]
    P_new = P - K @ np.swapaxes(PHt, -1, -2)
    P_new = 0.5 * (P_new + np.swapaxes(P_new, -1, -2))
    return x_new, P_new, S


class CVKalmanFilter:
    """Linear CV Kalman filter for Cartesian world detections (lidar, rangefinder, ADS-B).

    Accepts ``Frame.WORLD`` detections (position, H = [I 0]) and
    ``Frame.WORLD_STATE`` detections (position and velocity, H = I).

    Args:
        q_psd: process-noise PSD [m^2/s^3] per axis (white-noise acceleration).
        initial_velocity_sigma_mps: 1-sigma of the unknown initial velocity
            per axis when initialising from a position-only detection [m/s].
    """

    def __init__(self, q_psd: float = 1.0, initial_velocity_sigma_mps: float = 20.0) -> None:
        self.q_psd = check_positive("CVKalmanFilter", "q_psd", q_psd, allow_zero=True)
        self.initial_velocity_sigma_mps = check_positive(
            "CVKalmanFilter", "initial_velocity_sigma_mps", initial_velocity_sigma_mps
        )
        self.x = np.zeros(6)
        self.P = np.eye(6)
        self.t_s = 0.0
        self.initialised = False

    def _measurement(self, det: Detection) -> tuple[np.ndarray, np.ndarray]:
        if det.frame not in (Frame.WORLD, Frame.WORLD_STATE):
            raise ValueError(
                f"CVKalmanFilter.detection.frame = {det.frame}: must be Frame.WORLD or Frame.WORLD_STATE"
            )
        z = check_finite("CVKalmanFilter", "detection.value", det.value)
        R = check_spd("CVKalmanFilter", "detection.covariance", det.covariance)
        return z, R

    def initialise(self, detection: Detection) -> None:
        """Start from one detection: position from it, velocity 0 +- initial_velocity_sigma_mps."""
        z, R = self._measurement(detection)
        self.t_s = float(detection.t_s)
        if detection.frame is Frame.WORLD_STATE:
            self.x = z.copy()
            self.P = R.copy()
        else:
            self.x = np.concatenate([z, np.zeros(3)])
            self.P = np.zeros((6, 6))
            self.P[:3, :3] = R
            self.P[3:, 3:] = _I3 * self.initial_velocity_sigma_mps**2
        self.initialised = True

    def predict(self, t_s: float) -> None:
        """Propagate to t_s [s]; t_s before the filter time raises ValueError."""
        dt = check_time_step("CVKalmanFilter", t_s - self.t_s)
        if dt > 0.0:
            self.x, self.P = predict(self.x, self.P, dt, self.q_psd)
        self.t_s = float(t_s)

    def innovation(self, detection: Detection) -> tuple[np.ndarray, np.ndarray]:
        """Innovation and its covariance for ``detection`` at the current prediction."""
        z, R = self._measurement(detection)
        if detection.frame is Frame.WORLD_STATE:
            return z - self.x, self.P + R
        return z - self.x[:3], self.P[:3, :3] + R

    def update(self, detection: Detection) -> None:
        """Measurement update (the filter must already be predicted to detection.t_s)."""
        z, R = self._measurement(detection)
        if detection.frame is Frame.WORLD_STATE:
            self.x, self.P, _ = update_linear(self.x, self.P, z - self.x, np.eye(6), R)
        else:
            self.x, self.P, _, _ = update_position(self.x, self.P, z, R)


_empty = np.empty
_STACK_FROM = 8  # tracks from which batch_predict stacks them (on the 2-core test machine: 10 tracks 13.4 us stacked vs 14.5 one by one, 6 tracks 9.6 vs 8.0)


def batch_predict(filters: list, t_s: float) -> None:
    """Predict many CV filters (objects with x, P, t_s, q_psd) to t_s; equals ``f.predict(t_s)`` on each.

    One by one with the compiled single-track kernel for up to ``_STACK_FROM - 1`` tracks; from
    ``_STACK_FROM`` on, stacked through one compiled call (kernels.cv_predict_many: the same
    arithmetic), each filter then holding its row of the stacked result.
    """
    t_s = float(t_s)
    if len(filters) >= _STACK_FROM:
        dts = [t_s - f.t_s for f in filters]
        if all(0.0 <= dt < math.inf for dt in dts) and all(f.x.shape == (6,) for f in filters):
            X, P = cv_predict_many(np.array([f.x for f in filters]), np.array([f.P for f in filters]),
                                   np.array(dts), np.array([float(f.q_psd) for f in filters]))
            for i, (f, dt) in enumerate(zip(filters, dts)):
                if dt > 0.0:
                    f.x, f.P = X[i], P[i]
                    if hasattr(f, "_cache"):
                        f._cache = None
                f.t_s = t_s
            return
    for f in filters:
        dt = t_s - f.t_s
        if not 0.0 <= dt < math.inf:
            check_time_step(type(f).__name__, dt)  # raises
        if dt > 0.0:
            x, P = f.x, f.P
            if x.ndim == 1:   # cv_predict (into new arrays)
                f.x, f.P = xn, Pn = _empty(6), _empty((6, 6))
                cv_predict_into(x, P, dt, f.q_psd, xn, Pn)
            else:
                f.x, f.P = predict(x, P, dt, f.q_psd)
            if hasattr(f, "_cache"):
                f._cache = None
        f.t_s = t_s
