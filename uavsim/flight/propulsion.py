"""Propeller thrust: Beard & McLain 1st ed. eq. 4.18 (momentum-theory form).

    T = 0.5 rho S_prop C_prop ((k_motor delta_t)^2 - Va^2),  delta_t in [0, 1]

along the body x axis through the CG (no propeller torque: the book's
k_T_p = 0).  Deviation, written down: thrust is clamped at >= 0.  The
formula's negative branch (k_motor delta_t < Va) models a windmilling
propeller far too strongly (-18 N at 15 m/s and idle for this airframe, three
times the airframe drag), so idle gives zero thrust instead.
"""

from __future__ import annotations

import math

from uavsim.flight.airframe import Airframe


def thrust_n(airframe: Airframe, airspeed_mps: float, throttle: float) -> float:
    """Thrust [N] at airspeed [m/s] and throttle in [0, 1] (values outside are clipped)."""
    dt = 0.0 if throttle < 0.0 else (1.0 if throttle > 1.0 else throttle)
    kd = airframe.k_motor_mps * dt
    t = 0.5 * airframe.rho_kgpm3 * airframe.S_prop_m2 * airframe.C_prop * (kd * kd - airspeed_mps * airspeed_mps)
    return t if t > 0.0 else 0.0


def max_thrust_n(airframe: Airframe, airspeed_mps: float) -> float:
    return thrust_n(airframe, airspeed_mps, 1.0)


def throttle_for_thrust(airframe: Airframe, thrust: float, airspeed_mps: float) -> float:
    """Inverse of ``thrust_n``: the throttle giving ``thrust`` [N] (clipped to [0, 1])."""
    k = 0.5 * airframe.rho_kgpm3 * airframe.S_prop_m2 * airframe.C_prop
    x = max(thrust, 0.0) / k + airspeed_mps * airspeed_mps
    dt = math.sqrt(x) / airframe.k_motor_mps
    return 0.0 if dt < 0.0 else (1.0 if dt > 1.0 else dt)
