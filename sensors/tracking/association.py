"""Global-nearest-neighbour association with chi-square gating.

The cost of pairing track i with detection j is the squared Mahalanobis
distance of the innovation, d^2 = nu^T S^-1 nu, in the track filter's own
measurement space (Cartesian for the converted and linear filters,
(r, az, el) for the EKF, image plane for the camera). Pairs with d^2 above
the chi-square gate g = chi2.ppf(gate_probability, dim(nu)) are forbidden.
Leaving a track or a detection unassigned costs g/2 each (the standard
non-assignment cost: a pair inside the gate is never worse than leaving
both alone), so the assignment minimises

    sum over pairs d^2_ij + (g/2) (n_unassigned_tracks + n_unassigned_detections),

solved exactly by scipy.optimize.linear_sum_assignment (Jonker-Volgenant) on
the augmented (n_t + n_d) x (n_d + n_t) matrix [[C, D_t], [D_d, 0]] with the
non-assignment costs on the diagonals of the dummy blocks D_t, D_d (Blackman
& Popoli 1999, sec. 6.5). With mixed measurement dimensions the pair costs
d^2_ij - g_ij and zero dummies are used (the same optimum for one g).
A fixed "forbidden" cost instead (1e12, before) makes the solver maximise the
number of pairs first: [[1, 19], [20, inf]] with g = 21.1 gave (0, 1), (1, 0)
(total 39) instead of (0, 0) and a new track (1 + 21.1).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from sensors.detection import Detection
from sensors.tracking import kernels
from sensors.tracking.track import TrackFilter


@lru_cache(maxsize=64)
def chi2_threshold(probability: float, dof: int) -> float:
    """chi2.ppf(probability, dof), cached (scipy's ppf costs tens of microseconds)."""
    return float(chi2.ppf(probability, int(dof)))


def chi2_thresholds(probability: float, dof: np.ndarray) -> np.ndarray:
    """chi2_threshold over an integer array of degrees of freedom."""
    if dof.size and int(dof.flat[0]) == int(dof.min()) == int(dof.max()):
        return np.full(dof.shape, chi2_threshold(probability, int(dof.flat[0])))
    out = np.empty(dof.shape)
    for d in np.unique(dof):
        out[dof == d] = chi2_threshold(probability, int(d))
    return out


@dataclass(frozen=True)
class Association:
    """Result of one association: (track index, detection index) pairs and the leftovers."""

    pairs: list[tuple[int, int]]
    unassigned_tracks: list[int]
    unassigned_detections: list[int]


def mahalanobis_costs(filters: Sequence[TrackFilter], detections: Sequence[Detection]) -> tuple[np.ndarray, np.ndarray]:
    """(d^2 (n_tracks, n_dets), measurement dimension (n_tracks, n_dets)); inf where a filter cannot use a detection."""
    d2 = np.full((len(filters), len(detections)), np.inf)
    dim = np.ones((len(filters), len(detections)), dtype=int)
    for i, f in enumerate(filters):
        for j, det in enumerate(detections):
            try:
                nu, S = f.innovation(det)
            except ValueError:
                continue  # wrong frame for this filter, or the point is behind a camera
            d2[i, j] = float(nu @ np.linalg.solve(S, nu))
            dim[i, j] = nu.shape[0]
    return d2, dim


def augmented_cost(d2: np.ndarray, gate: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """The (n_t + n_d) x (n_d + n_t) assignment matrix [[C, D_t], [D_d, 0]] (module docstring).

    C_ij = d^2_ij - g_ij inside the gate (inf outside), the dummy blocks 0 on their diagonals and
    inf off them, the dummy-dummy block 0: track i left alone costs 0, pair (i, j) costs
    d^2_ij - g_ij <= 0, i.e. d^2_ij against g_ij/2 + g_ij/2 for leaving both unassigned.
    """
    n_t, n_d = d2.shape
    big = np.full((n_t + n_d, n_d + n_t), np.inf)
    big[:n_t, :n_d] = np.where(allowed, d2 - gate, np.inf)
    big[np.arange(n_t), n_d + np.arange(n_t)] = 0.0
    big[n_t + np.arange(n_d), np.arange(n_d)] = 0.0
    big[n_t:, n_d:] = 0.0
    return big


def gnn_associate(d2: np.ndarray, dim: np.ndarray | int, gate_probability: float = 0.9999) -> Association:
    """Gated global-nearest-neighbour assignment on a d^2 cost matrix; ``dim``: the measurement dimension
    of each pair (n_t, n_d), or one int for all (one gate: the conflict-free case is found compiled)."""
    if not 0.0 < gate_probability < 1.0:
        raise ValueError(f"gnn_associate.gate_probability = {gate_probability!r}: must be in (0, 1)")
    n_t, n_d = d2.shape
    if n_t == 0 or n_d == 0:
        return Association([], list(range(n_t)), list(range(n_d)))
    if isinstance(dim, int):   # one measurement dimension for every pair: one gate
        g = chi2_threshold(gate_probability, dim)
        status, ti, dj = kernels.separate_pairs(np.ascontiguousarray(d2, dtype=np.float64), g)
        if status == 0:
            return Association([], list(range(n_t)), list(range(n_d)))
        if status == 1:   # see below: the unique optimum takes every allowed pair
            return _association([(int(i), int(j)) for i, j in zip(ti.tolist(), dj.tolist())], n_t, n_d)
        dim = np.full(d2.shape, dim, dtype=int)
    gate = chi2_thresholds(gate_probability, dim)
    allowed = np.isfinite(d2) & (d2 <= gate)
    if n_d == 1:  # one detection: the optimal assignment is the cheapest allowed track
        i = int(np.argmin(np.where(allowed[:, 0], d2[:, 0], np.inf)))
        if not allowed[i, 0]:
            return Association([], list(range(n_t)), [0])
        return Association([(i, 0)], [k for k in range(n_t) if k != i], [])
    if not allowed.any():
        return Association([], list(range(n_t)), list(range(n_d)))
    if allowed.sum(axis=0).max() <= 1 and allowed.sum(axis=1).max() <= 1 and np.all(d2[allowed] < gate[allowed]):
        # no two allowed pairs share a track or a detection and each costs d^2 - g < 0: the unique
        # optimum takes every one of them (the solver's answer, without building the matrix)
        ti, dj = np.nonzero(allowed)
        pairs = [(int(i), int(j)) for i, j in zip(ti, dj)]
    else:
        rows, cols = linear_sum_assignment(augmented_cost(d2, gate, allowed))
        pairs = [(int(i), int(j)) for i, j in zip(rows, cols) if i < n_t and j < n_d]
    return _association(pairs, n_t, n_d)


def _association(pairs: list[tuple[int, int]], n_t: int, n_d: int) -> Association:
    used_t = {i for i, _ in pairs}
    used_d = {j for _, j in pairs}
    return Association(pairs, [i for i in range(n_t) if i not in used_t], [j for j in range(n_d) if j not in used_d])
