"""Gating costs of TrackManager (sensors.tracking.manager): d^2 of detections against tracks.

Tracks are the manager's entries (objects with a ``filter``). Cartesian-state filters (linear
CV KF and converted-measurement filters) are gated together in world Cartesian coordinates:
radar detections through the Mo 1998 unbiased conversion (one per detection, independent of
the track), Cartesian detections as they are; other filters (EKF, camera) in their own
measurement space (association.mahalanobis_costs).
"""

from __future__ import annotations

import math

import numpy as np

from sensors.detection import Detection, Frame
from sensors.tracking import kalman, kernels
from sensors.tracking.association import mahalanobis_costs
from sensors.tracking.converted import (
    Conversion,
    ConvertedMeasurementFilter,
    world_conversion,
    world_mo1998,
    world_mo1998_sigmas,
)
from sensors.tracking.kernels import c64, gate_d2
from sensors.tracking.validation import check_finite, check_spd


def costs(cart: list, other: list, dets: list[Detection]
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """d^2 and measurement dimension for (cart + other) x dets, and each detection's Cartesian
    gate covariance R (n_dets, 3, 3) [m^2] (None without Cartesian-state tracks).

    Cartesian-state filters are gated together in world Cartesian
    coordinates: radar detections through the Mo 1998 conversion (one per
    detection, independent of the track), Cartesian detections as they
    are; the update then uses each filter's own conversion. Other
    filters (EKF, camera) gate in their own measurement space.
    """
    n_c, n_d = len(cart), len(dets)
    d2 = np.full((n_c, n_d), np.inf)
    dim = np.full((n_c, n_d), 3, dtype=int)
    R = None
    if n_c and n_d:
        z = np.zeros((n_d, 3))
        R = np.broadcast_to(np.eye(3), (n_d, 3, 3)).copy()
        sph = [j for j, d in enumerate(dets) if d.frame is Frame.SPHERICAL]
        wld = [j for j, d in enumerate(dets) if d.frame in (Frame.WORLD, Frame.WORLD_STATE)]
        if 0 < len(sph) <= 16:  # one compiled conversion each is cheaper than stacking a few
            for j in sph:
                z[j], R[j] = world_mo1998(dets[j])
        elif sph:
            z[sph], R[sph] = world_conversion(Conversion.MO_1998, [dets[j] for j in sph])
        for j in wld:
            z[j] = check_finite("TrackManager", "detection.value", dets[j].value)[:3]
            R[j] = check_spd("TrackManager", "detection.covariance", dets[j].covariance)[:3, :3]
        if n_c * n_d <= 64:  # a few pairs: one compiled d^2 each
            full = np.array([[gate_d2(z[j], R[j], e.filter.x, e.filter.P) for j in range(n_d)] for e in cart])
        else:
            X = np.array([e.filter.x[:3] for e in cart])
            P = np.array([e.filter.P[:3, :3] for e in cart])
            nu = z[None, :, :] - X[:, None, :]
            S = P[:, None] + R[None, :]
            full = np.einsum("tdi,tdij,tdj->td", nu, kalman.inv3(S), nu)
        is_radar = np.array([isinstance(e.filter, ConvertedMeasurementFilter) for e in cart])
        ok_sph = np.zeros(n_d, bool)
        ok_sph[sph] = True
        ok_wld = np.zeros(n_d, bool)
        ok_wld[wld] = True
        ok_pos = np.array([d.frame is Frame.WORLD for d in dets])
        compatible = np.where(is_radar[:, None], (ok_sph | ok_pos)[None, :], ok_wld[None, :])
        d2 = np.where(compatible, full, np.inf)
    if other:
        d2o, dimo = mahalanobis_costs([e.filter for e in other], dets)
        d2 = np.vstack([d2, d2o])
        dim = np.vstack([dim, dimo])
    return d2, dim, R

def radar_costs(cart: list, dets: list[Detection]) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``costs`` of a radar scan in one compiled call (kernels.radar_gate), or None where it does not apply.

    It applies when every track is a ConvertedMeasurementFilter and every detection SPHERICAL, with
    at most 16 detections and 64 pairs (where ``costs`` converts and gates one by one with the same
    kernels, so d^2, R and the sigmas are bit for bit those of ``costs`` and ``spherical_sigmas``),
    and every detection passes the compiled checks (else ``costs`` runs and its checks raise, naming
    the field). Returns (d^2 (n_tracks, n_dets), R (n_dets, 3, 3), sigmas (n_dets, 3))."""
    n_c, n_d = len(cart), len(dets)
    if not (n_c and n_d and n_d <= 16 and n_c * n_d <= 64):
        return None
    for d in dets:
        if d.frame is not Frame.SPHERICAL:
            return None
    for e in cart:
        if type(e.filter) is not ConvertedMeasurementFilter:
            return None
    try:
        val = np.array([d.value for d in dets], dtype=np.float64)
        cov = np.array([d.covariance for d in dets], dtype=np.float64)
    except ValueError:   # ragged: the one-by-one checks name it
        return None
    if val.shape != (n_d, 3) or cov.shape != (n_d, 3, 3):
        return None
    pos = np.array([d.sensor_position_m for d in dets], dtype=np.float64)
    rot = np.array([d.sensor_rotation for d in dets], dtype=np.float64)
    X = np.array([e.filter.x for e in cart])
    P = np.array([e.filter.P for e in cart])
    ok, _, R, sig, d2 = kernels.radar_gate(val, cov, pos, rot, X, P)
    if not ok:
        return None
    return d2, R, sig


def costs_one(cart: list, det: Detection
              ) -> tuple[list[float], tuple[float, float, float] | None, np.ndarray | None]:
    """d^2 of one detection against each Cartesian-state track (inf where a track cannot use it),
    gated in world Cartesian coordinates as in ``costs`` (kernels.gate_d2: 3x3 adjugate inverse),
    the validated sigmas of a SPHERICAL detection (else None) and its gate covariance R."""
    frame = det.frame
    sig = None
    if frame is Frame.SPHERICAL:
        z, R, sig = world_mo1998_sigmas(det)
    elif frame is Frame.WORLD or frame is Frame.WORLD_STATE:
        z = c64(check_finite("TrackManager", "detection.value", det.value)[:3])
        R = c64(check_spd("TrackManager", "detection.covariance", det.covariance)[:3, :3])
    else:
        return [math.inf] * len(cart), None, None
    radar_ok = frame is Frame.SPHERICAL or frame is Frame.WORLD
    linear_ok = frame is Frame.WORLD or frame is Frame.WORLD_STATE
    out = []
    for e in cart:
        f = e.filter
        if radar_ok if isinstance(f, ConvertedMeasurementFilter) else linear_ok:
            out.append(gate_d2(z, R, f.x, f.P))
        else:
            out.append(math.inf)
    return out, sig, R
