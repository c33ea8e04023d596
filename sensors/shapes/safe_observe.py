"""Step 2 of the safe fit (``safe_fit.fit_rays``): whether free space closes an axis across the line of
sight (misses on both sides, or one and the hits' curvature along it; see the ``safe_fit`` module docstring)."""

from __future__ import annotations

import math

import numpy as np

from sensors.shapes import rays_kernel
from sensors.shapes.rays import RaySet

__all__: list[str] = []  # the safe fit's internals (``safe_fit`` imports them by name)

_DEPTH_COS = math.cos(math.radians(45.0))  # an axis within 45 deg of the line of sight is its depth


def _closed_sides(sil5, rays: RaySet, center, yaw) -> np.ndarray:
    """(3, 2) bool: local axis j is closed by free space on its + side ([j, 0]) / - side ([j, 1]) (step 2).

    Each silhouette ray (``border_silhouette`` with sides: the bisector of a miss and its hit) is paired with
    the nearest hit of its own scan to its line; the offset from that hit to the ray, across the beam, points
    from the obstacle into the free space the miss crossed. It closes every local axis carrying at least half
    of that offset, on the offset's side: a miss beside a face closes the face's width, not its height, even
    where the face's estimated height ends at the miss's elevation (a band of hits cut by a scan plane)."""
    out = np.zeros((3, 2), bool)
    so, sd, _, side = sil5[:4]
    if len(so) == 0:
        return out
    h = rays.hit
    scans = np.unique(rays.scan_ids)
    hp, hs = rays.points, rays.scan_ids[h]
    c_, s_ = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c_, -s_, 0.0], [s_, c_, 0.0], [0.0, 0.0, 1.0]])
    for n_scan in np.unique(np.asarray(side) // 4):
        k = np.flatnonzero(np.asarray(side) // 4 == n_scan)
        pts = hp[hs == scans[int(n_scan)]]
        if not len(pts):
            continue
        so_k, sd_k = np.ascontiguousarray(so[k]), np.ascontiguousarray(sd[k])
        j = _nearest_hits(so_k, sd_k, np.ascontiguousarray(pts))
        v = pts[j] - so_k
        perp = v - np.einsum("sk,sk->s", v, sd_k)[:, None] * sd_k  # nearest hit minus its foot on the ray
        off = -perp @ rot  # hit -> ray, local axes
        mag = np.linalg.norm(off, axis=1, keepdims=True)
        big = np.abs(off) >= 0.5 * np.maximum(mag, 1e-12)
        out[:, 0] |= np.any(big & (off > 0), axis=0)
        out[:, 1] |= np.any(big & (off < 0), axis=0)
    return out


def _nearest_hits(so, sd, pts) -> np.ndarray:
    """Index of the hit nearest to each silhouette line (compiled, ``rays_kernel.nearest_to_lines``); a
    near tie is settled by the squared distances summed as ``np.einsum`` sums them, so the choice is the
    one of the (S, H, 3) numpy version it replaced, bit for bit."""
    if rays_kernel.FAST.state is None:
        rays_kernel.FAST.is_on()  # the compiled kernels' self-check, once per process (uavsim.fastpath)
    j, tie = rays_kernel.nearest_to_lines(so, sd, pts, 1e-9, 1e-15)
    if np.any(tie):
        t = np.flatnonzero(tie)
        v = pts[None, :, :] - so[t][:, None, :]
        perp = v - np.einsum("shk,sk->sh", v, sd[t])[:, :, None] * sd[t][:, None, :]
        j[t] = np.argmin(np.einsum("shk,shk->sh", perp, perp), axis=1)
    return j


def _curved_along(points, center, yaw, view, j, sigma_m: float) -> bool:
    """Whether the hits bend away from the sensor along local axis ``j``: the depth t (along ``view``) fitted
    as a + b u + g u^2 + e w + f w^2 (u: the coordinate along j, w: across both) has |g| beyond 3 standard
    errors and a sag |g| (span / 2)^2 beyond 2 sigma [m] (a flat face, whatever its tilt, has neither)."""
    c_, s_ = math.cos(yaw), math.sin(yaw)
    ax = np.array([[c_, -s_, 0.0], [s_, c_, 0.0], [0.0, 0.0, 1.0]])[:, j]
    vw = np.asarray(view, float) / (np.linalg.norm(view) + 1e-12)
    u_dir = ax - (ax @ vw) * vw
    if np.linalg.norm(u_dir) < 1e-6 or len(points) < 8:
        return False
    u_dir /= np.linalg.norm(u_dir)
    w_dir = np.cross(vw, u_dir)
    p = np.asarray(points) - np.asarray(center)
    t, u, w = p @ vw, p @ u_dir, p @ w_dir
    u0 = u - u.mean()
    w0 = w - w.mean()
    A = np.column_stack([np.ones_like(u0), u0, u0 * u0, w0, w0 * w0])
    coef, *_ = np.linalg.lstsq(A, t, rcond=None)
    res = t - A @ coef
    dof = max(len(t) - 5, 1)
    s2 = max(float(res @ res) / dof, sigma_m * sigma_m)
    try:
        se = math.sqrt(s2 * float(np.linalg.inv(A.T @ A)[2, 2]))
    except np.linalg.LinAlgError:
        return False
    half = 0.5 * float(np.ptp(u0))
    return abs(coef[2]) > 3.0 * se and abs(coef[2]) * half * half > 2.0 * sigma_m


def _across(view, yaw: float, j: int) -> bool:
    """Whether local axis j lies more than 45 deg off the line of sight (``view``: shape to sensor)."""
    ax = np.array([math.cos(yaw), math.sin(yaw), 0.0]) if j == 0 else (
        np.array([-math.sin(yaw), math.cos(yaw), 0.0]) if j == 1 else np.array([0.0, 0.0, 1.0]))
    return abs(float(ax @ view)) < _DEPTH_COS * float(np.linalg.norm(view))
