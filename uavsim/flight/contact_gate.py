"""Skip MuJoCo's collision detection on steps where no contact is possible (exact).

A sense-and-avoid flight spends nearly all of its steps far from every
obstacle and from the ground, yet ``mj_step`` runs its broad and narrow
phases every step (about 3 of its 5 us in the standard encounter). MuJoCo
detects contacts at the start of a step, from ``qpos`` and ``mocap_pos``, and
a pair can only touch when the geoms come within their margins of each
other. Every geom lies inside its bounding box (``geom_aabb``, in the geom's
frame) and its bounding sphere (``geom_rbound``). So when the airframe's
bounding sphere about its CG is clear, by the margins, of every geom it could
collide with (static geoms by their oriented boxes, planes, mocap obstacles by
their spheres at their current positions), the contact stage is
disabled for that step (``mjDSBL_CONTACT``) and MuJoCo produces exactly the
no-contact step it would have produced anyway. ``tests/test_runner.py``
checks a flight with and without the gate bit for bit, through a close pass.

``ContactGate.build`` returns None (no gating) for worlds it cannot bound:
explicit contact pairs, height fields, or collidable geoms on other moving
(non-mocap) bodies.
"""

from __future__ import annotations

import math
import sys

import mujoco
import numba
import numpy as np

from uavsim import fastpath

_EPS_M = 1e-6


def _collides(model: mujoco.MjModel, g1: int, g2: int) -> bool:
    return bool((model.geom_contype[g1] & model.geom_conaffinity[g2]) or
                (model.geom_contype[g2] & model.geom_conaffinity[g1]))


class ContactGate:
    """What the airframe could touch (see the module docstring).

    radius_m: the airframe's bounding sphere about its CG, margins included [m];
    boxes (k, 16): static geoms' boxes: world centre (3), rotation (9, row-major, world <- geom),
    half sizes (3), margin (1); planes (k, 7): point, unit normal, margin;
    mocap (k, 2): mocap index, reach from the mocap body's origin (offset + rbound + margins).
    """

    def __init__(self, radius_m: float, boxes: np.ndarray, planes: np.ndarray, mocap: np.ndarray) -> None:
        self.radius_m = radius_m
        self.boxes, self.planes, self.mocap = boxes, planes, mocap
        self.n_closed = 0  # times the runner switched the collision stage off (diagnostics, tests)

    @classmethod
    def build(cls, model: mujoco.MjModel, data: mujoco.MjData, airframe_body: int) -> "ContactGate | None":
        if model.npair > 0 or model.nexclude > 0:
            return None
        own = [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) == airframe_body
               and (model.geom_contype[g] or model.geom_conaffinity[g])]
        if not own:
            return None
        radius = max(float(np.linalg.norm(model.geom_pos[g])) + float(model.geom_rbound[g]) + float(model.geom_margin[g])
                     for g in own)
        boxes, planes, mocap = [], [], []
        for g in range(model.ngeom):
            b = int(model.geom_bodyid[g])
            if b == airframe_body or not any(_collides(model, g, o) for o in own):
                continue
            margin = float(model.geom_margin[g]) + max(float(model.geom_margin[o]) for o in own)
            gtype = int(model.geom_type[g])
            if gtype == int(mujoco.mjtGeom.mjGEOM_HFIELD):
                return None
            if gtype == int(mujoco.mjtGeom.mjGEOM_PLANE):
                if b != 0 and int(model.body_weldid[b]) != 0:
                    return None
                n = data.geom_xmat[g].reshape(3, 3)[:, 2]
                planes.append((*data.geom_xpos[g], *n, margin))
                continue
            reach = float(model.geom_rbound[g]) + margin
            if not reach > 0.0 or not math.isfinite(reach):
                return None
            mid = int(model.body_mocapid[b])
            if mid >= 0 and int(model.body_parentid[b]) == 0:
                mocap.append((mid, float(np.linalg.norm(model.geom_pos[g])) + reach))
            elif mid < 0 and int(model.body_weldid[b]) == 0:
                R = data.geom_xmat[g].reshape(3, 3)
                centre = data.geom_xpos[g] + R @ model.geom_aabb[g, :3]
                boxes.append((*centre, *R.ravel(), *model.geom_aabb[g, 3:], margin))
            else:
                return None  # a collidable geom on another moving body: not bounded here
        return cls(radius, np.array(boxes, dtype=float).reshape(-1, 16), np.array(planes, dtype=float).reshape(-1, 7),
                   np.array(mocap, dtype=float).reshape(-1, 2))


@numba.njit(cache=True)
def contact_possible(qpos: np.ndarray, radius: float, boxes: np.ndarray, planes: np.ndarray, mocap: np.ndarray,
                     mocap_pos: np.ndarray) -> bool:
    """Whether the airframe's sphere (CG qpos[:3], ``radius``) comes within the margins of any plane,
    static geom box or mocap sphere."""
    x, y, z = qpos[0], qpos[1], qpos[2]
    for k in range(planes.shape[0]):
        h = (x - planes[k, 0]) * planes[k, 3] + (y - planes[k, 1]) * planes[k, 4] + (z - planes[k, 2]) * planes[k, 5]
        if h <= radius + planes[k, 6] + _EPS_M:
            return True
    for k in range(boxes.shape[0]):
        dx, dy, dz = x - boxes[k, 0], y - boxes[k, 1], z - boxes[k, 2]
        d2 = 0.0
        for a in range(3):  # local coordinate a = column a of the rotation . d, beyond the half size
            u = boxes[k, 3 + a] * dx + boxes[k, 6 + a] * dy + boxes[k, 9 + a] * dz
            e = abs(u) - boxes[k, 12 + a]
            if e > 0.0:
                d2 += e * e
        r = radius + boxes[k, 15] + _EPS_M
        if d2 <= r * r:
            return True
    for k in range(mocap.shape[0]):
        m = int(mocap[k, 0])
        dx, dy, dz = x - mocap_pos[m, 0], y - mocap_pos[m, 1], z - mocap_pos[m, 2]
        r = radius + mocap[k, 1] + _EPS_M
        if dx * dx + dy * dy + dz * dz <= r * r:
            return True
    return False


def _probe():
    """The gate's answer near and away from a plane, a rotated box and a mocap sphere."""
    k = sys.modules[__name__]
    box = np.array([[5.0, 0.0, 50.0, 0.8, -0.6, 0.0, 0.6, 0.8, 0.0, 0.0, 0.0, 1.0, 1.0, 2.0, 3.0, 0.1]])
    plane = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]])
    mocap, mocap_pos = np.array([[1.0, 0.5]]), np.array([[0.0, 0.0, 0.0], [0.0, 8.0, 50.0]])
    return np.array([k.contact_possible(np.array([x, y, z, 1.0, 0.0, 0.0, 0.0]), 1.9, box, plane, mocap, mocap_pos)
                     for x, y, z in ((0.0, 0.0, 1.0), (0.0, 0.0, 50.0), (3.2, 0.0, 50.0), (0.0, 5.7, 50.0),
                                     (-20.0, 0.0, 50.0))])


FAST = fastpath.kernel_family("contact_gate", "the test that skips MuJoCo's collision stage where no contact is "
                              "possible", [__name__], _probe)
