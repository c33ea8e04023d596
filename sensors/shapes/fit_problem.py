"""The least-squares problem of one superellipsoid fit (thesis eq. 4.40): distances of the returns to the
surface (normal or along the beam), the silhouette and free-space terms, priors, cold starts, and one
bounded solve (the compiled trf port)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial import ConvexHull, QhullError, cKDTree

from sensors.shapes.fit_config import FitConfig
from sensors.shapes.fit_kernel import jacobian_exact, residuals_one
from sensors.shapes.fit_solver import solve_trf
from sensors.shapes.reconstruction import reconstruct_box
from uavsim.world.superellipsoid import Superellipsoid


def signed_distance_local(x: np.ndarray, sizes: np.ndarray, exps: np.ndarray, refine: int = 0) -> np.ndarray:
    """Approximate signed distance [m] of obstacle-frame points (..., 3) to the surface (fast).

    d = n . (x - x/s) = (1 - 1/s) (g . x) / |g|, with g the gradient of Gamma
    at x/s and g . x = s sum_i 2 e_i |v_i|^(2 e_i), v = x / (s a). The radial
    scale s is not solved exactly (``radial_scale_local`` does that) but
    taken as s = Gamma^(1 / (2 e_w)) with the Gamma-weighted exponent
    e_w = sum_i e_i |u_i|^(2 e_i) / Gamma: exact when the exponents are equal
    or one term dominates, and first-order exact at the surface
    (log s = (Gamma - 1) / (2 sum_i e_i |u_i|^(2 e_i)) + O((Gamma - 1)^2)), which
    is where hits lie. Negative inside.
    """
    d, n = _plane_distance(x, sizes, exps)
    for _ in range(refine):
        # foot point on the tangent plane, projected radially again: a closer surface point
        foot = x - d[..., None] * n
        d2, n2 = _plane_distance(foot, sizes, exps)
        # x - surface point = (x - foot) + (foot - its projection); distance along the new normal
        d = np.sum((x - foot) * n2, axis=-1) + d2
    return d


def beam_distance_local(x: np.ndarray, beams: np.ndarray, sizes: np.ndarray, exps: np.ndarray,
                        min_cos: float = 0.2, refine: int = 0, steps: int = 1, reach_m: float = 0.0,
                        later_min_cos: float = 0.05) -> np.ndarray:
    """First-order distance [m] from obstacle-frame points x (..., 3) to the surface *along* their beams.

    With d the signed distance (``signed_distance_local``) and n the unit
    normal at the radial projection, a step tau along the unit beam b crosses
    the surface where d + tau (b . n) = 0, so the range error of a return is,
    to first order, d / |b . n| (positive: the return lies outside the
    surface, the predicted range is longer). |b . n| is floored at
    ``min_cos`` (grazing beams: the first-order step is not trusted beyond
    1 / min_cos times the normal distance).

    Why along the beam: the range noise is along the beam, so this residual
    is the measured minus the predicted range to first order (its std is
    sigma whatever the incidence) and its mean at the true shape is zero to
    first order. The plain normal distance of a return is
    eta (b . n) + eta^2 (1 - (b . n)^2) kappa / 2 + ... (eta the range error,
    kappa the curvature): at grazing incidence the second-order term is
    always positive, and a least-squares fit trades it against the poorly
    observed radius / centre-depth pair of a short arc. Measured on a 2-D
    arc (R = 2.5 m, 60 m, 2000 seeds, sigma 0.2 m along the beam): radius
    bias -0.030 m with the normal distance, +0.006 m with this residual,
    -0.008 m with the exact ray-intersection residual
    (tests/test_fitting.py measures the 3-D fitter).
    """
    d, n = _plane_distance(x, sizes, exps)
    if refine:
        d = signed_distance_local(x, sizes, exps, refine)
    tau = d / np.maximum(np.abs(_sum3(beams * n)), min_cos)
    if steps > 1:
        lim = np.abs(tau) + reach_m
        for _ in range(steps - 1):
            d1, n1 = _plane_distance(x + tau[..., None] * beams, sizes, exps)
            tau = np.clip(tau + d1 / np.maximum(np.abs(_sum3(beams * n1)), later_min_cos), -lim, lim)
    return tau


def _plane_distance(x, sizes, exps):
    """(n . (x - x/s), n) with n the unit normal at the radial projection x/s (signs restored)."""
    au = np.abs(x / sizes)
    e2 = 2.0 * exps
    lu = np.log(np.maximum(au, 1e-300))
    pw = np.exp(e2 * lu)  # |u_i|^(2 e_i)
    gam = _sum3(pw)[..., None]
    ew2 = _sum3(e2 * pw)[..., None] / gam  # 2 e_w
    ls = np.log(gam) / ew2  # log s
    # |v_i|^(2 e_i - 1) with v = u / s, so |g_i| = (2 e_i / a_i) |v_i|^(2 e_i - 1) and
    # g . x = s sum_i 2 e_i |v_i|^(2 e_i) = sum_i 2 e_i |v_i|^(2 e_i - 1) |u_i|
    q = np.exp((e2 - 1.0) * (lu - ls))
    grad = (e2 / sizes) * q
    gn = np.sqrt(_sum3(grad * grad))
    gx = _sum3(e2 * q * au)
    n = np.sign(x) * grad / gn[..., None]
    return (1.0 - np.exp(-ls[..., 0])) * gx / gn, n


def _sum3(v: np.ndarray) -> np.ndarray:
    """Sum over a last axis of length 3 (faster than np.sum for small axes)."""
    return v[..., 0] + v[..., 1] + v[..., 2]


# fixed unit directions for the support function (Fibonacci sphere)
def _fibonacci_sphere(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    rr = np.sqrt(1.0 - z * z)
    return np.column_stack([rr * np.cos(phi), rr * np.sin(phi), z])


_SPHERE = _fibonacci_sphere(400)


_SPHERE_SIGN = np.sign(_SPHERE)
with np.errstate(divide="ignore"):
    _SPHERE_LOG = np.log(np.abs(_SPHERE))  # for the compiled support function: |n|^(1/e) = exp(log|n| / e)


def _check_inputs(points, origins) -> tuple[np.ndarray, np.ndarray]:
    pts = np.asarray(points, float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise ValueError(f"fit_superellipsoid.points has shape {pts.shape}: must be a non-empty (N, 3) cloud (m)")
    org = np.asarray(origins, float)
    if org.shape == (3,):
        org = np.broadcast_to(org, pts.shape).copy()
    if org.shape != pts.shape:
        raise ValueError(f"fit_superellipsoid.origins has shape {org.shape}: must be (3,) or match points {pts.shape}")
    if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(org))):
        raise ValueError("fit_superellipsoid.points/origins: must be finite (m)")
    if len(pts) < 5:
        raise ValueError(f"fit_superellipsoid.points has {len(pts)} returns: need at least 5 to fit 9 parameters with priors")
    rng_ = np.linalg.norm(pts - org, axis=1)
    if np.any(rng_ <= 0):
        raise ValueError("fit_superellipsoid.points: a return coincides with its origin (zero range)")
    return pts, org


def _silhouette_rays(pts, org, inv, cfg: FitConfig, offset_spacings: float | None = None):
    """Virtual miss rays just outside each scan's silhouette -> (origins (K,3), dirs (K,3), sigma (K,)).

    ``inv`` (N,) labels the scan of each return (its beam pattern).
    """
    out_o, out_d, out_s = [], [], []
    groups, counts = np.unique(inv, return_counts=True)
    for g in groups[counts >= 6]:  # (a closed-loop cloud has one origin per return: no scan qualifies)
        idx = np.flatnonzero(inv == g)
        o = org[idx[0]]
        d = pts[idx] - o
        rng_ = np.linalg.norm(d, axis=1)
        d /= rng_[:, None]
        m = d.mean(axis=0)
        m /= np.linalg.norm(m)
        e1 = np.cross([0.0, 0.0, 1.0], m)
        if np.linalg.norm(e1) < 1e-6:
            e1 = np.cross([1.0, 0.0, 0.0], m)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(m, e1)
        dm = d @ m
        q = np.column_stack([d @ e1, d @ e2]) / dm[:, None]
        dist, _ = cKDTree(q).query(q, k=2)
        spacing = float(np.median(dist[:, 1]))
        if spacing <= 0:
            continue
        try:
            hull = ConvexHull(q)
        except (QhullError, ValueError):
            continue
        poly = q[hull.vertices]  # counter-clockwise
        off = (cfg.silhouette_offset_spacings if offset_spacings is None else offset_spacings) * spacing
        samples = []
        for i in range(len(poly)):
            p0, p1 = poly[i], poly[(i + 1) % len(poly)]
            edge = p1 - p0
            length = np.linalg.norm(edge)
            if length <= 0:
                continue
            normal = np.array([edge[1], -edge[0]]) / length  # outward for a CCW polygon
            k = max(1, int(round(length / spacing)))
            f = (np.arange(k) + 0.5) / k
            samples.append(p0 + f[:, None] * edge + off * normal)
        qv = np.vstack(samples)
        if len(qv) > cfg.silhouette_max_rays:
            qv = qv[np.linspace(0, len(qv) - 1, cfg.silhouette_max_rays).round().astype(int)]
        dv = m + qv[:, :1] * e1 + qv[:, 1:] * e2
        dv /= np.linalg.norm(dv, axis=1, keepdims=True)
        r_med = float(np.median(rng_))
        sig = max(cfg.range_sigma_m, spacing * r_med / math.sqrt(12.0))
        out_o.append(np.broadcast_to(o, dv.shape))
        out_d.append(dv)
        out_s.append(np.full(len(dv), sig))
    if not out_o:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    return np.vstack(out_o), np.vstack(out_d), np.concatenate(out_s)


def _exps_of(ths: np.ndarray) -> np.ndarray:
    """Exponents (p, q, r) (K, 3) of parameter vectors (K, 9: q = p) or (K, 10: q the last)."""
    return np.stack([ths[:, 7], ths[:, 9] if ths.shape[1] > 9 else ths[:, 7], ths[:, 8]], axis=1)


class _Problem:
    """Precomputed data and the vectorised residual vector of one fit."""

    def __init__(self, pts: np.ndarray, org: np.ndarray, cfg: FitConfig, sil_rays, safe_sil_rays=None,
                 misses=None) -> None:
        self.cfg = cfg
        self.pts = pts
        sig = cfg.range_sigma_m
        self.sig = sig
        ray = pts - org
        rng_ = np.linalg.norm(ray, axis=1)
        dirs = ray / rng_[:, None]
        fo, fd, ft = [], [], []
        for off in cfg.free_space_offsets_m:
            back = cfg.free_space_margin_sigmas * sig + off
            keep = rng_ > back
            fo.append(org[keep])
            fd.append(dirs[keep])
            ft.append(rng_[keep] - back)
        if misses is not None:  # rays with no return: free over their whole length
            fo.append(misses[0])
            fd.append(misses[1])
            ft.append(misses[2])
        self.fs_org, self.fs_dir, self.fs_tmax = np.vstack(fo), np.vstack(fd), np.concatenate(ft)
        self.dirs = dirs
        # silhouette virtual rays (sampled per evaluation around their closest approach)
        so, sd, ss = sil_rays
        self.sil_o, self.sil_d, self.sil_sigma = so, sd, ss
        self.n_sil = len(so)
        self._safe_sil = safe_sil_rays
        # depth prior: horizontal mean view direction and the cloud's width across it
        vh = np.array([dirs[:, 0].mean(), dirs[:, 1].mean(), 0.0])
        nv = np.linalg.norm(vh)
        self.view = vh / nv if nv > 1e-6 else np.array([1.0, 0.0, 0.0])
        across = np.array([-self.view[1], self.view[0], 0.0])
        width = float(np.ptp(pts @ across))
        sil_pad = 2.0 * float(np.median(ss)) * math.sqrt(12.0) * cfg.silhouette_offset_spacings if len(ss) else 0.0
        self.width = max(width + sil_pad, 2.0 * cfg.size_bounds_m[0])
        self.depth_ratio, self.depth_weight = cfg.depth_to_width, cfg.depth_prior_weight
        self.tie_weight = 0.0
        self.front_start = misses is not None  # the rays-as-cast path: start box placed on the near returns
        self.hit_mode = cfg.hit_residual  # "normal" or "beam" (see FitConfig.hit_residual)
        self.n_hit, self.n_fs = len(pts), len(self.fs_tmax)
        self.n_res = self.n_hit + self.n_fs + self.n_sil + 2 + (3 if cfg.size_prior_log_sigma > 0 else 0)
        self.n_prior = self.n_res - (self.n_hit + self.n_fs + self.n_sil)  # tie, depth and size rows

    def use_safe_mode(self) -> None:
        """Switch to the safe shape: depth prior at ``safe_depth_to_width``, silhouette at its bound."""
        cfg = self.cfg
        self.depth_ratio, self.depth_weight = cfg.safe_depth_to_width, cfg.safe_depth_weight
        if self._safe_sil is not None and len(self._safe_sil) == 3 and self.n_sil:
            pts, org, inv = self._safe_sil
            self._safe_sil = _silhouette_rays(pts, org, inv, cfg, cfg.safe_silhouette_offset_spacings)
        if self._safe_sil is not None and len(self._safe_sil[0]) == self.n_sil:
            self.sil_o, self.sil_d, self.sil_sigma = self._safe_sil

    def shape_of(self, th: np.ndarray) -> Superellipsoid:
        a, b, c = np.exp(th[3:6])
        return Superellipsoid(a, b, c, th[7], th[9] if len(th) > 9 else th[7], th[8], center_m=tuple(th[:3]),
                              yaw_rad=float(th[6]))

    def residuals_batch(self, ths: np.ndarray) -> np.ndarray:
        """Residual vectors for K parameter vectors at once: (K, P) -> (K, n_residuals), P = 9 or 10."""
        cfg = self.cfg
        K = len(ths)
        sizes = np.exp(ths[:, 3:6])[:, None, :]
        exps = _exps_of(ths)[:, None, :]
        cy, sy = np.cos(ths[:, 6]), np.sin(ths[:, 6])
        def rot(v):
            out = np.empty(np.broadcast_shapes(v.shape, (K, 1, 3)))
            out[..., 0] = v[..., 0] * cy[:, None] + v[..., 1] * sy[:, None]
            out[..., 1] = -v[..., 0] * sy[:, None] + v[..., 1] * cy[:, None]
            out[..., 2] = v[..., 2]
            return out

        loc = rot(self.pts[None] - ths[:, None, :3])
        if self.hit_mode == "normal":
            d = signed_distance_local(loc, sizes, exps, cfg.distance_refinements)
        else:
            d = beam_distance_local(loc, rot(self.dirs[None]), sizes, exps, cfg.beam_min_cos,
                                    cfg.distance_refinements, cfg.beam_steps, cfg.beam_reach_sigmas * self.sig)
        # free space: the deepest point of each ray's free part [0, t_max] (closest approach in the
        # size-normalised frame, clipped), or the fixed point t_max itself
        fo = rot(self.fs_org[None] - ths[:, None, :3])
        fd = rot(self.fs_dir[None])
        if cfg.free_space_closest_approach:
            u0, du = fo / sizes, fd / sizes
            t = np.clip(-_sum3(u0 * du) / _sum3(du * du), 0.0, self.fs_tmax[None])
        else:
            t = np.broadcast_to(self.fs_tmax[None], fo.shape[:2])
        dfs = signed_distance_local(fo + t[..., None] * fd, sizes, exps)
        parts = [d / self.sig, cfg.free_space_weight * np.minimum(dfs, 0.0) / self.sig]
        if self.n_sil:
            parts.append(cfg.silhouette_weight * self._silhouette(ths, sizes, exps, cy, sy) / self.sil_sigma)
        # circular-section class: a = b (a stiff tie; weight 0 in the free class)
        parts.append((self.tie_weight * (ths[:, 3] - ths[:, 4]))[:, None])
        depth = self.depth_batch(ths)
        parts.append((self.depth_weight / 0.5 * np.log(depth / (self.depth_ratio * self.width)))[:, None])
        if cfg.size_prior_log_sigma > 0:
            parts.append((ths[:, 3:6] - math.log(cfg.size_prior_m)) / cfg.size_prior_log_sigma)
        return np.concatenate(parts, axis=1)

    def _silhouette(self, ths, sizes, exps, cy, sy) -> np.ndarray:
        """Min over each virtual ray of the signed distance (K, n_sil), hinged at 0 if configured.

        Three samples per ray around t*, the closest approach to the centre in
        the size-normalised frame (the exact minimiser of Gamma along a line
        for an ellipsoid), 0.35 normalised units apart, refined by a parabola.
        """
        def rot(v):
            out = np.empty(v.shape)
            out[..., 0] = v[..., 0] * cy[:, None] + v[..., 1] * sy[:, None]
            out[..., 1] = -v[..., 0] * sy[:, None] + v[..., 1] * cy[:, None]
            out[..., 2] = v[..., 2]
            return out

        ol = rot(self.sil_o[None] - ths[:, None, :3])  # (K, n, 3)
        dl = rot(np.broadcast_to(self.sil_d[None], ol.shape))
        u0, du = ol / sizes, dl / sizes
        dd = _sum3(du * du)
        tstar = -_sum3(u0 * du) / dd
        h = 0.35 / np.sqrt(dd)
        offs = np.array([-1.0, 0.0, 1.0])
        t = tstar[..., None] + h[..., None] * offs  # (K, n, 3)
        pts = ol[:, :, None, :] + t[..., None] * dl[:, :, None, :]  # (K, n, 3, 3)
        K, n = ol.shape[:2]
        dist = signed_distance_local(pts.reshape(K, 3 * n, 3), sizes, exps).reshape(K, n, 3)
        y0, y1, y2 = dist[..., 0], dist[..., 1], dist[..., 2]
        curv = y0 - 2 * y1 + y2
        with np.errstate(divide="ignore", invalid="ignore"):
            ref = np.where(curv > 1e-12, y1 - (y2 - y0) ** 2 / (8 * curv), y1)
        ref = np.clip(ref, np.minimum(np.minimum(y0, y1), y2) - 0.5 * np.abs(y2 - y0),
                      np.minimum(np.minimum(y0, y1), y2))
        return np.minimum(ref, 0.0) if self.cfg.silhouette_hinge else ref

    def depth_batch(self, ths: np.ndarray) -> np.ndarray:
        """Extent [m] of each shape along the mean horizontal view direction (support function x 2)."""
        sizes = np.exp(ths[:, 3:6])[:, None, :]
        exps = _exps_of(ths)[:, None, :]
        cy, sy = np.cos(ths[:, 6]), np.sin(ths[:, 6])
        surf = np.sign(_SPHERE) * np.abs(_SPHERE)[None] ** (1.0 / exps) * sizes  # (K, S, 3)
        w = np.stack([self.view[0] * cy + self.view[1] * sy,
                      -self.view[0] * sy + self.view[1] * cy,
                      np.full(len(ths), self.view[2])], axis=1)
        return 2.0 * np.max(np.einsum("ksd,kd->ks", surf, w), axis=1)

    def depth_std(self, th: np.ndarray, jac: np.ndarray, circular: bool = False) -> float:
        """Data-only Gauss-Newton standard deviation [m] of the depth at ``th``, exponents held fixed.

        The prior rows (depth, size) are removed; holding p, q, r asks "given the shape class
        the data show (flat or round faces), is the depth determined?": a
        flat face leaves it free, a round one fixes it through its curvature.
        For a circular section the yaw is meaningless and is left out too.
        """
        cols = [0, 1, 2, 3, 4, 5] if circular else [0, 1, 2, 3, 4, 5, 6]
        n_prior = 1 + (3 if self.cfg.size_prior_log_sigma > 0 else 0)  # depth prior, size prior rows
        jd = jac[:-n_prior][:, cols]
        info = jd.T @ jd
        info += 1e-9 * (np.trace(info) / len(cols) + 1e-12) * np.eye(len(cols))
        h = 1e-6 * np.maximum(1.0, np.abs(th))
        dd = self.depth_batch(np.vstack([th, th + np.diag(h)]))
        g = ((dd[1:] - dd[0]) / h)[cols]
        return float(math.sqrt(max(g @ np.linalg.solve(info, g), 0.0)))

    def _kernel_args(self) -> tuple:
        """The current settings as the arguments of the compiled residual (``fit_kernel``)."""
        cfg = self.cfg
        c = np.ascontiguousarray
        return (self.pts, self.dirs, self.hit_mode == "beam", float(cfg.beam_min_cos), int(cfg.beam_steps),
                float(cfg.beam_reach_sigmas * self.sig), self.fs_org, self.fs_dir, self.fs_tmax,
                bool(cfg.free_space_closest_approach), float(cfg.free_space_weight), c(self.sil_o, dtype=float),
                c(self.sil_d, dtype=float), c(self.sil_sigma, dtype=float), float(cfg.silhouette_weight),
                bool(cfg.silhouette_hinge), float(self.tie_weight), self.view, _SPHERE_LOG, _SPHERE_SIGN,
                float(self.depth_weight), float(self.depth_ratio * self.width), math.log(cfg.size_prior_m),
                float(cfg.size_prior_log_sigma), float(self.sig))

    def residuals(self, th: np.ndarray) -> np.ndarray:
        if self.cfg.distance_refinements:  # the foot-point refinement exists in the numpy reference only
            r = self.residuals_batch(th[None, :])[0]
        else:
            args = self._kernel_args()
            r = np.empty(self.n_res)
            residuals_one(np.asarray(th, dtype=float), *args, r)
        self._last = (th.copy(), self.hit_mode, self.depth_ratio, self.tie_weight, self.sil_o, r)
        return r

    def jacobian(self, th: np.ndarray) -> np.ndarray:
        """Exact Jacobian (``fit_kernel.jacobian_exact``, forward-mode derivatives of the compiled residuals).

        The residual at ``th`` itself is reused when ``residuals`` was just
        called there with the same settings (least_squares always does). With
        ``distance_refinements`` (numpy reference only): forward differences,
        all 9 perturbations in one vectorised evaluation.
        """
        last = getattr(self, "_last", None)
        if not self.cfg.distance_refinements:
            fresh = not (last is not None and np.array_equal(last[0], th) and last[1] == self.hit_mode
                         and last[2] == self.depth_ratio and last[3] == self.tie_weight and last[4] is self.sil_o)
            r0 = self.residuals(th) if fresh else last[5]
            jac = np.empty((len(r0), len(th)))
            jacobian_exact(np.asarray(th, dtype=float), *self._kernel_args(), r0, jac)
            return jac
        h = 1e-6 * np.maximum(1.0, np.abs(th))
        if (last is not None and np.array_equal(last[0], th) and last[1] == self.hit_mode
                and last[2] == self.depth_ratio and last[3] == self.tie_weight and last[4] is self.sil_o):
            r0 = last[5]
            r = self.residuals_batch(th + np.diag(h))
        else:
            rr = self.residuals_batch(np.vstack([th, th + np.diag(h)]))
            r0, r = rr[0], rr[1:]
        return ((r - r0) / h[:, None]).T


@dataclass(frozen=True)
class _Solution:
    """What the fitter uses of a least-squares solution (as ``scipy.optimize.OptimizeResult``)."""

    x: np.ndarray
    cost: float
    jac: np.ndarray
    nfev: int


def _solve(prob: _Problem, th0: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> _Solution:
    """Bounded least squares of ``prob``'s residuals from ``th0``: trf, x_scale "jac", ftol = xtol = tolerance.

    Compiled (``fit_solver.solve_trf``, a port of SciPy's trf); with ``distance_refinements`` (numpy
    reference residuals only) ``scipy.optimize.least_squares`` itself.
    """
    cfg = prob.cfg
    if cfg.distance_refinements:
        sol = least_squares(prob.residuals, th0, jac=prob.jacobian, bounds=(lb, ub), method="trf", x_scale="jac",
                            max_nfev=cfg.max_nfev, xtol=cfg.tolerance, ftol=cfg.tolerance)
        return _Solution(sol.x, float(sol.cost), sol.jac, int(sol.nfev))
    x0 = np.asarray(th0, dtype=float)
    if not np.all((x0 >= lb) & (x0 <= ub)):
        raise ValueError("fit_superellipsoid: the start lies outside the parameter bounds")
    x, cost, _, jac, nfev, status = solve_trf(x0, np.asarray(lb, float), np.asarray(ub, float), float(cfg.tolerance),
                                              float(cfg.tolerance), 1e-8, int(cfg.max_nfev), prob._kernel_args())
    if status == -3:
        raise ValueError("fit_superellipsoid: the residuals are not finite at the start")
    return _Solution(x, float(cost), jac, int(nfev))


def _cold_starts(prob: _Problem, pts: np.ndarray, org: np.ndarray, cfg: FitConfig) -> list[np.ndarray]:
    box = reconstruct_box(pts, org.mean(axis=0))
    half = np.maximum(box.half_sizes_m, 2 * cfg.size_bounds_m[0])
    yaw = box.yaw_rad
    axis_l = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    depth_axis = 0 if abs(axis_l @ prob.view) >= math.sqrt(0.5) else 1
    other = 1 - depth_axis
    center = box.center_m.copy()
    if half[depth_axis] < half[other]:
        grow = half[other] - half[depth_axis]
        half[depth_axis] = half[other]
        center = center + prob.view * grow
    if prob.front_start:
        # the near side of the start box on the nearest returns along the view (the symmetric completion
        # can put it metres in front of a face when a top or bottom face is seen too)
        c_, s_ = math.cos(yaw), math.sin(yaw)
        support = abs(prob.view[0] * c_ + prob.view[1] * s_) * half[0] + abs(-prob.view[0] * s_ + prob.view[1] * c_) * half[1]
        near = float(np.percentile(pts @ prob.view, 2.0))
        center = center + prob.view * (near + support - float(center @ prob.view))
    lo, hi = cfg.exponent_bounds
    starts = []
    for eh, ev in ((4.0, 4.0), (1.0, 6.0)):  # free section, then the round one (p = q = 1)
        th = np.concatenate([center, np.log(half), [yaw], [np.clip(eh, lo, hi), np.clip(ev, lo, hi)]])
        starts.append(np.append(th, th[7]) if cfg.independent_q else th)
    return starts


def _theta_of(shape: Superellipsoid, cfg: FitConfig) -> np.ndarray:
    lo, hi = cfg.exponent_bounds
    ev = float(np.clip(shape.r, lo, hi))
    if cfg.independent_q:
        return np.concatenate([shape.center_m, np.log(shape.sizes_m), [shape.yaw_rad],
                               np.clip([shape.p, ev, shape.q], lo, hi)])
    eh = float(np.clip(0.5 * (shape.p + shape.q), lo, hi))
    return np.concatenate([shape.center_m, np.log(shape.sizes_m), [shape.yaw_rad], [eh, ev]])
