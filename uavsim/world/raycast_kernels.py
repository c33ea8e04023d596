"""Compiled (numba) placement of moving obstacles for ray casts: hold the straight-line movers where
they are at a time, and restore them (``RayCaster.hold`` / ``release`` for compiled callers)."""

from __future__ import annotations

import sys

import numba
import numpy as np

from uavsim import fastpath


@numba.njit(cache=True)
def hold_linear(xp, xi, saved_g, saved_b, A, V, off, t):   # pragma: no cover - compiled
    """Save the mover geom / body positions, then place the geoms at A + V t and the bodies at
    A + V t + off (the same arithmetic as the numpy path)."""
    for i in range(A.shape[0]):
        for c in range(3):
            saved_g[i, c] = xp[i, c]
            saved_b[i, c] = xi[i, c]
            g = A[i, c] + V[i, c] * t
            xp[i, c] = g
            xi[i, c] = g + off[i, c]


@numba.njit(cache=True)
def hold_kernel(xp, xi, S, AVO, t):   # pragma: no cover - compiled
    """``RayCaster.hold`` for compiled callers (arguments from ``RayCaster.hold_parts``)."""
    hold_linear(xp, xi, S[0], S[1], AVO[0], AVO[1], AVO[2], t)


@numba.njit(cache=True)
def restore_kernel(xp, xi, S):   # pragma: no cover - compiled
    """``RayCaster.release`` for compiled callers."""
    restore_saved(xp, xi, S[0], S[1])


@numba.njit(cache=True)
def restore_saved(xp, xi, saved_g, saved_b):   # pragma: no cover - compiled
    for i in range(xp.shape[0]):
        for c in range(3):
            xp[i, c] = saved_g[i, c]
            xi[i, c] = saved_b[i, c]


def _probe():
    """Hold two movers at t and restore them."""
    k = sys.modules[__name__]
    xp, xi = np.arange(6.0).reshape(2, 3), np.arange(6.0, 12.0).reshape(2, 3)
    S = np.zeros((2, 2, 3))
    AVO = np.array([[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], [[0.5, -1.0, 0.0], [2.0, 0.0, 1.0]],
                    [[0.1, 0.2, 0.3], [0.0, 0.0, -0.4]]])
    k.hold_kernel(xp, xi, S, AVO, 1.7)
    held = (xp.copy(), xi.copy(), S.copy())
    k.restore_kernel(xp, xi, S)
    return held, xp, xi


FAST = fastpath.kernel_family("raycast", "moving obstacles placed for compiled ray casts", [__name__], _probe)
