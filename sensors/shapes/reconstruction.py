"""The thesis's lidar obstacle reconstruction (section 4.2.1, after Fayad & Cherfaoui): the baseline.

Per scan and per cluster:

1. **Symmetric completion.** The cluster is taken as the visible half of a
   symmetric obstacle; the centre of symmetry is the midpoint of the segment
   joining the first and last point of the cluster in scan (azimuth) order.
   The 3-D version reflects the points horizontally through that midpoint
   (x, y) -> 2 m - (x, y) and keeps z: a 3-D lidar sees the whole height, so
   the vertical extent is measured directly (the thesis's single-layer
   scanner has no vertical axis; it predicts the height from a class).
2. **Smallest enclosing parallelepiped**, horizontally aligned (the thesis's
   choice): the minimum-area rectangle of the completed horizontal points
   (rotating calipers over the convex hull edges) times the z range. Its
   centre is the **geometric centre** (not the centroid of the returns, which
   the thesis rejects because returns are not uniformly spread).
3. **Dimension time filter** (eqs 4.12-4.14, ``sensors.tracking.dimension_filter``)
   on length, width and height across scans. When only one face is seen (the
   completed cloud is thin across the line of sight) the thesis does not
   estimate the length that scan; here that dimension is then not updated,
   and if it has never been observed its measured (thin) value is used, so
   the baseline's face-on shape is as thin as its data.

The output is a Superellipsoid with p = q = r = ``BOX_EXPONENT`` (20: volume
0.3 % below the box), so that the baseline is scored and consumed exactly
like the fitter's output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from sensors.tracking.dimension_filter import DimensionFilter, dimension_gain
from uavsim.world.superellipsoid import Superellipsoid

__all__ = ["BOX_EXPONENT", "BoxEstimate", "min_area_rectangle", "symmetric_completion",
           "reconstruct_box", "LidarReconstructor"]

BOX_EXPONENT = 20.0
_MIN_HALF_SIZE_M = 0.01


def _check_cloud(name: str, points) -> np.ndarray:
    pts = np.asarray(points, float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise ValueError(f"{name} has shape {pts.shape}: must be a non-empty (N, 3) point cloud in m")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{name} holds non-finite values: points must be finite (m)")
    return pts


@dataclass(frozen=True)
class BoxEstimate:
    """A horizontally aligned box: centre [m], yaw of its length axis about +z [rad], half sizes [m]."""

    center_m: np.ndarray
    yaw_rad: float
    half_sizes_m: np.ndarray  # (half length along yaw axis, half width, half height)

    def as_superellipsoid(self, exponent: float = BOX_EXPONENT) -> Superellipsoid:
        h = np.maximum(self.half_sizes_m, _MIN_HALF_SIZE_M)
        return Superellipsoid(h[0], h[1], h[2], exponent, exponent, exponent,
                              center_m=tuple(self.center_m), yaw_rad=self.yaw_rad)


def fit_circle(xy: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Least-squares circle of points (N, 2) [m], the algebraic (Kasa) fit x^2 + y^2 = 2 cx x + 2 cy y + k:
    (centre (2,), radius) or None (fewer than 3 points, collinear, or no real circle)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(xy) < 3:
        return None
    A = np.column_stack([2.0 * xy, np.ones(len(xy))])
    sol, _, rank, _ = np.linalg.lstsq(A, np.sum(xy * xy, axis=1), rcond=None)
    if rank < 3:   # collinear (or coincident) points: no circle, not lstsq's minimum-norm answer
        return None
    c = sol[:2]
    r2 = sol[2] + float(c @ c)
    if not (np.all(np.isfinite(c)) and r2 > 0):
        return None
    return c, math.sqrt(r2)


def min_area_rectangle(xy: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    """Minimum-area enclosing rectangle of 2-D points -> (centre (2,), yaw, half_length, half_width).

    Rotating calipers: the optimum has a side along a convex hull edge, so
    every hull edge direction is tried. ``yaw`` in [-pi/2, pi/2) is the
    direction of the first side; half_length is along it.
    """
    xy = np.asarray(xy, float)
    try:
        hull = xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):
        hull = xy  # collinear or too few points: use them all
    if len(hull) < 2:
        return hull.mean(axis=0), 0.0, 0.0, 0.0
    edges = np.roll(hull, -1, axis=0) - hull
    angles = np.unique(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), math.pi / 2))
    best = None
    for ang in angles:
        c, s = math.cos(ang), math.sin(ang)
        rot = np.array([[c, -s], [s, c]])
        loc = hull @ rot  # coordinates along (cos, sin) and its normal
        lo, hi = loc.min(axis=0), loc.max(axis=0)
        area = float(np.prod(hi - lo))
        if best is None or area < best[0] - 1e-12:
            mid = rot @ (0.5 * (lo + hi))
            best = (area, mid, float(ang), 0.5 * (hi - lo))
    _, mid, ang, half = best
    return mid, ang, float(half[0]), float(half[1])


def symmetric_completion(points: np.ndarray, sensor_origin_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reflect the cluster horizontally through the midpoint of its first and last point in azimuth.

    Returns (completed points (2N, 3), centre of symmetry (2,)). Azimuth is
    measured about +z at the sensor; the cluster is assumed not to straddle
    the sensor's azimuth wrap (it is unwrapped about its mean direction).
    """
    rel = points[:, :2] - np.asarray(sensor_origin_m, float)[:2]
    az = np.arctan2(rel[:, 1], rel[:, 0])
    mean_az = math.atan2(np.mean(np.sin(az)), np.mean(np.cos(az)))
    daz = np.angle(np.exp(1j * (az - mean_az)))
    first, last = points[np.argmin(daz), :2], points[np.argmax(daz), :2]
    m = 0.5 * (first + last)
    mirrored = points.copy()
    mirrored[:, :2] = 2.0 * m - points[:, :2]
    return np.vstack([points, mirrored]), m


def reconstruct_box(points, sensor_origin_m) -> BoxEstimate:
    """One scan's reconstruction: symmetric completion and the smallest horizontal box."""
    pts = _check_cloud("reconstruct_box.points", points)
    origin = np.asarray(sensor_origin_m, float).reshape(3)
    completed, _ = symmetric_completion(pts, origin)
    mid, yaw, hl, hw = min_area_rectangle(completed[:, :2])
    z0, z1 = completed[:, 2].min(), completed[:, 2].max()
    center = np.array([mid[0], mid[1], 0.5 * (z0 + z1)])
    return BoxEstimate(center, yaw, np.array([hl, hw, 0.5 * (z1 - z0)]))


class LidarReconstructor:
    """The baseline over scans: per-scan reconstruction plus the dimension filter (eqs 4.12-4.14).

    Args:
        gain: filter gain G (default eq. 4.14 with acc = 0.99, n = 20, the thesis's example).
        one_face_ratio: a scan whose box is thinner across the line of sight
            than this fraction of its width is "one face seen"; its depth is
            not fed to the filter (thesis: length not estimated from one side).
    """

    def __init__(self, gain: float | None = None, one_face_ratio: float = 0.15) -> None:
        self.gain = dimension_gain(0.99, 20) if gain is None else float(gain)
        if not (0.0 < one_face_ratio < 1.0):
            raise ValueError(f"LidarReconstructor.one_face_ratio = {one_face_ratio!r}: must be in (0, 1)")
        self.one_face_ratio = float(one_face_ratio)
        self._filters = [DimensionFilter(self.gain) for _ in range(3)]
        self._yaw: float | None = None
        self.last_box: BoxEstimate | None = None

    def update(self, points, sensor_origin_m) -> Superellipsoid:
        """Fold in one scan's cluster (N, 3) seen from ``sensor_origin_m``; returns the filtered shape."""
        box = reconstruct_box(points, sensor_origin_m)
        yaw, half = box.yaw_rad, box.half_sizes_m.copy()
        if self._yaw is not None:
            # rectangle sides are defined modulo 90 deg: keep the axis closest to the previous yaw
            k = round((self._yaw - yaw) / (math.pi / 2))
            yaw += k * math.pi / 2
            if k % 2:
                half[[0, 1]] = half[[1, 0]]
        self._yaw = yaw
        origin = np.asarray(sensor_origin_m, float).reshape(3)
        los = box.center_m[:2] - origin[:2]
        los /= max(np.linalg.norm(los), 1e-9)
        axis_l = np.array([math.cos(yaw), math.sin(yaw)])
        depth_axis = 0 if abs(axis_l @ los) >= math.sqrt(0.5) else 1
        one_face = half[depth_axis] < self.one_face_ratio * half[1 - depth_axis]
        out = np.empty(3)
        for i in range(3):
            f = self._filters[i]
            if one_face and i == depth_axis and f.value is not None:
                out[i] = f.value[0]
            else:
                out[i] = f.update([half[i]])[0]
        self.last_box = BoxEstimate(box.center_m, yaw, out)
        return self.last_box.as_superellipsoid()
