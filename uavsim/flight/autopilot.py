"""Bank-limited successive-loop autopilot: the only way the aircraft turns is by banking.

Loops (outer -> inner), run at the control rate on the state the runner gives:

* course: turn-rate demand chi_dot = min(k_chi |e|, sqrt(2 |e| chi_ddot)) sign(e),
  e = wrap(chi_c - chi), chi_ddot = 0.5 g roll_rate_limit / V_g (so the turn can be
  rolled out at the roll-rate limit without overshooting the course), or the commanded
  turn rate, bank demand phi_c = atan(chi_dot V_g / g) (coordinated turn,
  thesis eq. 7.1 inverted), saturated at +-bank_limit; the commanded bank then
  moves towards phi_c at no more than roll_rate_limit (a rate limiter).
* roll: Euler roll-rate demand phi_dot = phi_dot_cmd + k_phi (phi_cmd - phi) + integral,
  turned into a body roll rate p_cmd; ailerons from roll-damping inversion,
  da = -(C_ell_p b p_cmd/2V + C_ell_beta beta + C_ell_r b r/2V + C_ell_dr dr)/C_ell_da
  (the roll-subsidence time constant, 0.016-0.03 s, is shorter than the
  control period, so the roll rate settles to its steady value within a period).
* sideslip: a coordinated turn has zero aerodynamic side force (the ball
  centred), so that omega = g tan(phi)/V holds.  The steady side-force and
  yaw-moment balance at the turn's yaw rate g tan(phi)/V cos(phi) is solved
  for the sideslip target (a fraction of a degree) and a rudder feedforward;
  a PI on beta - beta_target does the rest.  The target is capped at
  +-sideslip_limit_rad (2.75 deg): on this long-span airframe the zero-side-force
  sideslip reaches 3.8 deg at 10 m/s and 45 deg of bank (the rudder's side
  force against C_n_r of the turn's yaw rate); the cap leaves a small side
  force that widens that turn by ~2 %.  (Holding beta = 0 instead leaves the
  rudder's side force uncancelled: turns ~10 % wider than eq. 7.1.)
* altitude -> climb rate: hdot_c = k_h (h_c - h), saturated at +-climb_rate_limit,
  or the commanded climb rate; pitch demand theta_c = theta_trim(V, phi, gamma_c)
  + k_gamma (hdot_c - hdot)/V + integral (anti-windup: frozen while the
  elevator saturates); theta_trim includes the turn's extra lift, load factor
  n = 1/cos(phi) (the "turn compensation").
* protections: slower than commanded by more than 1 m/s lowers the climb
  demand by the excess (height traded for speed), faster by more than 1 m/s
  flattens a descent (there are no airbrakes); the pitch demand is capped at
  theta + (alpha_max - alpha), alpha_max = alpha_max_fraction (0.6) x the alpha
  of the model's CL_max, so the autopilot never flies the aircraft into stall.
* pitch: q_cmd = (k_theta (theta_c - theta) + r sin(phi)) / cos(phi) (the turn's
  pitch rate is part of the demand, so the rate loop does not fight the turn),
  elevator by pitch-moment inversion with the CG coefficients.
* airspeed: thrust = drag(trim) + W sin(gamma_c) + m (k_V e_V + integral), throttle
  from the inverted propeller model (anti-windup at throttle 0 and 1).

Angles inside are radians; body rates p, q, r are FRD (roll right, pitch up, yaw right positive).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uavsim.checks import bounded, check_fields
from uavsim.flight.aerodynamics import effective_longitudinal, trim_point
from uavsim.flight.airframe import GRAVITY_MPS2, Airframe
from uavsim.flight.attitude import wrap_pi
from uavsim.flight.command import BANK_MAX_DEG_BOUND, Command
from uavsim.flight.propulsion import max_thrust_n, throttle_for_thrust


@dataclass
class AircraftState:
    """Aircraft state at one instant (world ENU, aviation angles, FRD body rates).

    Attributes: t_s; x_m, y_m, z_m; vx_mps, vy_mps, vz_mps (ground velocity);
    roll_rad, pitch_rad, heading_rad; p_radps, q_radps, r_radps (FRD body rates);
    airspeed_mps, alpha_rad, beta_rad (air-relative, at the CG); course_rad;
    ground_speed_mps; quat (w, x, y, z) world <- body FLU.
    """

    t_s: float
    x_m: float
    y_m: float
    z_m: float
    vx_mps: float
    vy_mps: float
    vz_mps: float
    roll_rad: float
    pitch_rad: float
    heading_rad: float
    p_radps: float
    q_radps: float
    r_radps: float
    airspeed_mps: float
    alpha_rad: float
    beta_rad: float
    course_rad: float
    ground_speed_mps: float
    quat: tuple[float, float, float, float]


_POSITIVE = {"lo": 0.0, "lo_open": True}


@dataclass(frozen=True)
class AutopilotConfig:
    """Autopilot limits and loop gains (radians, seconds).

    bank_max_rad must be in (0, 80 deg); roll_rate_limit_radps in (0, 2 pi];
    every gain > 0.  Defaults were tuned on aerosonde4 at 8-15 m/s.
    """

    bank_max_rad: float = bounded(math.radians(45.0), lo=0.0, lo_open=True, hi=math.radians(BANK_MAX_DEG_BOUND),
                                  hi_open=True, unit="rad")
    roll_rate_limit_radps: float = bounded(math.radians(30.0), lo=0.0, lo_open=True, hi=2 * math.pi, unit="rad/s")
    course_gain_per_s: float = bounded(1.0, **_POSITIVE)
    roll_gain_per_s: float = bounded(5.0, **_POSITIVE)
    roll_integral_per_s2: float = bounded(1.0, **_POSITIVE)
    roll_rate_feedback: float = bounded(0.3, **_POSITIVE)
    pitch_gain_per_s: float = bounded(4.0, **_POSITIVE)
    pitch_rate_gain_per_s: float = bounded(12.0, **_POSITIVE)
    altitude_gain_per_s: float = bounded(0.5, **_POSITIVE)
    climb_rate_limit_mps: float = bounded(2.5, **_POSITIVE)
    climb_gain: float = bounded(1.0, **_POSITIVE)
    climb_integral_per_s: float = bounded(0.5, **_POSITIVE)
    pitch_limit_rad: float = bounded(math.radians(30.0), lo=0.0, lo_open=True, hi=math.radians(60.0), hi_open=True,
                                     unit="rad")
    airspeed_gain_per_s: float = bounded(0.8, **_POSITIVE)
    airspeed_integral_per_s2: float = bounded(0.2, **_POSITIVE)
    sideslip_gain: float = bounded(0.4, **_POSITIVE)
    sideslip_integral_per_s: float = bounded(0.8, **_POSITIVE)
    sideslip_limit_rad: float = bounded(math.radians(2.75), **_POSITIVE)
    alpha_max_fraction: float = bounded(0.6, lo=0.0, lo_open=True, hi=1.0)

    def __post_init__(self) -> None:
        check_fields(self)

    @classmethod
    def from_degrees(cls, bank_max_deg: float, roll_rate_limit_dps: float, **kw) -> "AutopilotConfig":
        return cls(bank_max_rad=math.radians(bank_max_deg),
                   roll_rate_limit_radps=math.radians(roll_rate_limit_dps), **kw)


def flyable_airspeed_band(airframe: Airframe, bank_max_rad: float) -> tuple[float, float]:
    """(lowest, highest) airspeed [m/s]: stall at the bank limit's load factor; full-throttle level speed
    (kept in the airframe's cache: every scenario check asks again)."""
    cache = getattr(airframe, "_cache", None)
    key = ("flyable_airspeed_band", float(bank_max_rad))
    if cache is not None and key in cache:
        return cache[key]
    lo = airframe.stall_speed_mps(1.0 / math.cos(bank_max_rad))
    a, b = lo, 80.0
    for _ in range(60):
        mid = 0.5 * (a + b)
        if max_thrust_n(airframe, mid) >= trim_point(airframe, mid).thrust_n:
            a = mid
        else:
            b = mid
    if cache is not None:
        cache[key] = (lo, a)
    return lo, a


class Autopilot:
    """Runtime state of the loops for one aircraft; ``update`` once per control period."""

    def __init__(self, airframe: Airframe, config: AutopilotConfig, dt_s: float) -> None:
        self.airframe = airframe
        self.config = config
        self.dt_s = float(dt_s)
        self._prepare()
        self.sideslip_cmd = 0.0
        self.command: Command | None = None
        # outputs (source sign conventions) and logged set-points
        self.elevator = 0.0
        self.aileron = 0.0
        self.rudder = 0.0
        self.throttle = 0.0
        self.bank_cmd = 0.0
        self.bank_demand = 0.0
        self.course_cmd = math.nan
        self.altitude_cmd = math.nan
        self.climb_cmd = 0.0
        self.pitch_cmd = 0.0
        self.airspeed_cmd = math.nan
        # integrators
        self._i_roll = 0.0
        self._i_climb = 0.0
        self._i_speed = 0.0
        self._i_beta = 0.0

    def reset_to_trim(self, airspeed_mps: float, bank_rad: float = 0.0) -> None:
        """Start the surfaces and the commanded bank at the trim of a steady flight."""
        tp = trim_point(self.airframe, airspeed_mps, bank_rad)
        self.elevator = tp.elevator_rad
        self.throttle = tp.throttle
        self.bank_cmd = bank_rad
        self.bank_demand = bank_rad

    def _prepare(self) -> None:
        """Constants of ``update`` from the airframe, the config and dt (each exactly as ``update`` forms it)."""
        af, cfg, dt = self.airframe, self.config, self.dt_s
        self._eff = e = effective_longitudinal(af)
        k = af.coefficients
        ry = af.aero_ref_flu_m[0] / af.b_m
        self._cn_beta = k["C_n_beta"] + ry * k["C_Y_beta"]       # about the CG
        self._cn_dr = k["C_n_delta_r"] + ry * k["C_Y_delta_r"]
        self._cn_da = k["C_n_delta_a"] + ry * k["C_Y_delta_a"]
        self._x_ref = af.aero_ref_flu_m[0]
        self._alpha_max = cfg.alpha_max_fraction * af.stall_alpha_rad()
        cyb, cydr = k["C_Y_beta"], k["C_Y_delta_r"]
        self._key = (af, cfg, dt)
        self._k = (
            0.5 * af.rho_kgpm3, af.S_m2, 0.5 * af.b_m, 0.5 * af.c_m, cfg.bank_max_rad, cfg.course_gain_per_s,
            cfg.roll_rate_limit_radps, cfg.roll_rate_limit_radps * dt, 0.95 * cfg.roll_rate_limit_radps,
            cfg.roll_gain_per_s, cfg.roll_rate_feedback, k["C_ell_p"], k["C_ell_beta"], k["C_ell_r"],
            k["C_ell_delta_r"], k["C_ell_delta_a"], af.aileron_max_rad, cfg.roll_integral_per_s2,
            k["C_Y_p"], k["C_Y_r"], k["C_Y_delta_a"], k["C_n_p"], k["C_n_r"], self._cn_da,
            cyb, cydr, self._cn_beta, self._cn_dr, cyb * self._cn_dr - cydr * self._cn_beta, self._x_ref,
            cfg.sideslip_limit_rad, cfg.sideslip_gain, af.rudder_max_rad, cfg.sideslip_integral_per_s,
            cfg.altitude_gain_per_s, cfg.climb_rate_limit_mps, af.weight_n, e.CL0, e.CLq, e.Cm0, e.Cmq,
            e.CLa * e.Cmde - e.CLde * e.Cma, e.CLa, e.Cmde, e.CLde, cfg.climb_gain, cfg.pitch_limit_rad,
            self._alpha_max, cfg.pitch_gain_per_s, af.Jy_kgm2 * cfg.pitch_rate_gain_per_s, af.c_m, e.Cma,
            af.elevator_max_rad, cfg.climb_integral_per_s, k["C_D_p"], math.pi * af.oswald_e * af.aspect_ratio,
            k["C_D_delta_e"], af.mass_kg, cfg.airspeed_gain_per_s, cfg.airspeed_integral_per_s2, 0.3 * GRAVITY_MPS2,
        )

    def update(self, s: AircraftState, command: Command) -> None:
        """Run every loop once on state ``s`` for ``command``; sets the surface and throttle outputs."""
        key = self._key
        if key[0] is not self.airframe or key[1] is not self.config or key[2] != self.dt_s:
            self._prepare()
        (half_rho, S, half_b, half_c, lim_bank, k_chi, rrl, step, rl, k_phi, k_pfb, Clp, Clb, Clr, Cldr, Clda,
         da_max, ki_roll, CYp, CYr, CYda, Cnp, Cnr, Cnda, cyb, cydr, cnb, cndr, det_lat, x_ref, bl, k_beta,
         dr_max, ki_beta, k_h, cl, weight, CL0, CLq, Cm0, Cmq, det_lon, CLa, Cmde, CLde, k_gamma, pl,
         alpha_max, k_theta, jy_kq, c_m, Cma, de_max, ki_climb, CDp, pi_e_ar, CDde, mass, k_v, ki_v,
         lim_i) = self._k
        dt = self.dt_s
        g = GRAVITY_MPS2
        # max() and min() written out as conditionals (same results, NaN included: max(x, c) keeps x
        # unless c > x; min(c, x) keeps x only if x < c); the builtins cost more than the rest of a line
        V, Vg = s.airspeed_mps, s.ground_speed_mps
        V = 1.0 if 1.0 > V else V
        Vg = 1.0 if 1.0 > Vg else Vg
        phi, theta = s.roll_rad, s.pitch_rad
        p, q, r = s.p_radps, s.q_radps, s.r_radps
        sphi, cphi = math.sin(phi), math.cos(phi)
        qS = half_rho * V * V * S
        hb, hc = half_b / V, half_c / V

        # ---- course -> bank demand -> rate-limited bank command
        if command.course_rad is not None:
            self.course_cmd = wrap_pi(command.course_rad)
            err = wrap_pi(command.course_rad - s.course_rad)
            # linear near the course, and no faster than a turn that can still be rolled
            # out at the roll-rate limit: chi_dot <= sqrt(2 |err| chi_ddot_max)
            lin = k_chi * abs(err)
            cap = math.sqrt(2.0 * abs(err) * 0.5 * g * rrl / Vg)
            chi_dot = math.copysign(lin if lin < cap else cap, err)
        else:
            self.course_cmd = math.nan
            chi_dot = command.turn_rate_radps
        demand = math.atan(chi_dot * Vg / g)
        demand = lim_bank if demand > lim_bank else (-lim_bank if demand < -lim_bank else demand)
        self.bank_demand = demand
        delta = demand - self.bank_cmd
        delta = step if delta > step else (-step if delta < -step else delta)
        self.bank_cmd += delta
        bank_rate_ff = delta / dt

        # ---- roll: Euler-rate demand -> body p -> ailerons (damping inversion)
        e_phi = self.bank_cmd - phi
        # rl: 5 % of the roll-rate limit kept for the lag of the roll response
        phi_dot = bank_rate_ff + k_phi * e_phi + self._i_roll
        phi_dot = rl if phi_dot > rl else (-rl if phi_dot < -rl else phi_dot)
        tth = math.tan(theta)
        kin = (q * sphi + r * cphi) * tth          # phi_dot = p + (q sin phi + r cos phi) tan theta
        # proportional correction on the measured Euler roll rate (the damping inversion alone
        # lags while the yaw rate builds up at turn entry)
        p_cmd = phi_dot - kin + k_pfb * (phi_dot - (p + kin))
        da = -(Clp * hb * p_cmd + Clb * s.beta_rad + Clr * hb * r + Cldr * self.rudder) / Clda
        if -da_max < da < da_max and delta == 0.0:   # integrate only off the bank ramps
            self._i_roll += ki_roll * e_phi * dt
        da = da_max if da > da_max else (-da_max if da < -da_max else da)

        # ---- sideslip: coordinated turn = zero aerodynamic side force (ball centred).
        # Steady lateral balance at the turn's rates, solved jointly for the sideslip and rudder:
        #   CY_beta beta + CY_dr dr = -(CY_p p^ + CY_r r^ + CY_da da)
        #   Cn_beta beta + Cn_dr dr = -(Cn_p p^ + Cn_r r^ + Cn_da da)      (Cn about the CG)
        # beta_t (a fraction of a degree) is the target and dr_t the feedforward; a PI on
        # beta - beta_t does the rest.
        w_turn = g * math.tan(phi) / V
        r_turn = w_turn * cphi * math.cos(theta)
        c1 = CYp * hb * p + CYr * hb * r_turn + CYda * da
        c2 = Cnp * hb * p + Cnr * hb * r_turn + Cnda * da
        beta_t = (-c1 * cndr + cydr * c2) / det_lat - x_ref * r_turn / V
        beta_t = bl if beta_t > bl else (-bl if beta_t < -bl else beta_t)
        dr_t = (-cyb * c2 + cnb * c1) / det_lat
        self.sideslip_cmd = beta_t
        e_beta = s.beta_rad - beta_t
        dr = dr_t + (k_beta * e_beta + self._i_beta) / cndr
        if -dr_max < dr < dr_max:
            self._i_beta += ki_beta * e_beta * dt
        dr = dr_max if dr > dr_max else (-dr_max if dr < -dr_max else dr)

        # ---- altitude -> climb rate -> pitch demand (with turn compensation)
        if command.altitude_m is not None:
            self.altitude_cmd = command.altitude_m
            hdot_c = k_h * (command.altitude_m - s.z_m)
        else:
            self.altitude_cmd = math.nan
            hdot_c = command.climb_rate_mps
        hdot_c = cl if hdot_c > cl else (-cl if hdot_c < -cl else hdot_c)
        # speed protection: more than 1 m/s slower than commanded -> trade height for speed;
        # more than 1 m/s faster (a descent at idle, no airbrakes) -> descend less steeply
        e_v = command.airspeed_mps - s.airspeed_mps
        if e_v > 1.0:
            hdot_c -= e_v - 1.0
            hdot_c = -cl if hdot_c < -cl else hdot_c
        elif e_v < -1.0 and hdot_c < 0.0:
            hdot_c = hdot_c - 3.0 * (e_v + 1.0)
            hdot_c = hdot_c if hdot_c < 0.0 else 0.0
        self.climb_cmd = hdot_c
        x = hdot_c / V
        x = x if x < 0.5 else 0.5
        gamma_c = math.asin(x if x > -0.5 else -0.5)
        # trim at (V, phi, gamma_c): small-angle CG model (uavsim.flight.aerodynamics.trim_point)
        cbank = 0.2 if 0.2 > cphi else cphi
        cg, sg = math.cos(gamma_c), math.sin(gamma_c)
        cl_req = cg / cbank * weight / qS
        qh_turn = w_turn * sphi * hc
        r1 = cl_req - CL0 - CLq * qh_turn
        r2 = -Cm0 - Cmq * qh_turn
        a_trim = (r1 * Cmde - CLde * r2) / det_lon
        x = sg * math.cos(a_trim) + cg * math.sin(a_trim) * cphi
        x = x if x < 1.0 else 1.0
        theta_ff = math.asin(x if x > -1.0 else -1.0)
        e_climb = (hdot_c - s.vz_mps) / V
        theta_c = theta_ff + k_gamma * e_climb + self._i_climb
        theta_c = pl if theta_c > pl else (-pl if theta_c < -pl else theta_c)
        # angle-of-attack protection: never demand more pitch than keeps alpha <= alpha_max
        a_room = alpha_max - s.alpha_rad
        if theta_c > theta + a_room:
            theta_c = theta + a_room
        self.pitch_cmd = theta_c

        # ---- pitch: rate demand incl. the turn's pitch rate, elevator by moment inversion
        theta_dot = k_theta * (theta_c - theta)
        q_cmd = (theta_dot + r * sphi) / cbank
        alpha = s.alpha_rad
        de = (jy_kq * (q_cmd - q) / (qS * c_m) - (Cm0 + Cma * alpha + Cmq * hc * q)) / Cmde
        if -de_max < de < de_max:
            self._i_climb += ki_climb * e_climb * dt
        de = de_max if de > de_max else (-de_max if de < -de_max else de)

        # ---- airspeed by throttle
        self.airspeed_cmd = command.airspeed_mps
        cl_lin = CL0 + CLa * alpha
        drag = qS * (CDp + cl_lin * cl_lin / pi_e_ar + CDde * abs(de))
        thrust = drag + weight * sg + mass * (k_v * e_v + self._i_speed)
        thr = throttle_for_thrust(self.airframe, thrust, V)
        # anti-windup: the propeller gives no negative thrust and no more than full throttle
        if (thrust > 0.0 and thr < 1.0) or (thr >= 1.0 and e_v < 0) or (thrust <= 0.0 and e_v > 0):
            self._i_speed += ki_v * e_v * dt
            self._i_speed = lim_i if self._i_speed > lim_i else (-lim_i if self._i_speed < -lim_i else self._i_speed)

        self.elevator, self.aileron, self.rudder, self.throttle = de, da, dr, thr
