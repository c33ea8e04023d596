"""Safety zones around each obstacle (thesis 6.3.1): R_c <= R_s < R_a, and R_d.

- R_c, collision radius: contact distance between the centres. The thesis
  models obstacles as spheres; here R_c = obstacle bounding radius + own
  aircraft radius (half span), so the own aircraft can be treated as a point.
- R_s, safety radius: the least separation to keep. The thesis says only
  that it "should be similar to the UAV's size and depend on the UAV's
  speed and type of approach" (after its ref. [98]). Derived here as
  R_s = R_c + max(min_margin, |v_own - v_obs| * t_react): the margin covers
  the relative distance flown during one reaction time (sensing, tracking
  and planning latency) during which the prediction is stale. The type of
  approach enters through the 3-D relative speed: head-on V_own + V_obs,
  crossing at angle theta sqrt(V_own^2 + V_obs^2 - 2 V_own V_obs cos theta),
  overtaking |V_own - V_obs|, static V_own. (2-D -> 3-D: the vertical
  components of both velocities count.)
- R_a, action radius: where the avoidance field starts (eq. 6.6 ramps it
  from R_a down to R_s). The thesis sets it "comparable to R_s"; that holds
  for an aircraft that turns at whatever rate the field asks. For a
  bank-limited aircraft it is derived from the manoeuvre: rolling in takes
  t_roll = phi_max / p_max, and a turn of radius r = V^2 / (g tan phi_max)
  (thesis eq. 7.1) moves the aircraft sideways by R_s after
  t_turn = (r / V) arccos(1 - R_s / r). The field acts on the obstacle's
  position at CPA, which the own aircraft reaches in V_own t, so
  R_a = R_s + k_lead V_own (t_roll + t_turn), k_lead >= 1 (default 1: with
  the default field the thesis head-on cases then pass at about 2 R_s).
- R_d, detection radius: the sensors' range (obstacles beyond are ignored).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavsim.checks import bounded, check_fields, finite_number
from uavsim.flight.command import BANK_MAX_DEG_BOUND

G_MPS2 = 9.80665


@dataclass(frozen=True)
class SafetyZones:
    """The four radii of thesis 6.3.1 for one obstacle [m].

    Requires 0 <= R_c <= R_s < R_a and R_d > 0 (R_d may be below R_a: a
    short-range sensor sees the obstacle already inside the action zone,
    thesis 7.4).
    """

    collision_radius_m: float
    safety_radius_m: float
    action_radius_m: float
    detection_radius_m: float

    def __post_init__(self) -> None:
        rc = finite_number("SafetyZones", "collision_radius_m", self.collision_radius_m, minimum=0.0)
        rs = finite_number("SafetyZones", "safety_radius_m", self.safety_radius_m, minimum=0.0)
        ra = finite_number("SafetyZones", "action_radius_m", self.action_radius_m, minimum=0.0)
        rd = finite_number("SafetyZones", "detection_radius_m", self.detection_radius_m, minimum=0.0, strict=True)
        if rs < rc:
            raise ValueError(f"SafetyZones.safety_radius_m = {rs!r}: must be >= collision_radius_m = {rc!r}")
        if not ra > rs:
            raise ValueError(f"SafetyZones.action_radius_m = {ra!r}: must be > safety_radius_m = {rs!r}")
        for name, v in (("collision_radius_m", rc), ("safety_radius_m", rs), ("action_radius_m", ra), ("detection_radius_m", rd)):
            object.__setattr__(self, name, v)

    @classmethod
    def _trusted(cls, rc: float, rs: float, ra: float, rd: float) -> "SafetyZones":
        """SafetyZones from floats that already satisfy the checks of ``__post_init__``."""
        obj = object.__new__(cls)
        obj.__dict__.update(collision_radius_m=rc, safety_radius_m=rs, action_radius_m=ra, detection_radius_m=rd)
        return obj


@dataclass(frozen=True)
class ZonePolicy:
    """How the radii are derived from the obstacle model and the flight state.

    Attributes:
        own_radius_m: own aircraft's radius (half span) [m], added to the obstacle's bounding radius.
        reaction_time_s: sensing + planning latency the safety margin covers [s].
        min_margin_m: least R_s - R_c [m].
        bank_max_deg: bank limit of the own aircraft [deg].
        roll_rate_limit_degps: roll-rate limit of the own aircraft [deg/s].
        lead_factor: k_lead in R_a (>= 1).
        detection_radius_m: R_d, the sensors' range [m].
    """

    own_radius_m: float = bounded(1.9, lo=0.0)   # half the span of the project's airframe (aerosonde4, 3.76 m)
    reaction_time_s: float = bounded(0.1, lo=0.0)
    min_margin_m: float = bounded(2.0, lo=0.0)
    bank_max_deg: float = bounded(45.0, lo=0.0, lo_open=True, hi=BANK_MAX_DEG_BOUND, hi_open=True)
    roll_rate_limit_degps: float = bounded(90.0, lo=0.0, lo_open=True)
    lead_factor: float = bounded(1.0, lo=1.0)
    detection_radius_m: float = bounded(120.0, lo=0.0, lo_open=True)

    def __post_init__(self) -> None:
        check_fields(self)

    def zones(self, bounding_radius_m: float, v_own_mps, v_obs_mps) -> SafetyZones:
        """SafetyZones for one obstacle of bounding radius [m] at the given velocities [m/s].

        Plain-float arithmetic for 3-vectors; anything else (or a result that
        fails the SafetyZones checks) goes through the checked functions below.
        """
        b = finite_number("ZonePolicy.zones", "bounding_radius_m", bounding_radius_m, minimum=0.0)
        v_own = v_own_mps if type(v_own_mps) is np.ndarray else np.asarray(v_own_mps, dtype=float)
        v_obs = v_obs_mps if type(v_obs_mps) is np.ndarray else np.asarray(v_obs_mps, dtype=float)
        if v_own.shape == (3,) and v_obs.shape == (3,):
            z = self._zones_xyz(b, *v_own.tolist(), *v_obs.tolist())
            if z is not None:
                return z
        v_own, v_obs = np.asarray(v_own, dtype=float), np.asarray(v_obs, dtype=float)
        if not (np.isfinite(v_own).all() and np.isfinite(v_obs).all()):
            raise ValueError(f"ZonePolicy.zones: v_own_mps = {v_own_mps!r}, v_obs_mps = {v_obs_mps!r}: must be finite")
        rc = collision_radius(bounding_radius_m, self.own_radius_m)
        rs = safety_radius(rc, float(np.linalg.norm(v_own - v_obs)), self.reaction_time_s, self.min_margin_m)
        ra = action_radius(rs, float(np.linalg.norm(v_own)), math.radians(self.bank_max_deg),
                           math.radians(self.roll_rate_limit_degps), self.lead_factor)
        return SafetyZones(rc, rs, ra, self.detection_radius_m)

    def zones_xyz(self, bounding_radius_m: float, ax: float, ay: float, az: float,
                  bx: float, by: float, bz: float) -> SafetyZones:
        """``zones(bounding_radius_m, (ax, ay, az), (bx, by, bz))`` for velocities given as floats [m/s]."""
        b = finite_number("ZonePolicy.zones", "bounding_radius_m", bounding_radius_m, minimum=0.0)
        z = self._zones_xyz(b, ax, ay, az, bx, by, bz)
        return z if z is not None else self.zones(b, [ax, ay, az], [bx, by, bz])

    def _zones_xyz(self, b: float, ax: float, ay: float, az: float, bx: float, by: float,
                   bz: float) -> SafetyZones | None:
        """The plain-float arithmetic of ``zones`` (b checked); None where the checked path must decide."""
        # finite sum: every component finite (a huge finite one takes the checked path)
        if math.isfinite(ax + ay + az + bx + by + bz):
            k = self.__dict__.get("_constants")
            if k is None:   # the fields' derived constants, the same floats each call computed
                phi = math.radians(self.bank_max_deg)
                k = self.__dict__["_constants"] = (
                    self.own_radius_m, self.min_margin_m, self.reaction_time_s, G_MPS2 * math.tan(phi),
                    phi / math.radians(self.roll_rate_limit_degps), self.lead_factor, float(self.detection_radius_m))
            own_r, mm, t_react, g_tan, t_roll, lead, r_det = k
            dx, dy, dz = ax - bx, ay - by, az - bz
            rc = b + own_r
            m = math.sqrt(dx * dx + dy * dy + dz * dz) * t_react
            rs = rc + (m if m > mm else mm)  # max(mm, m)
            v = math.sqrt(ax * ax + ay * ay + az * az)
            if v == 0.0:
                ra = rs + max(rs, 1e-3)
            else:
                r = v * v / g_tan
                c = 1.0 - rs / r
                t_turn = (r / v) * math.acos(c if c > -1.0 else -1.0)  # max(-1, c)
                ra = rs + lead * v * (t_roll + t_turn)
            if math.isfinite(ra) and ra > rs:  # rc, rs finite too: ra sums them
                return SafetyZones._trusted(rc, rs, ra, r_det)
        return None


def collision_radius(bounding_radius_m: float, own_radius_m: float) -> float:
    """R_c = obstacle bounding radius + own radius [m] (thesis 6.3.1, spheres)."""
    return finite_number("collision_radius", "bounding_radius_m", bounding_radius_m, minimum=0.0) + \
        finite_number("collision_radius", "own_radius_m", own_radius_m, minimum=0.0)


def safety_radius(collision_radius_m: float, relative_speed_mps: float, reaction_time_s: float,
                  min_margin_m: float) -> float:
    """R_s = R_c + max(min_margin, |v_rel| t_react) [m] (derivation in the module docstring)."""
    rc = finite_number("safety_radius", "collision_radius_m", collision_radius_m, minimum=0.0)
    vr = finite_number("safety_radius", "relative_speed_mps", relative_speed_mps, minimum=0.0)
    tr = finite_number("safety_radius", "reaction_time_s", reaction_time_s, minimum=0.0)
    mm = finite_number("safety_radius", "min_margin_m", min_margin_m, minimum=0.0)
    return rc + max(mm, vr * tr)


def turn_radius(speed_mps: float, bank_max_rad: float) -> float:
    """Coordinated-turn radius V^2 / (g tan phi) [m] (thesis eq. 7.1)."""
    return speed_mps * speed_mps / (G_MPS2 * math.tan(bank_max_rad))


def action_radius(safety_radius_m: float, own_speed_mps: float, bank_max_rad: float,
                  roll_rate_limit_radps: float, lead_factor: float = 1.0) -> float:
    """R_a = R_s + k_lead V (t_roll + t_turn) [m] for a bank-limited aircraft (module docstring)."""
    rs = finite_number("action_radius", "safety_radius_m", safety_radius_m, minimum=0.0)
    v = finite_number("action_radius", "own_speed_mps", own_speed_mps, minimum=0.0)
    phi = finite_number("action_radius", "bank_max_rad", bank_max_rad, minimum=0.0, strict=True, maximum=math.radians(BANK_MAX_DEG_BOUND),
                       strict_max=True)
    p = finite_number("action_radius", "roll_rate_limit_radps", roll_rate_limit_radps, minimum=0.0, strict=True)
    k = finite_number("action_radius", "lead_factor", lead_factor, minimum=1.0)
    if v == 0.0:
        return rs + max(rs, 1e-3)
    r = turn_radius(v, phi)
    t_turn = (r / v) * math.acos(max(-1.0, 1.0 - rs / r))
    return rs + k * v * (phi / p + t_turn)
