"""The runner's per-control-tick maths, compiled (numba), in the reference's floating-point order.

These are the Python reference's formulas (``uavsim.flight.runner.Runner._state``,
``uavsim.flight.attitude``, ``uavsim.flight.aerodynamics.AeroModel.air_data``,
``uavsim.flight.autopilot.Autopilot.update``, ``uavsim.flight.propulsion.throttle_for_thrust``)
written for ``uavsim.flight.loop_kernel``, operation for operation, so that both give the same doubles:
no fastmath, no reassociation, ``min``/``max`` written out as the conditionals the reference uses, and
``hypot`` as CPython's own (``math.hypot`` of CPython 3.8+ is a compensated algorithm, not libm's
``hypot``, which differs in the last bit in about 1 case in 1000). ``tests/flight/test_loop_kernel.py``
compares each with its reference on random inputs, bit for bit.

Autopilot state ``ap`` (float64, ``AP_FIELDS``): the outputs, logged set-points and integrators of
``Autopilot``; ``cmd`` (``pack_command``): airspeed, course, turn rate, altitude, climb rate (NaN where
the Command has None).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from uavsim.flight.airframe import GRAVITY_MPS2

AP_FIELDS = ("elevator", "aileron", "rudder", "throttle", "bank_cmd", "bank_demand", "course_cmd", "altitude_cmd",
             "climb_cmd", "pitch_cmd", "airspeed_cmd", "sideslip_cmd", "_i_roll", "_i_climb", "_i_speed", "_i_beta")
N_AP = len(AP_FIELDS)
GRAVITY = GRAVITY_MPS2
_DBL_MIN = 2.2250738585072014e-308
_DEG = 180.0 / math.pi


def pack_command(command, out: np.ndarray) -> None:
    """Write a Command into the 5-vector ``out`` (NaN for None)."""
    out[0] = command.airspeed_mps
    out[1] = math.nan if command.course_rad is None else command.course_rad
    out[2] = math.nan if command.turn_rate_radps is None else command.turn_rate_radps
    out[3] = math.nan if command.altitude_m is None else command.altitude_m
    out[4] = math.nan if command.climb_rate_mps is None else command.climb_rate_mps


@numba.njit(cache=True)
def _split(x):
    t = x * 134217729.0   # Veltkamp: 2**27 + 1
    hi = t - (t - x)
    return hi, x - hi


@numba.njit(cache=True)
def _dl_mul(x, y):
    xh, xl = _split(x)
    yh, yl = _split(y)
    p = xh * yh
    q = xh * yl + xl * yh
    z = p + q
    return z, p - z + q + xl * yl


@numba.njit(cache=True)
def hypot2(a: float, b: float) -> float:
    """CPython's ``math.hypot(a, b)`` (Modules/mathmodule.c ``vector_norm``), bit for bit."""
    a, b = abs(a), abs(b)
    if math.isinf(a) or math.isinf(b):
        return math.inf
    if math.isnan(a) or math.isnan(b):
        return math.nan
    mx = a if a > b else b
    if mx == 0.0:
        return 0.0
    post = 1.0
    _, e = math.frexp(mx)
    if e < -1023:   # subnormal: CPython rescales by DBL_MIN first
        a, b, mx, post = a / _DBL_MIN, b / _DBL_MIN, mx / _DBL_MIN, _DBL_MIN
        _, e = math.frexp(mx)
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for x in (a, b):
        ph, pl = _dl_mul(x * scale, x * scale)
        s = csum + ph
        frac2 += (csum - s) + ph
        csum = s
        frac1 += pl
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    ph, pl = _dl_mul(-h, h)
    s = csum + ph
    frac2 += (csum - s) + ph
    csum = s
    frac1 += pl
    x = csum - 1.0 + (frac1 + frac2)
    h += x / (2.0 * h)
    return post * (h / scale)


@numba.njit(cache=True)
def wrap_pi(angle: float) -> float:
    """``uavsim.flight.attitude.wrap_pi`` (numba's float % has Python's semantics)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True)
def state(qpos, qvel, wind_e: float, wind_n: float, wind_u: float) -> tuple:
    """``Runner._state`` in constant wind: (x, y, z, vx, vy, vz, roll, pitch, heading, p, q, r (FRD), Va, alpha,
    beta, course, ground speed)."""
    x, y, z, qw, qx, qy, qz = qpos[0], qpos[1], qpos[2], qpos[3], qpos[4], qpos[5], qpos[6]
    vx, vy, vz, p, q, r = qvel[0], qvel[1], qvel[2], qvel[3], qvel[4], qvel[5]
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    wx, wy, wz = qw * qx, qw * qy, qw * qz
    R0, R1, R2 = 1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)
    R3, R4, R5 = 2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)
    R6, R7, R8 = 2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)
    s = R6
    pitch = math.asin(s if -1.0 < s < 1.0 else (1.0 if s > 0 else -1.0))
    roll = math.atan2(R7, R8)
    heading = math.atan2(R0, R3)
    ax, ay, az = vx - wind_e, vy - wind_n, vz - wind_u
    u = R0 * ax + R3 * ay + R6 * az
    v = R1 * ax + R4 * ay + R7 * az
    w = R2 * ax + R5 * ay + R8 * az
    va = math.sqrt(u * u + v * v + w * w)
    if va < 1e-9:
        va, alpha, beta = 0.0, 0.0, 0.0
    else:
        sb = -v / va
        sb = 1.0 if not sb < 1.0 else sb          # min(1.0, sb)
        sb = sb if sb > -1.0 else -1.0             # max(-1.0, .)
        alpha, beta = math.atan2(-w, u), math.asin(sb)
    return (x, y, z, vx, vy, vz, roll, pitch, heading, p, -q, -r, va, alpha, beta,
            math.atan2(vx, vy), hypot2(vx, vy))


@numba.njit(cache=True)
def log_row(row, t: float, s: tuple, ap) -> None:
    """``Runner._log``'s row of state ``s`` (``state``) and autopilot ``ap`` into ``row``."""
    x, y, z, vx, vy, vz, roll, pitch, heading, p, q, r, va, alpha, beta, course, _ = s
    sr, cr = math.sin(roll), math.cos(roll)
    tp = math.tan(pitch)
    rr = p + (q * sr + r * cr) * tp
    row[0], row[1], row[2], row[3], row[4], row[5], row[6] = t, x, y, z, vx, vy, vz
    row[7], row[8], row[9] = roll * _DEG, pitch * _DEG, heading * _DEG
    row[10], row[11], row[12], row[13], row[14] = va, alpha * _DEG, beta * _DEG, ap[4] * _DEG, ap[6] * _DEG
    row[15], row[16], row[17], row[18], row[19] = course * _DEG, rr * _DEG, p * _DEG, q * _DEG, r * _DEG
    row[20], row[21], row[22], row[23] = ap[3], ap[0] * _DEG, ap[1] * _DEG, ap[2] * _DEG
    row[24], row[25], row[26], row[27] = ap[7], ap[8], ap[10], ap[5] * _DEG


@numba.njit(cache=True)
def autopilot_update(k, dt: float, s: tuple, cmd, ap) -> None:
    """``Autopilot.update`` on state ``s`` (``state``) for command ``cmd`` (``pack_command``); ``k`` is
    ``Autopilot._k`` followed by the propeller's thrust constant and k_motor. Updates ``ap`` in place."""
    half_rho, S, half_b, half_c, lim_bank, k_chi, rrl, step, rl, k_phi = k[0], k[1], k[2], k[3], k[4], k[5], k[6], \
        k[7], k[8], k[9]
    k_pfb, Clp, Clb, Clr, Cldr, Clda, da_max, ki_roll, CYp, CYr = k[10], k[11], k[12], k[13], k[14], k[15], k[16], \
        k[17], k[18], k[19]
    CYda, Cnp, Cnr, Cnda, cyb, cydr, cnb, cndr, det_lat, x_ref = k[20], k[21], k[22], k[23], k[24], k[25], k[26], \
        k[27], k[28], k[29]
    bl, k_beta, dr_max, ki_beta, k_h, cl, weight, CL0, CLq, Cm0 = k[30], k[31], k[32], k[33], k[34], k[35], k[36], \
        k[37], k[38], k[39]
    Cmq, det_lon, CLa, Cmde, CLde, k_gamma, pl, alpha_max, k_theta, jy_kq = k[40], k[41], k[42], k[43], k[44], k[45], \
        k[46], k[47], k[48], k[49]
    c_m, Cma, de_max, ki_climb, CDp, pi_e_ar, CDde, mass, k_v, ki_v = k[50], k[51], k[52], k[53], k[54], k[55], k[56], \
        k[57], k[58], k[59]
    lim_i, k_prop, k_motor = k[60], k[61], k[62]
    g = GRAVITY
    _, _, z_m, _, _, vz, phi, theta, _, p, q, r, V, alpha_s, beta_s, course, Vg = s
    V_meas = V
    V = 1.0 if 1.0 > V else V
    Vg = 1.0 if 1.0 > Vg else Vg
    sphi, cphi = math.sin(phi), math.cos(phi)
    qS = half_rho * V * V * S
    hb, hc = half_b / V, half_c / V

    # ---- course -> bank demand -> rate-limited bank command
    if not math.isnan(cmd[1]):
        ap[6] = wrap_pi(cmd[1])
        err = wrap_pi(cmd[1] - course)
        lin = k_chi * abs(err)
        cap = math.sqrt(2.0 * abs(err) * 0.5 * g * rrl / Vg)
        chi_dot = math.copysign(lin if lin < cap else cap, err)
    else:
        ap[6] = math.nan
        chi_dot = cmd[2]
    demand = math.atan(chi_dot * Vg / g)
    demand = lim_bank if demand > lim_bank else (-lim_bank if demand < -lim_bank else demand)
    ap[5] = demand
    delta = demand - ap[4]
    delta = step if delta > step else (-step if delta < -step else delta)
    ap[4] += delta
    bank_rate_ff = delta / dt

    # ---- roll
    e_phi = ap[4] - phi
    phi_dot = bank_rate_ff + k_phi * e_phi + ap[12]
    phi_dot = rl if phi_dot > rl else (-rl if phi_dot < -rl else phi_dot)
    tth = math.tan(theta)
    kin = (q * sphi + r * cphi) * tth
    p_cmd = phi_dot - kin + k_pfb * (phi_dot - (p + kin))
    da = -(Clp * hb * p_cmd + Clb * beta_s + Clr * hb * r + Cldr * ap[2]) / Clda
    if -da_max < da < da_max and delta == 0.0:
        ap[12] += ki_roll * e_phi * dt
    da = da_max if da > da_max else (-da_max if da < -da_max else da)

    # ---- sideslip
    w_turn = g * math.tan(phi) / V
    r_turn = w_turn * cphi * math.cos(theta)
    c1 = CYp * hb * p + CYr * hb * r_turn + CYda * da
    c2 = Cnp * hb * p + Cnr * hb * r_turn + Cnda * da
    beta_t = (-c1 * cndr + cydr * c2) / det_lat - x_ref * r_turn / V
    beta_t = bl if beta_t > bl else (-bl if beta_t < -bl else beta_t)
    dr_t = (-cyb * c2 + cnb * c1) / det_lat
    ap[11] = beta_t
    e_beta = beta_s - beta_t
    dr = dr_t + (k_beta * e_beta + ap[15]) / cndr
    if -dr_max < dr < dr_max:
        ap[15] += ki_beta * e_beta * dt
    dr = dr_max if dr > dr_max else (-dr_max if dr < -dr_max else dr)

    # ---- altitude -> climb rate -> pitch demand
    if not math.isnan(cmd[3]):
        ap[7] = cmd[3]
        hdot_c = k_h * (cmd[3] - z_m)
    else:
        ap[7] = math.nan
        hdot_c = cmd[4]
    hdot_c = cl if hdot_c > cl else (-cl if hdot_c < -cl else hdot_c)
    e_v = cmd[0] - V_meas
    if e_v > 1.0:
        hdot_c -= e_v - 1.0
        hdot_c = -cl if hdot_c < -cl else hdot_c
    elif e_v < -1.0 and hdot_c < 0.0:
        hdot_c = hdot_c - 3.0 * (e_v + 1.0)
        hdot_c = hdot_c if hdot_c < 0.0 else 0.0
    ap[8] = hdot_c
    x = hdot_c / V
    x = x if x < 0.5 else 0.5
    gamma_c = math.asin(x if x > -0.5 else -0.5)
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
    e_climb = (hdot_c - vz) / V
    theta_c = theta_ff + k_gamma * e_climb + ap[13]
    theta_c = pl if theta_c > pl else (-pl if theta_c < -pl else theta_c)
    a_room = alpha_max - alpha_s
    if theta_c > theta + a_room:
        theta_c = theta + a_room
    ap[9] = theta_c

    # ---- pitch
    theta_dot = k_theta * (theta_c - theta)
    q_cmd = (theta_dot + r * sphi) / cbank
    alpha = alpha_s
    de = (jy_kq * (q_cmd - q) / (qS * c_m) - (Cm0 + Cma * alpha + Cmq * hc * q)) / Cmde
    if -de_max < de < de_max:
        ap[13] += ki_climb * e_climb * dt
    de = de_max if de > de_max else (-de_max if de < -de_max else de)

    # ---- airspeed by throttle (throttle_for_thrust inlined)
    ap[10] = cmd[0]
    cl_lin = CL0 + CLa * alpha
    drag = qS * (CDp + cl_lin * cl_lin / pi_e_ar + CDde * abs(de))
    thrust = drag + weight * sg + mass * (k_v * e_v + ap[14])
    tpos = 0.0 if 0.0 > thrust else thrust      # max(thrust, 0.0)
    xt = tpos / k_prop + V * V
    dtr = math.sqrt(xt) / k_motor
    thr = 0.0 if dtr < 0.0 else (1.0 if dtr > 1.0 else dtr)
    if (thrust > 0.0 and thr < 1.0) or (thr >= 1.0 and e_v < 0) or (thrust <= 0.0 and e_v > 0):
        ap[14] += ki_v * e_v * dt
        ap[14] = lim_i if ap[14] > lim_i else (-lim_i if ap[14] < -lim_i else ap[14])
    ap[0], ap[1], ap[2], ap[3] = de, da, dr, thr
