"""Score-based track confirmation: a sequential probability ratio test on each track's score.

The score of a track is the log-likelihood ratio L = ln[p(data | target) / p(data | clutter)]
of the detections it was given (Blackman & Popoli 1999, sec. 6.2; Bar-Shalom, Willett & Tian
2011, sec. 3.4). A new track starts at L = 0 (a new target as likely as a false alarm at that
point). Per scan of the sensor that feeds it:

- detected, with Cartesian gate innovation d^2 = nu^T S^-1 nu (dimension M):
  dL = ln P_D - ln beta_FA - (M/2) ln(2 pi) - (1/2) ln|S| - d^2/2       (Blackman eq. 6.15);
- not detected: dL = ln(1 - P_D P_G), P_G the gate probability.

beta_FA is the false-alarm density at the detection [1/m^3]: clutter uniform in range,
azimuth and elevation over the field of view (``false_alarms_per_scan`` expected per scan over
max range R, width W and height H [rad]) has density lambda / (R W H) per m rad^2, which
is lambda / (R W H r^2 cos el) per m^3 at range r and elevation el (the Jacobian of the
spherical-to-Cartesian map). Wald's thresholds: confirm once L >= ln((1 - beta) / alpha), delete
a tentative track once L <= ln(beta / (1 - alpha)), with alpha = ``p_false_track`` (a false track
confirmed) and beta = ``p_track_loss`` (a true one deleted). A short gate (the prediction a
few scans after the start) with a clutter point in it gains little, and each empty scan costs
ln(1 - P_D P_G) (-2.3 at P_D 0.9), so a clutter track dies within two or three scans at any
rate: it cannot coast for the 45 scans of a time-based tentative limit at 90 Hz.

The thresholds are per scan, so the rate enters only through ``false_alarms_per_scan`` (a
10 Hz and a 90 Hz radar with the same clutter per scan use the same test).

"""

from __future__ import annotations

import math
from dataclasses import dataclass

_LN_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class TrackScore:
    """SPRT confirmation settings (module docstring).

    Attributes:
        p_detection: probability of detection per scan of a target in view, in (0, 1).
        false_alarms_per_scan: expected false alarms per scan over the field of view (> 0; a
            clutter-free sensor still needs a floor, e.g. 0.1).
        max_range_m, fov_h_deg, fov_v_deg: the field of view the clutter is spread over
            (uniform in range [0, max_range_m], azimuth and elevation).
        p_false_track: alpha, probability of confirming a false track, in (0, 1).
        p_track_loss: beta, probability of deleting a true tentative track, in (0, 1).
    """

    p_detection: float = 0.9
    false_alarms_per_scan: float = 1.0
    max_range_m: float = 120.0
    fov_h_deg: float = 50.0
    fov_v_deg: float = 30.0
    p_false_track: float = 1e-6
    p_track_loss: float = 1e-2

    def __post_init__(self) -> None:
        for name in ("p_detection", "p_false_track", "p_track_loss"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 < v < 1.0):
                raise ValueError(f"TrackScore.{name} = {v!r}: must be a probability in (0, 1)")
        for name, hi in (("false_alarms_per_scan", math.inf), ("max_range_m", math.inf),
                         ("fov_h_deg", 360.0), ("fov_v_deg", 180.0)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 < v <= hi and math.isfinite(v)):
                raise ValueError(f"TrackScore.{name} = {v!r}: must be a finite number in (0, {hi}]")

    @property
    def confirm_threshold(self) -> float:
        """ln((1 - beta) / alpha): a track is confirmed at or above this score."""
        return math.log((1.0 - self.p_track_loss) / self.p_false_track)

    @property
    def delete_threshold(self) -> float:
        """ln(beta / (1 - alpha)): a tentative track is deleted at or below this score."""
        return math.log(self.p_track_loss / (1.0 - self.p_false_track))

    @property
    def log_spherical_density(self) -> float:
        """ln of the clutter density per scan in (r, az, el) [1 / (m rad^2)]."""
        w, h = math.radians(self.fov_h_deg), math.radians(self.fov_v_deg)
        return math.log(self.false_alarms_per_scan / (self.max_range_m * w * h))

    def log_density(self, range_m: float, elevation_rad: float) -> float:
        """ln beta_FA [1/m^3] at a point at range_m [m] (floored at 1 m) and elevation_rad [rad]."""
        r = max(float(range_m), 1.0)
        return self.log_spherical_density - 2.0 * math.log(r) - math.log(max(math.cos(elevation_rad), 1e-6))

    def hit(self, d2: float, log_det_s: float, dim: int, log_density: float) -> float:
        """Score gain of a detection with innovation d^2, ln|S| and clutter ln beta_FA there."""
        return math.log(self.p_detection) - log_density - 0.5 * (dim * _LN_2PI + log_det_s + d2)

    def miss(self, p_gate: float) -> float:
        """Score change of a scan without a detection for the track: ln(1 - P_D P_G)."""
        return math.log1p(-self.p_detection * p_gate)
