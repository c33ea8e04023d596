"""The inner bisection of ``uavsim.encounter.metrics._project_distance``, compiled (numba).

For a fixed multiplier lam per point, each KKT component a u + lam m u^(m-1) / a = q
(thesis eq. 4.40's exponent m, normalised coordinate u = x / a) is a monotone 1-D root on
[0, q / a], bisected 48 times. The reference runs the 48 halvings as numpy operations on all
points at once (2,688 array passes per distance call, whatever the number of points);
here one call does them per point, with the same IEEE operations in the same order (no
fastmath), so the result is the reference's bit for bit. Only for m = 2 (ellipsoids) and
m = 3, where numpy's ``mid ** (m - 1)`` is ``mid`` or ``mid * mid`` exactly (numpy's fast
scalar powers); other exponents keep the numpy loop, whose ``power`` is numpy's own SIMD
code (not libm's). The outer bisection on log lam (numpy's SIMD ``exp``) and the sums stay in
numpy in the caller; for m = 2 the rest of each outer step (Gamma, the bracket, the next
midpoint) and the final distance are compiled too (``outer_step``, ``final_distance``), with
numpy's own order of operations for its square, its sum of three and its norm, so that only
``numpy.exp`` is called per step.
"""

from __future__ import annotations

import math
import sys

import numba
import numpy as np

from uavsim import fastpath

__all__ = ["inner_bisection", "outer_step", "final_distance", "SQUARE_EXPONENTS"]

SQUARE_EXPONENTS = (2.0, 3.0)   # m for which mid ** (m - 1) is mid (m = 2) or mid * mid (m = 3) exactly


@numba.njit(cache=True)
def inner_bisection(lam, q, u_q, axes, m, out):  # pragma: no cover - compiled
    """out[i, j] = the 48-halving root u of axes[j] u + (lam[i] m / axes[j]) u^(m - 1) = q[i, j] on
    [0, u_q[i, j]] (the midpoint of the last bracket), m = 2 or 3."""
    square = m == 3.0
    a0, a1, a2 = axes[0], axes[1], axes[2]
    for i in range(q.shape[0]):
        # the three components' halvings side by side (independent chains: the CPU overlaps them)
        q0, q1, q2 = q[i, 0], q[i, 1], q[i, 2]
        lm = lam[i] * m
        k0, k1, k2 = lm / a0, lm / a1, lm / a2
        lo0 = lo1 = lo2 = 0.0
        hi0, hi1, hi2 = u_q[i, 0], u_q[i, 1], u_q[i, 2]
        for _ in range(48):
            m0, m1, m2 = 0.5 * (lo0 + hi0), 0.5 * (lo1 + hi1), 0.5 * (lo2 + hi2)
            if square:
                p0, p1, p2 = m0 * m0, m1 * m1, m2 * m2
            else:
                p0, p1, p2 = m0, m1, m2
            if a0 * m0 + k0 * p0 - q0 > 0:
                hi0 = m0
            else:
                lo0 = m0
            if a1 * m1 + k1 * p1 - q1 > 0:
                hi1 = m1
            else:
                lo1 = m1
            if a2 * m2 + k2 * p2 - q2 > 0:
                hi2 = m2
            else:
                lo2 = m2
        out[i, 0], out[i, 1], out[i, 2] = 0.5 * (lo0 + hi0), 0.5 * (lo1 + hi1), 0.5 * (lo2 + hi2)


@numba.njit(cache=True)
def outer_step(lam, q, u_q, axes, lo, hi, mid, u):  # pragma: no cover - compiled
    """One step of the outer bisection on log lam for m = 2, after the caller's lam = numpy.exp(mid): u =
    the inner roots at lam (``inner_bisection``), Gamma = (u0 u0 + u1 u1) + u2 u2 (numpy's ``sum(u ** 2,
    axis=1)``: its square and its left-to-right sum of three), lo = mid where Gamma > 1 (lam too small),
    else hi = mid; then the next mid = 0.5 (lo + hi)."""
    inner_bisection(lam, q, u_q, axes, 2.0, u)
    for i in range(q.shape[0]):
        g = (u[i, 0] * u[i, 0] + u[i, 1] * u[i, 1]) + u[i, 2] * u[i, 2]
        if g > 1.0:
            lo[i] = mid[i]
        else:
            hi[i] = mid[i]
        mid[i] = 0.5 * (lo[i] + hi[i])


@numba.njit(cache=True)
def final_distance(lam, q, u_q, axes, u, out):  # pragma: no cover - compiled
    """m = 2: the inner roots at the last lam and |u a - q| (numpy's ``linalg.norm(u * axes - q, axis=1)``:
    the square root of the left-to-right sum of the three squares)."""
    inner_bisection(lam, q, u_q, axes, 2.0, u)
    for i in range(q.shape[0]):
        x0, x1, x2 = u[i, 0] * axes[0] - q[i, 0], u[i, 1] * axes[1] - q[i, 1], u[i, 2] * axes[2] - q[i, 2]
        out[i] = math.sqrt((x0 * x0 + x1 * x1) + x2 * x2)


def _probe():
    k = sys.modules[__name__]
    q = np.array([[3.5, 0.2, 0.1], [0.0, 2.0, 1.5], [1e-3, 1e3, 0.0]])
    axes = np.array([3.0, 1.5, 1.0])
    out2, out3 = np.zeros((3, 3)), np.zeros((3, 3))
    lam = np.array([0.5, 1e-7, 3e4])
    k.inner_bisection(lam, q, q / axes, axes, 2.0, out2)
    k.inner_bisection(lam, q, q / axes, axes, 3.0, out3)
    lo, hi, mid, u, d = np.full(3, -40.0), np.full(3, 40.0), np.zeros(3), np.zeros((3, 3)), np.zeros(3)
    for _ in range(4):
        k.outer_step(np.exp(mid), q, q / axes, axes, lo, hi, mid, u)
    k.final_distance(np.exp(mid), q, q / axes, axes, u, d)
    return out2, out3, lo, hi, mid, d


FAST = fastpath.kernel_family("metrics", "the inner bisection of the surface distance to an ellipsoid",
                              [__name__], _probe)
