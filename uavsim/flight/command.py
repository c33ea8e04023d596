"""The Command a planner gives the autopilot: what a pilot would ask for.

The planner never sets the aircraft's velocity: it asks for a course (or a
turn rate), an altitude (or a climb rate) and an airspeed, and the
autopilot flies them as bank-limited coordinated turns.

Angles follow the project convention (README "Conventions"): course
clockwise from north (+y), radians; climb rate positive up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Every bank limit (``bank_max_deg`` wherever it is configured) lies in (0, BANK_MAX_DEG_BOUND) deg: beyond
#: it the load factor 1/cos(phi) of a level turn exceeds 5.8 g.
BANK_MAX_DEG_BOUND = 80.0


@dataclass(frozen=True)
class Command:
    """Autopilot set-points.

    Exactly one of ``course_rad`` / ``turn_rate_radps`` and exactly one of
    ``altitude_m`` / ``climb_rate_mps`` must be given.

    Attributes:
        airspeed_mps: commanded true airspeed [m/s].
        course_rad: commanded ground course, clockwise from north [rad].
        turn_rate_radps: commanded course rate [rad/s], positive to the right.
        altitude_m: commanded altitude above the world origin (z) [m].
        climb_rate_mps: commanded climb rate [m/s], positive up.
    """

    airspeed_mps: float
    course_rad: float | None = None
    turn_rate_radps: float | None = None
    altitude_m: float | None = None
    climb_rate_mps: float | None = None

    def __post_init__(self) -> None:
        if (self.course_rad is None) == (self.turn_rate_radps is None):
            raise ValueError(
                f"Command: give exactly one of course_rad={self.course_rad!r} "
                f"and turn_rate_radps={self.turn_rate_radps!r}"
            )
        if (self.altitude_m is None) == (self.climb_rate_mps is None):
            raise ValueError(
                f"Command: give exactly one of altitude_m={self.altitude_m!r} "
                f"and climb_rate_mps={self.climb_rate_mps!r}"
            )
        for name in ("airspeed_mps", "course_rad", "turn_rate_radps", "altitude_m", "climb_rate_mps"):
            value = getattr(self, name)
            if value is not None and not math.isfinite(value):
                raise ValueError(f"Command.{name} = {value!r}: must be finite")
        if self.airspeed_mps <= 0.0:
            raise ValueError(f"Command.airspeed_mps = {self.airspeed_mps!r}: must be > 0 m/s")

    @classmethod
    def _trusted(cls, airspeed_mps: float, turn_rate_radps: float, climb_rate_mps: float) -> "Command":
        """A turn-rate / climb-rate Command from finite floats, airspeed > 0 (no checks)."""
        obj = object.__new__(cls)
        obj.__dict__.update(airspeed_mps=airspeed_mps, course_rad=None, turn_rate_radps=turn_rate_radps,
                            altitude_m=None, climb_rate_mps=climb_rate_mps)
        return obj
