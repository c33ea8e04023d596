"""Why a flight stops: the simulation diverged, or the aircraft hit the ground (each with the time, the
quantity and its value)."""

from __future__ import annotations


class SimulationError(RuntimeError):
    """The run cannot continue.  Attributes: t_s, quantity, value."""

    def __init__(self, t_s: float, quantity: str, value, message: str) -> None:
        super().__init__(f"t = {t_s:.3f} s: {quantity} = {value!r}: {message}")
        self.t_s, self.quantity, self.value = t_s, quantity, value


class SimulationDiverged(SimulationError):
    """NaN/inf state, body rates or speeds beyond any flyable value, or a MuJoCo warning."""


class GroundCollision(SimulationError):
    """The CG went below scenario.min_altitude_m or an airframe geom touched the ground."""
