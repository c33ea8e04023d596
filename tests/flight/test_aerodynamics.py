"""Aerodynamic forces and moments at known conditions against values computed by hand from the formulas."""

import dataclasses
import math

import pytest

from uavsim.flight.aerodynamics import (
    AeroModel,
    effective_longitudinal,
    lift_coefficient_static,
    stall_blend,
    trim_point,
)
from uavsim.flight.airframe import load_airframe
from uavsim.flight.propulsion import throttle_for_thrust, thrust_n

AF = load_airframe("aerosonde4")
AF0 = dataclasses.replace(AF, aero_ref_flu_m=(0.0, 0.0, 0.0))   # coefficients referred to the CG
K = AF.coefficients
RHO, S, B, C = 1.2682, 0.9295, 3.76428, 0.246922
V = 12.0
QS = 0.5 * RHO * V * V * S
PIEAR = math.pi * 0.9 * B * B / S


def sigma(a, M=50.0, a0=0.47):
    return (1 + math.exp(-M * (a - a0)) + math.exp(M * (a + a0))) / ((1 + math.exp(-M * (a - a0))) * (1 + math.exp(M * (a + a0))))


def test_level_zero_alpha_zero_rates():
    Fx, Fy, Fz, Mx, My, Mz = AeroModel(AF0).forces_moments(V, 0, 0, 0, 0, 0, 0, 0, 0)
    s = sigma(0.0)
    CL = (1 - s) * 0.23
    CD = 0.043 + 0.23 ** 2 / PIEAR
    assert Fx == pytest.approx(-QS * CD, rel=1e-12)          # drag along -x
    assert Fz == pytest.approx(QS * CL, rel=1e-12)           # lift up (FLU z)
    assert My == pytest.approx(-QS * C * 0.0135, rel=1e-12)  # Cm0 > 0 is nose up = -y in FLU
    assert Fy == Mx == Mz == 0.0


def test_pure_sideslip():
    beta = math.radians(5.0)
    # wind from the right (FRD v > 0) = FLU v < 0
    Fx, Fy, Fz, Mx, My, Mz = AeroModel(AF0).forces_moments(V * math.cos(beta), -V * math.sin(beta), 0, 0, 0, 0, 0, 0, 0)
    assert Fy == pytest.approx(-QS * (-0.98) * beta, rel=1e-12)        # side force to the left (FLU +y)
    assert Mx == pytest.approx(QS * B * (-0.13) * beta, rel=1e-12)     # dihedral effect: roll left
    assert Mz == pytest.approx(-QS * B * 0.073 * beta, rel=1e-12)      # weathervane: nose right = -z FLU
    assert Fz == pytest.approx(QS * (1 - sigma(0.0)) * 0.23, rel=1e-12)


def test_pure_roll_rate():
    p = 0.5
    phat = B * p / (2 * V)
    Fx, Fy, Fz, Mx, My, Mz = AeroModel(AF0).forces_moments(V, 0, 0, p, 0, 0, 0, 0, 0)
    assert Mx == pytest.approx(QS * B * (-0.51) * phat, rel=1e-12)     # roll damping
    assert Mz == pytest.approx(-QS * B * 0.069 * phat, rel=1e-12)      # C_n_p
    assert Fy == pytest.approx(0.0, abs=1e-12)                          # C_Y_p = 0


def test_angle_of_attack_pitch_rate_and_elevator():
    a, q_frd, de = math.radians(6.0), 0.3, math.radians(-5.0)
    u, w_flu = V * math.cos(a), -V * math.sin(a)
    Fx, Fy, Fz, Mx, My, Mz = AeroModel(AF0).forces_moments(u, 0, w_flu, 0, -q_frd, 0, de, 0, 0)
    s = sigma(a)
    cl_lin = 0.23 + 5.61 * a
    qhat = C * q_frd / (2 * V)
    L = QS * ((1 - s) * cl_lin + s * 2 * math.sin(a) ** 2 * math.cos(a) + 7.95 * qhat + 0.13 * de)
    D = QS * (0.043 + cl_lin ** 2 / PIEAR + 0.0135 * abs(de))
    assert Fx == pytest.approx(-D * math.cos(a) + L * math.sin(a), rel=1e-12)
    assert Fz == pytest.approx(D * math.sin(a) + L * math.cos(a), rel=1e-12)
    m = QS * C * (0.0135 - 2.74 * a - 38.21 * qhat - 0.99 * de)
    assert My == pytest.approx(-m, rel=1e-12)


def test_surfaces_lateral():
    da, dr = math.radians(10.0), math.radians(-8.0)
    Fx, Fy, Fz, Mx, My, Mz = AeroModel(AF0).forces_moments(V, 0, 0, 0, 0, 0, 0, da, dr)
    assert Fy == pytest.approx(-QS * (0.075 * da + 0.19 * dr), rel=1e-12)
    assert Mx == pytest.approx(QS * B * (0.17 * da + 0.0024 * dr), rel=1e-12)
    assert Mz == pytest.approx(-QS * B * (-0.011 * da - 0.069 * dr), rel=1e-12)


def test_reference_point_transfer_is_rigid_body_exact():
    """With the CG aft of the reference point: air velocity at P = v + w x r_P, M_cg = M_P + r_P x F."""
    rx = AF.aero_ref_flu_m[0]
    u, v, w, p, q, r = 11.0, -0.7, -0.9, 0.2, -0.25, 0.15
    got = AeroModel(AF).forces_moments(u, v, w, p, q, r, 0.05, -0.03, 0.02)
    vp = (u + q * 0.0 - r * 0.0, v + r * rx - p * 0.0, w + p * 0.0 - q * rx)
    F = AeroModel(AF0).forces_moments(*vp, p, q, r, 0.05, -0.03, 0.02)
    rP = (rx, 0.0, 0.0)
    cross = (rP[1] * F[2] - rP[2] * F[1], rP[2] * F[0] - rP[0] * F[2], rP[0] * F[1] - rP[1] * F[0])
    assert got[:3] == pytest.approx(F[:3], rel=1e-12)
    assert got[3:] == pytest.approx(tuple(F[3 + i] + cross[i] for i in range(3)), rel=1e-12, abs=1e-12)


def test_effective_cg_coefficients_match_model_derivatives():
    e = effective_longitudinal(AF)
    m = AeroModel(AF)
    Va = 12.0
    qS = 0.5 * RHO * Va * Va * S

    def cm(alpha, q_frd=0.0):
        return -m.forces_moments(Va * math.cos(alpha), 0, -Va * math.sin(alpha), 0, -q_frd, 0, 0, 0, 0)[4] / (qS * C)

    h = 1e-5
    assert (cm(0.05 + h) - cm(0.05 - h)) / (2 * h) == pytest.approx(e.Cma, rel=0.02)
    dq = 1e-4
    assert (cm(0.02, dq) - cm(0.02, -dq)) / (2 * dq) / (C / (2 * Va)) == pytest.approx(e.Cmq, rel=0.02)
    assert AF.static_margin_chords() == pytest.approx(-e.Cma / e.CLa)


def test_stall_blend_and_lift_curve():
    assert stall_blend(0.0, 50, 0.47) < 1e-9
    assert stall_blend(0.47, 50, 0.47) == pytest.approx(0.5, abs=1e-6)
    assert stall_blend(1.0, 50, 0.47) > 1 - 1e-9
    cl_max, a_max = AF.lift_curve_max()
    assert 0.3 < a_max < 0.47 and cl_max == pytest.approx(lift_coefficient_static(AF, a_max))
    s = sigma(0.1)
    assert lift_coefficient_static(AF, 0.1) == pytest.approx((1 - s) * (0.23 + 0.561) + s * 2 * math.sin(0.1) ** 2 * math.cos(0.1), rel=1e-12)


@pytest.mark.parametrize("V,bank_deg", [(8.0, 0.0), (10.0, 30.0), (15.0, 45.0)])
def test_trim_point_balances_the_full_model(V, bank_deg):
    tp = trim_point(AF, V, math.radians(bank_deg))
    phi = math.radians(bank_deg)
    q_frd = 9.81 * math.tan(phi) / V * math.sin(phi)
    a = tp.alpha_rad
    F = AeroModel(AF).forces_moments(V * math.cos(a), 0, -V * math.sin(a), 0, -q_frd, 0, tp.elevator_rad, 0, 0)
    qS = 0.5 * RHO * V * V * S
    lift = F[2] * math.cos(a) + F[0] * math.sin(a)    # perpendicular to the air velocity, in the symmetry plane
    assert lift == pytest.approx(AF.weight_n / math.cos(phi), rel=0.01)
    assert abs(F[4]) / (qS * C) < 2e-3                 # pitch moment ~ 0 (linear design model)
    assert 0.0 < tp.throttle < 1.0
    assert a < AF.stall_alpha_rad()


def test_propeller():
    k = 0.5 * RHO * 0.1297 * 1.0
    assert thrust_n(AF, 10.0, 0.8) == pytest.approx(k * ((22 * 0.8) ** 2 - 100.0), rel=1e-12)
    assert thrust_n(AF, 15.0, 0.1) == 0.0          # clamped windmilling branch
    assert thrust_n(AF, 0.0, 2.0) == pytest.approx(k * 22 ** 2)   # throttle clipped to 1
    T = thrust_n(AF, 12.0, 0.7)
    assert throttle_for_thrust(AF, T, 12.0) == pytest.approx(0.7, rel=1e-12)
