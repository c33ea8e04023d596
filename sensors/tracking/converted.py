"""Converted-measurement Kalman filters for radar (range, azimuth, elevation), in 3-D.

The radar measures (r, az, el) in its sensor axes (x boresight, y left,
z up; az positive left about +z, el positive up): p = r (cos el cos az,
cos el sin az, sin el). Each variant converts (r_m, az_m, el_m) to a
Cartesian point and a covariance R, rotates both to the world frame with
the detection's sensor pose, and runs the linear CV Kalman filter
(sensors.tracking.kalman). Errors are independent Gaussians of standard
deviation (sigma_r, sigma_az, sigma_el) = sqrt(diag(detection.covariance))
(off-diagonal terms of the spherical covariance are ignored, as in the
thesis). Write lambda_a = exp(-sigma_az^2/2), lambda_e = exp(-sigma_el^2/2).

Variants (``Conversion``):

- STANDARD (thesis eqs 4.21-4.30): z = p(r_m, az_m, el_m) and
  R = J diag(sigma^2) J^T with the Jacobian J of p at the measured values.
  With el = 0 this is exactly eqs 4.28-4.30. Biased when sigma_az r is large
  (E z = lambda_a lambda_e p along x, y).
- UNBIASED (the thesis's eqs 4.31-4.39, which it attributes to Mo et al. 1998): z_u = S * p_m with
  S = (1/(lambda_a lambda_e), 1/(lambda_a lambda_e), 1/lambda_e) (eqs 4.34-4.35
  in 3-D) and R = E[(z_u - p)(z_u - p)^T | r_m, az_m, el_m], the squared
  error averaged with the truth spread about the measurement (true =
  measured - noise). The 3-D form derived here reduces to eqs 4.37-4.39
  with el = 0, sigma_el = 0; e.g. R_xz = (lambda_a^-1 lambda_e^-2 - lambda_a^-1
  - lambda_a) r_m^2 cos az cos el sin el + 1/2 (r_m^2 + sigma_r^2) lambda_a
  lambda_e^4 cos az sin 2el.
- MO_1998 (Mo, Song, Zhou, Sun & Bar-Shalom 1998, eqs 9 and 11a-f there;
  formerly misnamed MUCM): the same z_u, but R is the covariance of z_u
  *given the true position*, cov(z_u | p), averaged over the truth given
  the measurement (true = measured - noise); derived here in 3-D with the
  same moment algebra (the harmonics pick up lambda^4 -> lambda^8 and the
  range term r^2 + sigma_r^2 -> r_m^2 + 2 sigma_r^2), and equal to the
  paper's eqs 11a-f (tests/sensors/tracking/test_tracking_converted.py).
  ``Conversion.MUCM`` and the scenario value "mucm" are deprecated aliases.
- DUAN_2004 (Duan, Han & Li 2004, the "modified unbiased" conversion): the
  point is the conditional mean of the truth given the measurement,
  z_d = E[p | r_m, az_m, el_m] = (lambda_a lambda_e, lambda_a lambda_e,
  lambda_e) * p_m (not Mo's 1/lambda scaling: Duan et al. show that z_u is
  unbiased only conditioned on the truth), and R = cov(p | r_m, az_m, el_m)
  = E[p p^T | measurement] - z_d z_d^T (the moments of ``unbiased_mo``).
- DECORRELATED (after Bordonaro, Willett & Bar-Shalom 2014): the same z_u,
  with cov(z_u | p) taken about the filter's *predicted* position instead
  of the measurement, so R is not correlated with this measurement's error.
  Beyond the paper's point evaluation, R here is cov(z_u | p) averaged over
  the prediction's own uncertainty (its spherical 1-sigma from the
  predicted covariance, correlations ignored), which is the R the linear
  MMSE update needs (innovation covariance P + E[cov(v | p)]). Without that
  average, when the cross-range noise is large (sigma_angle r >> sigma_r)
  the long thin error ellipse is turned by the prediction's angular error
  and the filter is over-confident along the range for seconds after start.
  Falls back to MO_1998 when there is no prediction (initialisation).
- IDENTITY: z = p(r_m, az_m, el_m), R = I [m^2]: the control group of thesis
  Table 7.2 (deliberately wrong covariance).
- LOS_EKF (the recommended radar filter; not a conversion): the filter
  updates with the (r, az, el) measurement itself, by the line-of-sight EKF
  of sensors.tracking.los_ekf (second-order range, range gain restricted to
  the line of sight). Its converted point and covariance (``convert``,
  ``world_measurement``, ``innovation``) are the DECORRELATED ones and serve
  only for gating. It starts at the unbiased point with Mo's covariance
  E[(z_u - p)(z_u - p)^T | measurement], the mean squared error of that
  start given the only data there is (at 0.05 rad its position NEES is
  3.0, against 3.7 with the MO_1998 covariance).

All conversion functions broadcast over leading dimensions.
"""

from __future__ import annotations

import enum
import math
import warnings

import numpy as np

from sensors.detection import Detection, Frame
from sensors.tracking import kalman

# The maths lives in conversion_math; its names are this module's public API too (re-exported).
from sensors.tracking.conversion_math import averaged_cov_given_truth as averaged_cov_given_truth
from sensors.tracking.conversion_math import cartesian_to_spherical as cartesian_to_spherical
from sensors.tracking.conversion_math import duan2004 as duan2004
from sensors.tracking.conversion_math import mo1998 as mo1998
from sensors.tracking.conversion_math import predicted_spherical as predicted_spherical
from sensors.tracking.conversion_math import spherical_jacobian as spherical_jacobian
from sensors.tracking.conversion_math import spherical_to_cartesian as spherical_to_cartesian
from sensors.tracking.conversion_math import standard as standard
from sensors.tracking.conversion_math import unbiased_cov_given_truth as unbiased_cov_given_truth
from sensors.tracking.conversion_math import unbiased_mo as unbiased_mo
from sensors.tracking.conversion_math import unbiased_point as unbiased_point
from sensors.tracking.kernels import c64, los_update_into, mo1998_world_into
from sensors.tracking.validation import check_finite, check_positive, check_spd, check_time_step


class Conversion(enum.Enum):
    """Which converted measurement and covariance a radar filter uses."""

    STANDARD = "standard"
    UNBIASED = "unbiased"
    MO_1998 = "mo1998"
    DUAN_2004 = "duan2004"
    MUCM = "mo1998"  # deprecated alias of MO_1998 (the name it had, wrongly attributed to Duan 2004)
    DECORRELATED = "decorrelated"
    IDENTITY = "identity"
    LOS_EKF = "los_ekf"

    @classmethod
    def _missing_(cls, value):
        if value == "mucm":
            warnings.warn('Conversion("mucm") is deprecated: it is Mo et al. 1998\'s covariance, '
                          'Conversion("mo1998")', DeprecationWarning, stacklevel=2)
            return cls.MO_1998
        return None


def convert(
    conversion: Conversion,
    r, az, el, sr, sa, se,
    predicted_sensor_point: np.ndarray | None = None,
    predicted_sensor_cov: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Converted point and covariance in sensor axes for any variant (broadcasts).

    ``predicted_sensor_point`` (..., 3) [m] and ``predicted_sensor_cov``
    (..., 3, 3) [m^2] are the filter's predicted position and its covariance
    in sensor axes; only DECORRELATED (and LOS_EKF, for gating) uses them (without the covariance it
    evaluates cov(z_u | p) at the predicted point itself).
    """
    if conversion is Conversion.STANDARD:
        return standard(r, az, el, sr, sa, se)
    if conversion is Conversion.UNBIASED:
        return unbiased_mo(r, az, el, sr, sa, se)
    if conversion is Conversion.MO_1998:
        return mo1998(r, az, el, sr, sa, se)
    if conversion is Conversion.DUAN_2004:
        return duan2004(r, az, el, sr, sa, se)
    if conversion is Conversion.DECORRELATED or conversion is Conversion.LOS_EKF:
        if predicted_sensor_point is None:
            return mo1998(r, az, el, sr, sa, se)
        rp, ap, ep, srp, sap, sep = predicted_spherical(predicted_sensor_point, predicted_sensor_cov)
        return unbiased_point(r, az, el, sa, se), averaged_cov_given_truth(rp, ap, ep, sr, sa, se, srp, sap, sep)
    if conversion is Conversion.IDENTITY:
        z, _ = standard(r, az, el, sr, sa, se)
        return z, np.broadcast_to(np.eye(3), z.shape + (3,)).copy()
    raise ValueError(f"convert.conversion = {conversion!r}: must be a sensors.tracking.converted.Conversion")


_USES_PREDICTION = (Conversion.DECORRELATED, Conversion.LOS_EKF)


def spherical_sigmas(owner: str, det: Detection) -> tuple[float, float, float]:
    """(sigma_r [m], sigma_az [rad], sigma_el [rad]) of a SPHERICAL detection, validated."""
    if det.frame is not Frame.SPHERICAL:
        raise ValueError(f"{owner}.detection.frame = {det.frame}: must be Frame.SPHERICAL")
    r = check_finite(owner, "detection.value", det.value)[0]
    if r <= 0.0:
        raise ValueError(f"{owner}.detection.value[0] (range) = {r!r}: must be > 0 m")
    cov = check_spd(owner, "detection.covariance", det.covariance, 3)
    return math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1]), math.sqrt(cov[2, 2])


class ConvertedMeasurementFilter:
    """CV Kalman filter fed with converted radar measurements (one ``Conversion`` variant).

    Accepts ``Frame.SPHERICAL`` detections (converted) and also
    ``Frame.WORLD`` detections (Cartesian points used as they are), so radar
    and lidar returns of one obstacle can update one track.

    Args:
        conversion: which conversion/covariance to use.
        q_psd: process-noise PSD [m^2/s^3] per axis.
        initial_velocity_sigma_mps: 1-sigma of the unknown initial velocity [m/s].
    """

    def __init__(
        self,
        conversion: Conversion = Conversion.DECORRELATED,
        q_psd: float = 1.0,
        initial_velocity_sigma_mps: float = 20.0,
    ) -> None:
        if not isinstance(conversion, Conversion):
            raise ValueError(
                f"ConvertedMeasurementFilter.conversion = {conversion!r}: must be a Conversion member"
            )
        self.conversion = conversion
        self.q_psd = check_positive("ConvertedMeasurementFilter", "q_psd", q_psd, allow_zero=True)
        self.initial_velocity_sigma_mps = check_positive(
            "ConvertedMeasurementFilter", "initial_velocity_sigma_mps", initial_velocity_sigma_mps
        )
        self.x = np.zeros(6)
        self.P = np.eye(6)
        self.t_s = 0.0
        self.initialised = False
        self._cache: tuple | None = None

    def world_measurement(self, det: Detection, use_prediction: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Converted measurement rotated to the world frame: (z [m], R [m^2]).

        The last result is cached per (detection, filter time), so gating and
        then updating with the same detection converts it once.
        """
        key = (id(det), self.t_s, use_prediction and self.initialised)
        if self._cache is not None and self._cache[0] == key and self._cache[1] is det:
            return self._cache[2]
        out = self._world_measurement(det, use_prediction)
        self._cache = (key, det, out)
        return out

    def _world_measurement(self, det: Detection, use_prediction: bool) -> tuple[np.ndarray, np.ndarray]:
        if det.frame is Frame.WORLD:  # a Cartesian hit (lidar, rangefinder) on the same track: used as is
            z = check_finite("ConvertedMeasurementFilter", "detection.value", det.value)
            return z, check_spd("ConvertedMeasurementFilter", "detection.covariance", det.covariance, 3)
        sr, sa, se = spherical_sigmas("ConvertedMeasurementFilter", det)
        rot = det.sensor_rotation
        pred = pred_cov = None
        if use_prediction and self.initialised and self.conversion in _USES_PREDICTION:
            pred = rot.T @ (self.x[:3] - det.sensor_position_m)
            pred_cov = rot.T @ self.P[:3, :3] @ rot
        r, az, el = det.value
        z_s, R_s = convert(self.conversion, r, az, el, sr, sa, se, pred, pred_cov)
        return det.sensor_position_m + rot @ z_s, rot @ R_s @ rot.T

    def initialise(self, detection: Detection) -> None:
        """Start at the converted measurement, velocity 0 +- initial_velocity_sigma_mps.

        LOS_EKF starts a SPHERICAL detection at the unbiased point with Mo's covariance.
        """
        if self.conversion is Conversion.LOS_EKF and detection.frame is Frame.SPHERICAL:
            sr, sa, se = spherical_sigmas("ConvertedMeasurementFilter", detection)
            r, az, el = detection.value
            z_s, R_s = unbiased_mo(r, az, el, sr, sa, se)
            rot = detection.sensor_rotation
            z, R = detection.sensor_position_m + rot @ z_s, rot @ R_s @ rot.T
        else:
            z, R = self.world_measurement(detection, use_prediction=False)
        self.x = np.concatenate([z, np.zeros(3)])
        self.P = np.zeros((6, 6))
        self.P[:3, :3] = R
        self.P[3:, 3:] = np.eye(3) * self.initial_velocity_sigma_mps**2
        self.t_s = float(detection.t_s)
        self.initialised = True
        self._cache = None

    def predict(self, t_s: float) -> None:
        """Propagate to t_s [s]; t_s before the filter time raises ValueError."""
        dt = check_time_step("ConvertedMeasurementFilter", t_s - self.t_s)
        if dt > 0.0:
            self.x, self.P = kalman.predict(self.x, self.P, dt, self.q_psd)
        self.t_s = float(t_s)

    def innovation(self, detection: Detection) -> tuple[np.ndarray, np.ndarray]:
        """Cartesian innovation and its covariance at the current prediction."""
        z, R = self.world_measurement(detection)
        return z - self.x[:3], self.P[:3, :3] + R

    def update(self, detection: Detection) -> None:
        """Measurement update (the filter must already be predicted to detection.t_s)."""
        if self.conversion is Conversion.LOS_EKF and detection.frame is Frame.SPHERICAL:
            self._update_los(detection, *spherical_sigmas("ConvertedMeasurementFilter", detection))
            return
        z, R = self.world_measurement(detection)
        self.x, self.P, _, _ = kalman.update_position(self.x, self.P, z, R)
        self._cache = None

    def _update_los(self, det: Detection, sr: float, sa: float, se: float) -> None:
        """LOS_EKF update with a SPHERICAL detection already validated (its sigmas sr [m], sa, se [rad])."""
        x, P = self.x, self.P
        self.x, self.P = xn, Pn = np.empty(6), np.empty((6, 6))
        los_update_into(  # los_ekf.los_update of one track
            x, P, c64(det.value), sr, sa, se, c64(det.sensor_position_m), c64(det.sensor_rotation), xn, Pn
        )
        self._cache = None


def world_conversion(
    conversion: Conversion,
    detections: list[Detection],
    predicted_world_x: np.ndarray | None = None,
    predicted_world_P: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Convert many SPHERICAL detections at once to world (z (n, 3) [m], R (n, 3, 3) [m^2]).

    ``predicted_world_x`` (n, >=3) and ``predicted_world_P`` (n, >=3, >=3)
    are the predictions of the tracks they update (DECORRELATED only).
    The same maths as ConvertedMeasurementFilter.world_measurement, stacked.
    """
    for d in detections:
        if d.frame is not Frame.SPHERICAL:
            raise ValueError(f"world_conversion.detection.frame = {d.frame}: must be Frame.SPHERICAL")
    if len(detections) == 1 and (conversion is Conversion.MO_1998 or (
            conversion in _USES_PREDICTION and predicted_world_x is None)):
        return _world_mo1998_single(detections[0])
    val = check_finite("world_conversion", "detection.value", np.array([d.value for d in detections]))
    if np.any(val[:, 0] <= 0.0):
        raise ValueError(f"world_conversion.detection.value[0] (range) = {val[:, 0]!r}: must be > 0 m")
    cov = check_spd("world_conversion", "detection.covariance", np.array([d.covariance for d in detections]), 3)
    sig = np.sqrt(np.einsum("nii->ni", cov))
    pos = np.array([d.sensor_position_m for d in detections])
    rot = np.array([d.sensor_rotation for d in detections])
    rot_t = np.swapaxes(rot, -1, -2)
    pred = pred_cov = None
    if conversion in _USES_PREDICTION and predicted_world_x is not None:
        pred = (rot_t @ (predicted_world_x[:, :3] - pos)[..., None])[..., 0]
        pred_cov = rot_t @ predicted_world_P[:, :3, :3] @ rot
    z_s, R_s = convert(conversion, val[:, 0], val[:, 1], val[:, 2], sig[:, 0], sig[:, 1], sig[:, 2], pred, pred_cov)
    return pos + (rot @ z_s[..., None])[..., 0], rot @ R_s @ rot_t


def world_mo1998(det: Detection) -> tuple[np.ndarray, np.ndarray]:
    """Mo 1998 converted measurement of one SPHERICAL detection in the world: (z (3,) [m], R (3, 3) [m^2]).

    The gate's hot path: validated like ``world_conversion``, then the compiled
    kernels.mo1998_world (the algebra of ``mo1998`` written out in scalars, rotated to the
    world); tests/test_tracking_converted.py checks it against the array version.
    """
    z, R, _ = world_mo1998_sigmas(det)
    return z, R


def world_mo1998_sigmas(det: Detection) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float]]:
    """``world_mo1998`` and the detection's validated (sigma_r [m], sigma_az, sigma_el [rad])."""
    if det.frame is not Frame.SPHERICAL:
        raise ValueError(f"world_conversion.detection.frame = {det.frame}: must be Frame.SPHERICAL")
    r, az, el = check_finite("world_conversion", "detection.value", det.value).tolist()
    if r <= 0.0:
        raise ValueError(f"world_conversion.detection.value[0] (range) = {r!r}: must be > 0 m")
    cov = check_spd("world_conversion", "detection.covariance", det.covariance, 3)
    sr, sa, se = math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1]), math.sqrt(cov[2, 2])
    z, R = np.empty(3), np.empty((3, 3))
    mo1998_world_into(r, az, el, sr, sa, se, c64(det.sensor_position_m), c64(det.sensor_rotation), z, R)
    return z, R, (sr, sa, se)


def _world_mo1998_single(det: Detection) -> tuple[np.ndarray, np.ndarray]:
    """``world_conversion(Conversion.MO_1998, [det])`` for one detection: ``world_mo1998`` with a leading axis."""
    z, R = world_mo1998(det)
    return z[None, :], R[None, :, :]


def batch_update(filters: list[ConvertedMeasurementFilter], detections: list[Detection],
                 sigmas: list | None = None) -> None:
    """Update each filter with its detection using one stacked conversion and Kalman update
    (LOS_EKF: one compiled kernels.los_update per filter, cheaper than stacking for few tracks).

    All filters must share one Conversion and already be predicted to their
    detection's time; the result equals calling ``f.update(d)`` one by one. ``sigmas`` (LOS_EKF only):
    each detection's (sigma_r, sigma_az, sigma_el) already validated (``spherical_sigmas``, or the
    gate's kernels.radar_gate), not computed again.
    """
    if not filters:
        return
    conv = filters[0].conversion
    if any(f.conversion is not conv for f in filters):
        raise ValueError("batch_update.filters: must all use the same Conversion")
    if conv is Conversion.LOS_EKF:  # track by track with the compiled kernel, all validated first
        for d in detections:
            if d.frame is not Frame.SPHERICAL:
                raise ValueError(f"batch_update.detection.frame = {d.frame}: must be Frame.SPHERICAL")
        if sigmas is None:
            sigmas = [spherical_sigmas("batch_update", d) for d in detections]
        for f, d, sig in zip(filters, detections, sigmas):
            f._update_los(d, *sig)
        return
    X = np.array([f.x for f in filters])
    P = np.array([f.P for f in filters])
    z, R = world_conversion(conv, detections, X, P)
    X, P, _, _ = kalman.update_position(X, P, z, R)
    for f, x, p in zip(filters, X, P):
        f.x, f.P, f._cache = x, p, None
