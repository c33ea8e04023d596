"""Sensor mounts: a named airframe site plus azimuth, elevation and roll offsets.

The mount is a plain pose (Stone Soup's mounting offset): the sensor axes
are the site axes turned by ``azimuth_deg`` (left positive, about +z), then
``elevation_deg`` (up positive), then ``roll_deg`` about the boresight
(``sensors.frames.mount_rotation``). Site names follow the Menagerie rule
``<kind>_<where>`` (``radar_nose``, ``laser_left``); whether the site exists
is checked when the sensor is bound to a world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sensors.frames import mount_rotation

__all__ = ["Mount", "mount_offset"]


@dataclass(frozen=True)
class Mount:
    """Where a sensor sits: site name, angular offsets [deg] from the site axes, and an
    optional position offset [m] from the site (site axes)."""

    site: str
    azimuth_deg: float = 0.0
    elevation_deg: float = 0.0
    roll_deg: float = 0.0
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not isinstance(self.site, str) or not self.site:
            raise ValueError(f"Mount.site = {self.site!r}: must be a non-empty site name such as 'radar_nose'")
        for name in ("azimuth_deg", "elevation_deg", "roll_deg"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"Mount.{name} = {v!r}: must be a finite angle in degrees")
        if abs(self.elevation_deg) > 90.0:
            raise ValueError(f"Mount.elevation_deg = {self.elevation_deg!r}: must be in [-90, 90] deg")
        off = np.asarray(self.offset_m, dtype=float)
        if off.shape != (3,) or not np.all(np.isfinite(off)):
            raise ValueError(f"Mount.offset_m = {self.offset_m!r}: must be 3 finite numbers [m] in the site axes")
        object.__setattr__(self, "offset_m", tuple(float(x) for x in off))

    def rotation(self) -> np.ndarray:
        """R_site_sensor (3, 3)."""
        return mount_rotation(math.radians(self.azimuth_deg), math.radians(self.elevation_deg),
                              math.radians(self.roll_deg))


def mount_offset(world, mount: Mount) -> tuple[np.ndarray, np.ndarray]:
    """Pose of the sensor in the aircraft body frame: (position [m], R_body_sensor).

    ``world`` must provide ``site_offset(site)`` (uavsim.world.assembly.World does);
    a missing site raises ValueError naming the allowed sites.
    """
    p_site, R_site = world.site_offset(mount.site)
    R_site = np.asarray(R_site, float)
    return np.asarray(p_site, float) + R_site @ np.asarray(mount.offset_m), R_site @ mount.rotation()
