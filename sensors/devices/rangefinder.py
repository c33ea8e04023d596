"""Laser rangefinder (Lightware LW20/C, SF30/C, SF30/D): one measurement along its axis per tick.

The 0.3-deg beam is either one ray along the boresight (``Beam.RAY``) or a
small cone of rays filling the beam divergence (``Beam.CONE``: the centre
ray plus ``cone_rings`` rings of 6k rays at k/cone_rings of the half-angle)
returning the nearest hit, the way a real beam reports the first surface
that fills enough of its spot. The device reports a range only; the
Detection is (range, 0, 0) in sensor axes plus the thesis noise on all three
(so the angular covariance is honest about where along the beam the target
is), with truth_id the obstacle hit (None for the ground).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from sensors.detection import Detection
from sensors.devices.base import RangeSensorConfig, spherical_detection
from sensors.devices.noise import require_rng
from sensors.frames import SensorPose

__all__ = ["Beam", "RangefinderConfig", "Rangefinder", "cone_directions"]


class Beam(enum.Enum):
    RAY = "ray"
    CONE = "cone"


def cone_directions(half_angle_rad: float, rings: int) -> np.ndarray:
    """Unit directions (n, 3) in sensor axes: boresight plus rings of 6k rays up to the half-angle."""
    dirs = [np.array([[1.0, 0.0, 0.0]])]
    for k in range(1, rings + 1):
        off = half_angle_rad * k / rings
        phi = np.arange(6 * k) * (2 * math.pi / (6 * k))
        d = np.stack([np.full_like(phi, math.cos(off)), math.sin(off) * np.cos(phi), math.sin(off) * np.sin(phi)], 1)
        dirs.append(d)
    return np.vstack(dirs)


@dataclass(frozen=True, kw_only=True)
class RangefinderConfig(RangeSensorConfig):
    """Laser rangefinder. ``fov_h_deg`` = ``fov_v_deg`` = the beam divergence.

    Attributes:
        beam: Beam.RAY (one ray) or Beam.CONE (nearest hit of a ray cone).
        cone_rings: rings of the cone (Beam.CONE only), >= 1.
    """

    beam: Beam = Beam.RAY
    cone_rings: int = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.beam, Beam):
            raise ValueError(f"RangefinderConfig.beam = {self.beam!r}: must be one of {[b.value for b in Beam]}")
        if not isinstance(self.cone_rings, int) or self.cone_rings < 1:
            raise ValueError(f"RangefinderConfig.cone_rings = {self.cone_rings!r}: must be an integer >= 1")


class Rangefinder:
    """One range per tick along the boresight. ``rng`` is required when noise is on."""

    def __init__(self, config: RangefinderConfig, rng: np.random.Generator | None = None) -> None:
        self.config = config
        self.rng = require_rng("Rangefinder", config.noise, rng)
        half = math.radians(min(config.fov_h_deg, config.fov_v_deg)) / 2.0
        self._local = cone_directions(half, config.cone_rings) if config.beam is Beam.CONE else None
        self._sig = np.array([config.sigma_range_m, config.sigma_angle_rad, config.sigma_angle_rad])
        self._cov = np.diag(self._sig ** 2)

    @property
    def sensor_id(self) -> str:
        return self.config.name

    @property
    def single_ray(self) -> bool:
        """One ray along the boresight (not a beam cone): a caller may cast it itself and hand the range to
        ``detection_from_range``."""
        return self._local is None

    def detection_from_range(self, t_s: float, dist: float, gid: int, pose: SensorPose, world) -> list[Detection]:
        """The detections of a true range ``dist`` [m] to geom ``gid`` (none outside [min, max] range): the
        noise drawn from this sensor's Generator, as ``measure`` does."""
        if not (self.config.min_range_m <= dist <= self.config.max_range_m):
            return []
        truth = int(world.geom_obstacle[gid])
        return [spherical_detection(t_s, self.config, (dist, 0.0, 0.0), pose, self.rng,
                                    truth if truth >= 0 else None, covariance=self._cov, sigma=self._sig)]

    def true_range(self, t_s: float, pose: SensorPose, world) -> tuple[float, int]:
        """Exact range [m] (inf if none within max_range) and geom id hit."""
        rc = world.raycaster
        if self._local is None:
            dist, gid = rc.ray(pose.position_m, np.ascontiguousarray(pose.rotation[:, 0]), t_s, unit=True)
        else:
            d, g = rc.fan(pose.position_m, self._local @ pose.rotation.T, t_s, self.config.max_range_m)
            k = int(np.argmin(d))
            dist, gid = float(d[k]), int(g[k])
        if not (self.config.min_range_m <= dist <= self.config.max_range_m):
            return math.inf, -1
        return dist, gid

    def measure(self, t_s: float, pose: SensorPose, world) -> list[Detection]:
        dist, gid = self.true_range(t_s, pose, world)
        if not math.isfinite(dist):
            return []
        return self.detection_from_range(t_s, dist, gid, pose, world)


