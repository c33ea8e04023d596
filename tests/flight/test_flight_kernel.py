"""The compiled per-step wrench (uavsim.flight.aero_kernel) against the readable AeroModel + thrust."""

import math

import numpy as np
import pytest

from uavsim.flight.aero_kernel import airframe_wrench, pack_constants
from uavsim.flight.aerodynamics import AeroModel
from uavsim.flight.airframe import load_airframe
from uavsim.flight.propulsion import thrust_n


def _reference(af, aero, qpos, qvel, wind, controls):
    """Rotation, air velocity, AeroModel.forces_moments and thrust in numpy: the kernel's definition."""
    w, x, y, z = qpos[3:7]
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    u, v, ww = R.T @ (qvel[:3] - wind)
    de, da, dr, thr = controls
    F = np.array(aero.forces_moments(u, v, ww, *qvel[3:], de, da, dr))
    F[0] += thrust_n(af, math.sqrt(u * u + v * v + ww * ww), thr)
    return np.concatenate([R @ F[:3], R @ F[3:]])


@pytest.mark.parametrize("seed", range(5))
def test_kernel_matches_aero_model_and_thrust(seed):
    af = load_airframe("aerosonde4")
    aero = AeroModel(af)
    rng = np.random.default_rng(seed)
    wind = rng.normal(size=3)
    tk = 0.5 * af.rho_kgpm3 * af.S_prop_m2 * af.C_prop
    consts = pack_constants(aero._c, tuple(wind), tk, af.k_motor_mps)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        qpos = np.concatenate([rng.normal(size=3) * 100, q])
        qvel = np.concatenate([rng.normal(size=3) * 10 + [0, 15, 0], rng.normal(size=3)])
        controls = np.array([*rng.uniform(-0.5, 0.5, 3), rng.uniform(0, 1)])
        out = np.zeros(6)
        z = airframe_wrench(qpos, qvel, consts, controls, out)
        assert z == qpos[2]
        ref = _reference(af, aero, qpos, qvel, wind, controls)
        np.testing.assert_allclose(out, ref, rtol=1e-10, atol=1e-9)


def test_kernel_still_air_gives_only_thrust_from_rest():
    af = load_airframe("aerosonde4")
    aero = AeroModel(af)
    tk = 0.5 * af.rho_kgpm3 * af.S_prop_m2 * af.C_prop
    consts = pack_constants(aero._c, (0.0, 0.0, 0.0), tk, af.k_motor_mps)
    out = np.zeros(6)
    airframe_wrench(np.array([0, 0, 10, 1, 0, 0, 0.0]), np.zeros(6), consts, np.array([0, 0, 0, 0.5]), out)
    # identity attitude: body x (forward) is world east; static thrust k (k_m^2 dt^2)
    assert out[0] == pytest.approx(tk * (af.k_motor_mps * 0.5) ** 2, rel=1e-12)
    assert np.all(out[1:] == 0.0)


def test_pack_constants_refuses_a_short_vector():
    with pytest.raises(ValueError, match="aero_constants"):
        pack_constants((1.0,) * 10, (0.0, 0.0, 0.0), 1.0, 1.0)
