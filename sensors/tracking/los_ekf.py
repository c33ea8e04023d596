"""Line-of-sight EKF update for radar (range, azimuth, elevation): consistent at large angular noise.

The update behind ``Conversion.LOS_EKF`` (the recommended radar filter). It
is the EKF of sensors.tracking.ekf (thesis eqs 4.6-4.11) processed
sequentially, with these changes:

1. Angles first: the (az, el) rows, linearised at the prediction, azimuth
   innovation wrapped; then the range row, linearised at that angle-updated
   state (the noises are independent, so sequential processing is exact
   for a linear model).
2. Range, second order (Bar-Shalom, Li & Kirubarajan 2001, sec. 10.3.2):
   with d = p - p_sensor, r = |d|, u = d / r and the Hessian
   grad^2 r = (I - u u^T) / r, the predicted range is
   r + tr(P_perp) / (2 r) and its variance gains 1/2 tr(P_perp^2) / r^2,
   where P_perp = (I - u u^T) P_pos (I - u u^T).
3. Range gain restricted to the line of sight (a Schmidt "consider" gain):
   K' = blockdiag(u u^T, u u^T) K, and P by the Joseph form
   (I - K'H) P (I - K'H)^T + K' s K'^T (s = the range variance above),
   which is the exact MSE of a linear update with any gain. Reason: at the
   true position the range has zero gradient across the line of sight, but
   at the predicted position the
   line of sight is off by the prediction's angular error eps ~ sqrt(P_perp)/r.
   The plain EKF then reads the precise range as cross-range information
   (through the along/cross correlation -eps P_perp that the tilted axes
   give P). That information is spurious: relative to the angles' own
   cross-range information it is about P_perp sigma_angle^2 / sigma_r^2
   = (r sigma_angle^2 / sigma_r)^2 / k after k scans. At the nominal radar
   (1.5 mrad, 100 m) this is 1e-5 / k and the update equals the EKF's; at
   sigma_angle = 0.05 rad, r = 100 m it is 11.7 / k, and the plain EKF and
   the decorrelated converted filter are over-confident across the line of
   sight (experiments.covariance_study; with the Jacobian taken at the
   true position instead, the plain EKF is consistent).

Measured (experiments.covariance_study, 20 batches of 100 runs at
0.05 rad): 6-state ANEES after 1 s 6.19 on average (5.80-6.64), against
6.04 for the oracle (converted point with its covariance at the true
position) and 6.34 for DECORRELATED; position RMSE along the range about
0.045 m against the oracle's 0.067 m, because the 0.073 m range is used
directly rather than through the converted point's 0.26 m range error. What is left
(+0.15 over the oracle) is in the range/range-rate block: the estimate is
placed at the second-order (MMSE) range r_m - tr(P_perp)/(2r) along the
current line of sight, which is biased by about -tr(P_perp)/r in the
along-range coordinate of the true line of sight; it fades as P_perp
shrinks. At the nominal 1.5 mrad the update is the EKF's.

The thesis has no 2-D counterpart (it uses the converted filters). All
functions broadcast over leading dimensions; one track (x (6,)) takes the
compiled kernels.los_update, the same algebra in scalar loops.
"""

from __future__ import annotations

import numpy as np

from sensors.tracking import kernels
from sensors.tracking.converted import cartesian_to_spherical, spherical_jacobian


def _inv2(S: np.ndarray) -> np.ndarray:
    """Inverse of 2x2 matrices (..., 2, 2) by the adjugate."""
    a, b, c, d = S[..., 0, 0], S[..., 0, 1], S[..., 1, 0], S[..., 1, 1]
    det = a * d - b * c
    out = np.empty_like(S)
    out[..., 0, 0], out[..., 0, 1] = d / det, -b / det
    out[..., 1, 0], out[..., 1, 1] = -c / det, a / det
    return out


def angle_update(x, P, az_el, sigma_az, sigma_el, sensor_position, rotation):
    """EKF update with the (az, el) rows only; returns (x+, P+). Shapes as ``los_update``."""
    rot_t = np.swapaxes(rotation, -1, -2)
    q = (rot_t @ (x[..., :3] - sensor_position)[..., None])[..., 0]
    _, az, el = cartesian_to_spherical(q)
    nu = az_el - np.stack([az, el], axis=-1)
    nu[..., 0] = (nu[..., 0] + np.pi) % (2.0 * np.pi) - np.pi
    Hp = spherical_jacobian(q)[..., 1:, :] @ rot_t  # (..., 2, 3): d(az, el)/d(world position)
    PHt = P[..., :, :3] @ np.swapaxes(Hp, -1, -2)  # (..., 6, 2)
    S = Hp @ PHt[..., :3, :]
    S[..., 0, 0] += np.square(sigma_az)
    S[..., 1, 1] += np.square(sigma_el)
    K = PHt @ _inv2(S)
    x_new = x + (K @ nu[..., None])[..., 0]
    P_new = P - K @ np.swapaxes(PHt, -1, -2)
    return x_new, 0.5 * (P_new + np.swapaxes(P_new, -1, -2))


def range_update(x, P, r_meas, sigma_r, sensor_position):
    """Second-order range update with the gain restricted to the line of sight; returns (x+, P+)."""
    d = x[..., :3] - sensor_position
    r = np.sqrt(np.einsum("...i,...i->...", d, d))
    u = d / r[..., None]
    Ppp = P[..., :3, :3]
    Pu = (Ppp @ u[..., None])[..., 0]
    uPu = np.einsum("...i,...i->...", u, Pu)
    # P_perp = Pi P Pi with Pi = I - u u^T, written out.
    P_perp = Ppp - u[..., :, None] * Pu[..., None, :] - Pu[..., :, None] * u[..., None, :] \
        + uPu[..., None, None] * u[..., :, None] * u[..., None, :]
    tr_perp = np.einsum("...ii->...", P_perp)
    nu = r_meas - (r + 0.5 * tr_perp / r)
    var = np.square(sigma_r) + 0.5 * np.einsum("...ij,...ji->...", P_perp, P_perp) / np.square(r)
    PH = np.concatenate([Pu, (P[..., 3:, :3] @ u[..., None])[..., 0]], axis=-1)  # P H^T, H = [u 0]
    S = uPu + var
    K = PH / S[..., None]
    # Restrict to the line of sight: position and velocity corrections along u only.
    Kp = np.concatenate([
        u * np.einsum("...i,...i->...", u, K[..., :3])[..., None],
        u * np.einsum("...i,...i->...", u, K[..., 3:])[..., None],
    ], axis=-1)
    x_new = x + Kp * nu[..., None]
    # Joseph form (I - K'H) P (I - K'H)^T + var K'K'^T with H = [u 0], expanded (H P = PH^T, H P H^T = uPu):
    KPH = Kp[..., :, None] * PH[..., None, :]
    P_new = P - KPH - np.swapaxes(KPH, -1, -2) + S[..., None, None] * Kp[..., :, None] * Kp[..., None, :]
    return x_new, 0.5 * (P_new + np.swapaxes(P_new, -1, -2))


def los_update(x, P, z, sigmas, sensor_position, rotation):
    """Line-of-sight EKF update with a radar measurement z = (r, az, el).

    Args:
        x (..., 6), P (..., 6, 6): predicted world state [m, m/s] and covariance.
        z (..., 3): measured (r [m], az [rad], el [rad]) in the sensor axes.
        sigmas (..., 3): their standard deviations (sigma_r [m], sigma_az, sigma_el [rad]).
        sensor_position (..., 3) [m], rotation (..., 3, 3): world-from-sensor pose.
    Returns: (x+, P+).
    """
    z = np.asarray(z, dtype=float)
    sigmas = np.asarray(sigmas, dtype=float)
    if x.ndim == 1 and z.ndim == 1 and sigmas.ndim == 1 and np.ndim(rotation) == 2:
        sr, sa, se = sigmas.tolist()
        c64 = kernels.c64
        return kernels.los_update(c64(x), c64(P), c64(z), sr, sa, se, c64(sensor_position), c64(rotation))
    x, P = angle_update(x, P, z[..., 1:], sigmas[..., 1], sigmas[..., 2], sensor_position, rotation)
    return range_update(x, P, z[..., 0], sigmas[..., 0], sensor_position)
