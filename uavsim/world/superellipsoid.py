"""The obstacle function of thesis eq. 4.40 (a superellipsoid with a yaw and a velocity).

    Gamma(x) = |x'/a|^(2p) + |y'/b|^(2q) + |z'/c|^(2r)             (eq. 4.40)

where (x', y', z') = R(yaw)^T (x - x0) are the coordinates of a world point
in the obstacle's frame (its axes rotated by ``yaw_rad`` about world +z).
Gamma < 1 inside, = 1 on the surface, > 1 outside. The thesis writes
plain powers; absolute values are used here so that non-integer exponents
work and odd-looking exponents keep the shape symmetric. With p = q = r the
shape is Barr's superellipsoid with exponent 1/p; p = q = r = 1 is an
ellipsoid, p = q = 1 with a large r is cylinder-like (axis z), p = q = r = 4
is box-like. The thesis also notes the model lacks a velocity; here it
carries one (``velocity_mps``, ``at_time``).

For exponents >= 1 each term |u|^(2p) is convex (2p >= 2), so Gamma is
convex and the solid {Gamma <= 1} is a convex body symmetric about its
centre. The distance bound, the bounding radius and the mesh error below
rely on that convexity.

Yaw convention: ``yaw_rad`` is the right-handed rotation of the obstacle's
x axis from world +x (east) about world +z (counter-clockwise seen from
above), i.e. the angle MuJoCo's ``quat = (cos(yaw/2), 0, 0, sin(yaw/2))``
applies; it is *not* the aviation heading (clockwise from north).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.special import gammaln

from uavsim.checks import finite_number

__all__ = ["Superellipsoid", "superellipsoid_volume", "radial_scale_local"]


def _check_positive(name: str, value: float) -> float:
    return finite_number("Superellipsoid", name, value, minimum=0.0, strict=True)


def _check_exponent(name: str, value: float) -> float:
    return finite_number("Superellipsoid", name, value, minimum=1.0,
                         unit="(exponents below 1 make the shape non-convex)")


def _check_vector(name: str, value) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"Superellipsoid.{name} = {value!r}: must be 3 finite numbers")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def superellipsoid_volume(a, b, c, p, q, r):
    """Closed-form volume of {Gamma <= 1} [m^3] (vectorised over its arguments).

    Derivation: by symmetry V = 8abc * I with
    I = vol{u, v, w >= 0 : u^(2p) + v^(2q) + w^(2r) <= 1}. Substituting
    s1 = u^(2p) (du = s1^(1/(2p) - 1) ds1 / (2p)), etc., gives the Dirichlet
    integral over the simplex s1 + s2 + s3 <= 1:
    I = prod_i [Gamma(alpha_i) / (2 p_i)] / Gamma(1 + sum_i alpha_i),
    alpha_i = 1/(2 p_i), so

        V = 8abc * G(1 + 1/2p) G(1 + 1/2q) G(1 + 1/2r) / G(1 + 1/2p + 1/2q + 1/2r)

    (G the Gamma function). Sphere p = q = r = 1: 8 (sqrt(pi)/2)^3 / (3 sqrt(pi)/4)
    = 4 pi / 3; box limit p, q, r -> inf: 8abc.
    """
    al = 0.5 / np.asarray(p, float)
    be = 0.5 / np.asarray(q, float)
    ga = 0.5 / np.asarray(r, float)
    log_i = gammaln(1 + al) + gammaln(1 + be) + gammaln(1 + ga) - gammaln(1 + al + be + ga)
    return 8.0 * np.asarray(a, float) * np.asarray(b, float) * np.asarray(c, float) * np.exp(log_i)


def radial_scale_local(u: np.ndarray, exps: np.ndarray, iterations: int = 60) -> np.ndarray:
    """Radial scale s of normalised local points u = (x'/a, y'/b, z'/c), shape (N, 3).

    s > 0 solves sum_i |u_i|^(2 e_i) s^(-2 e_i) = 1, i.e. u / s lies on the
    unit surface (s > 1 outside, < 1 inside; s = Gamma^(1/2p) when all
    exponents equal p). Solved by Newton on the convex, decreasing
    phi(t) = log sum_i exp(2 e_i (log|u_i| - t)), t = log s, started at
    t0 = max_i log|u_i| where phi >= 0: Newton on a convex decreasing
    function from the left never overshoots and converges quadratically.
    Returns 0 for u = 0.
    """
    u = np.asarray(u, float)
    e2 = 2.0 * np.asarray(exps, float)
    with np.errstate(divide="ignore"):
        lu = np.log(np.abs(u))
    t = np.max(lu, axis=1)
    zero = ~np.isfinite(t)
    t = np.where(zero, 0.0, t)
    lu = np.where(zero[:, None], 0.0, lu)
    for _ in range(iterations):
        z = e2 * (lu - t[:, None])
        zmax = np.max(z, axis=1)
        w = np.exp(z - zmax[:, None])
        sw = np.sum(w, axis=1)
        phi = zmax + np.log(sw)
        dphi = -np.sum(w * e2, axis=1) / sw
        step = -phi / dphi
        t = t + step
        if np.all(np.abs(step) < 1e-14):
            break
    s = np.exp(t)
    s[zero] = 0.0
    return s


@dataclass(frozen=True)
class Superellipsoid:
    """An obstacle of thesis eq. 4.40.

    Attributes:
        a_m, b_m, c_m: semi-axes along the obstacle's x, y, z axes [m], > 0.
        p, q, r: shape exponents (dimensionless), >= 1 (convex shapes).
        center_m: world position of the centre (x0, y0, z0) at t = 0 [m].
        yaw_rad: rotation of the obstacle axes about world +z [rad]
            (counter-clockwise from east, see the module docstring).
        velocity_mps: world velocity of the centre [m/s] (the thesis's
            suggested addition to eq. 4.40); ``at_time`` moves the shape.
    """

    a_m: float
    b_m: float
    c_m: float
    p: float
    q: float
    r: float
    center_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    velocity_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("a_m", "b_m", "c_m"):
            object.__setattr__(self, name, _check_positive(name, getattr(self, name)))
        for name in ("p", "q", "r"):
            object.__setattr__(self, name, _check_exponent(name, getattr(self, name)))
        object.__setattr__(self, "center_m", _check_vector("center_m", self.center_m))
        object.__setattr__(self, "velocity_mps", _check_vector("velocity_mps", self.velocity_mps))
        yaw = float(self.yaw_rad)
        if not math.isfinite(yaw):
            raise ValueError(f"Superellipsoid.yaw_rad = {self.yaw_rad!r}: must be a finite angle [rad]")
        object.__setattr__(self, "yaw_rad", yaw)

    # ------------------------------------------------------------------ frames
    @property
    def sizes_m(self) -> np.ndarray:
        """(a, b, c) [m]."""
        return np.array([self.a_m, self.b_m, self.c_m])

    @property
    def exponents(self) -> np.ndarray:
        """(p, q, r)."""
        return np.array([self.p, self.q, self.r])

    @property
    def rotation(self) -> np.ndarray:
        """World-from-obstacle rotation matrix (3, 3): a yaw about world +z."""
        cy, sy = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])

    @property
    def quat_wxyz(self) -> tuple[float, float, float, float]:
        """The orientation as a MuJoCo quaternion (w, x, y, z)."""
        h = 0.5 * self.yaw_rad
        return (math.cos(h), 0.0, 0.0, math.sin(h))

    def to_local(self, points) -> np.ndarray:
        """World points (N, 3) or (3,) -> obstacle-frame coordinates [m]."""
        pts = np.asarray(points, float)
        return (pts - np.asarray(self.center_m)) @ self.rotation

    def to_world(self, local) -> np.ndarray:
        """Obstacle-frame coordinates (N, 3) or (3,) -> world points [m]."""
        loc = np.asarray(local, float)
        return loc @ self.rotation.T + np.asarray(self.center_m)

    # ---------------------------------------------------------------- function
    def gamma(self, points) -> np.ndarray:
        """Gamma of eq. 4.40 at world points (N, 3) -> (N,) (or (3,) -> scalar)."""
        u = np.abs(self.to_local(points)) / self.sizes_m
        with np.errstate(over="ignore"):
            return np.sum(u ** (2.0 * self.exponents), axis=-1)

    def contains(self, points) -> np.ndarray:
        """True where Gamma <= 1 (inside or on the surface)."""
        return self.gamma(points) <= 1.0

    def surface_distance_lower_bound(self, points) -> np.ndarray:
        """A distance [m] from world points (N, 3) to the surface, never above the true one.

        Returns 0 for points inside or on the surface. For an outside point x
        (local frame; rotations keep distances) it returns
        max(d_plane, d_sphere, 0), both lower bounds of dist(x, S),
        S = {Gamma <= 1}:

        - d_plane: take any point y0 (here the radial projection x / s,
          computed numerically, so Gamma(y0) = gamma0 ~ 1) and g = grad Gamma(y0).
          Gamma is convex, so for every y in S:
          1 >= Gamma(y) >= gamma0 + g . (y - y0), i.e. S lies in the half-space
          g . y <= g . y0 + 1 - gamma0. The distance from x to that half-space,
          d_plane = (g . (x - y0) + gamma0 - 1) / |g|, is therefore <= dist(x, S)
          whatever y0 is (no exactness of the projection is needed). Near a
          face it is nearly the true distance.
        - d_sphere = |x| - R with R = ``bounding_radius_m``: S lies in the
          ball of radius R, so dist(x, S) >= |x| - R (good far away).
        """
        pts = np.atleast_2d(np.asarray(points, float))
        loc = self.to_local(pts)
        ab = self.sizes_m
        e = self.exponents
        u = loc / ab
        s = radial_scale_local(u, e)
        out = np.zeros(len(pts))
        outside = s > 1.0
        if not np.any(outside):
            return out
        xo = loc[outside]
        uo = u[outside] / s[outside][:, None]
        y0 = uo * ab
        au = np.abs(uo)
        gamma0 = np.sum(au ** (2.0 * e), axis=1)
        grad = (2.0 * e / ab) * np.sign(uo) * au ** (2.0 * e - 1.0)
        gn = np.linalg.norm(grad, axis=1)
        d_plane = (np.sum(grad * (xo - y0), axis=1) + gamma0 - 1.0) / gn
        d_sphere = np.linalg.norm(xo, axis=1) - self.bounding_radius_m
        out[outside] = np.maximum(np.maximum(d_plane, d_sphere), 0.0)
        return out

    # ------------------------------------------------------------- properties
    @cached_property
    def bounding_radius_m(self) -> float:
        """Radius [m] of the smallest centred sphere holding the shape (a guaranteed upper bound).

        max |x|^2 on Gamma = 1: with t_i = |u_i|^(2 e_i) on the simplex the
        objective sum_i a_i^2 t_i^(1/e_i) is concave (e_i >= 1), so by duality
        max = min_lambda D(lambda), D(lambda) = lambda + sum_i max_t (a_i^2 t^(1/e_i) - lambda t)
        = lambda + sum_{e_i > 1} (e_i - 1) lambda t_i*(lambda),
        t_i* = (a_i^2 / (e_i lambda))^(e_i / (e_i - 1)); a term with e_i = 1
        forces lambda >= a_i^2. D is evaluated at the root of
        dD/dlambda = 1 - sum t_i* (bisection); any lambda gives D >= max
        (weak duality), so sqrt(D) never underestimates the radius.
        """
        a2 = self.sizes_m ** 2
        e = self.exponents
        lin = e <= 1.0
        curved = ~lin
        lam_lo = float(np.max(a2[lin])) if np.any(lin) else 0.0

        # in log space: e / (e - 1) is huge for e just above 1 (no overflow; a clipped t* is far
        # above 1, which is all the bisection needs to know); the lambda-free factors once
        ec = e[curved]
        power = ec / (ec - 1.0)
        log_a2 = np.log(a2[curved])

        def tstar(lam: float) -> np.ndarray:
            return np.exp(np.minimum(power * (log_a2 - np.log(ec * lam)), 700.0))

        def dual(lam: float) -> float:
            if not np.any(curved):
                return lam
            return lam + float(np.sum((e[curved] - 1.0) * lam * tstar(lam)))

        if not np.any(curved):
            return math.sqrt(lam_lo)
        if lam_lo > 0.0 and tstar(lam_lo).sum() <= 1.0:
            lam = lam_lo
        else:
            lo = lam_lo if lam_lo > 0 else float(np.min(a2)) * 1e-6
            while tstar(lo).sum() < 1.0:
                lo *= 0.5
            hi = float(np.max(a2)) * 2.0
            while tstar(hi).sum() > 1.0:
                hi *= 2.0
            for _ in range(200):
                mid = math.sqrt(lo * hi)
                if tstar(mid).sum() > 1.0:
                    lo = mid
                else:
                    hi = mid
                if hi / lo - 1.0 < 1e-15:
                    break
            lam = hi
        return math.sqrt(dual(lam))

    @property
    def volume_m3(self) -> float:
        """Closed-form volume [m^3] (see ``superellipsoid_volume``)."""
        return float(superellipsoid_volume(self.a_m, self.b_m, self.c_m, self.p, self.q, self.r))

    def at_time(self, t_s: float) -> "Superellipsoid":
        """The obstacle moved by its velocity: centre + velocity * t_s."""
        c = np.asarray(self.center_m) + np.asarray(self.velocity_mps) * float(t_s)
        return dataclasses.replace(self, center_m=tuple(float(x) for x in c))

    # --------------------------------------------------------------- ray cast
    def intersect_rays(self, origins, directions, iterations: int = 80) -> np.ndarray:
        """Range [m] along each ray to its first crossing of the surface (inf for a miss).

        origins (N, 3) or (3,), directions (N, 3) (normalised here). The radial
        scale s (the gauge of the convex solid) is convex along a line, so its
        minimum over t >= 0 is found by ternary search on [0, |o - c| + R],
        and when that minimum is <= 1 the first root of s(t) = 1 before it by
        bisection (s decreases there). Both searches are vectorised over rays;
        ``iterations`` halvings give a range error below (|o - c| + R) 2^-iterations.
        A ray starting inside returns 0.
        """
        d = np.atleast_2d(np.asarray(directions, float))
        o = np.broadcast_to(np.atleast_2d(np.asarray(origins, float)), d.shape)
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        ol = self.to_local(o) / self.sizes_m
        dl = (d @ self.rotation) / self.sizes_m
        e = self.exponents

        def scale(t: np.ndarray, idx=slice(None)) -> np.ndarray:
            return radial_scale_local(ol[idx] + t[:, None] * dl[idx], e, iterations=40)

        n = len(d)
        hi = np.linalg.norm(o - np.asarray(self.center_m), axis=1) + self.bounding_radius_m
        lo = np.zeros(n)
        # ternary search (golden ratio) for the minimum of the convex s(t)
        g = (math.sqrt(5.0) - 1.0) / 2.0
        a, b = lo.copy(), hi.copy()
        for _ in range(iterations):
            m1 = b - g * (b - a)
            m2 = a + g * (b - a)
            left = scale(m1) < scale(m2)
            b = np.where(left, m2, b)
            a = np.where(left, a, m1)
        tmin = 0.5 * (a + b)
        hit = scale(tmin) <= 1.0
        out = np.full(n, np.inf)
        inside0 = scale(np.zeros(n)) <= 1.0
        out[inside0] = 0.0
        todo = hit & ~inside0
        if np.any(todo):
            lo_b, hi_b = np.zeros(int(todo.sum())), tmin[todo]
            for _ in range(iterations):
                mid = 0.5 * (lo_b + hi_b)
                outside = scale(mid, todo) > 1.0
                lo_b = np.where(outside, mid, lo_b)
                hi_b = np.where(outside, hi_b, mid)
            out[todo] = 0.5 * (lo_b + hi_b)
        return out

    # ------------------------------------------------------------------- mesh
    def surface_points_local(self, unit_normals: np.ndarray) -> np.ndarray:
        """Map unit-sphere points n (N, 3) onto the surface (obstacle frame).

        u_i = sign(n_i) |n_i|^(1/e_i) gives sum_i |u_i|^(2 e_i) = sum n_i^2 = 1:
        a homeomorphism of the sphere onto the surface that puts more points
        at the edges and corners of box-like shapes (where curvature is).
        """
        n = np.asarray(unit_normals, float)
        return np.sign(n) * np.abs(n) ** (1.0 / self.exponents) * self.sizes_m

    def mesh(self, max_chord_error_m: float | None = None, max_subdivisions: int = 7):
        """A watertight triangle mesh of the surface (world frame) -> trimesh.Trimesh.

        An icosphere (subdivision level L) is mapped onto the surface by
        ``surface_points_local``; the connectivity is the icosphere's, so the
        mesh is closed and consistently wound. All vertices lie on the
        surface and the solid is convex, so the mesh lies inside the solid.

        Error: for a mesh point y the radial gap g(y) = |y| (1/s(y) - 1)
        (s the radial scale) bounds its distance to the surface, and every
        surface point z lies on the ray of some mesh point y with
        |z - y| = g(y), so the Hausdorff distance between mesh and surface is
        at most sup g over the mesh. sup g is estimated on a 15-point
        barycentric grid per face (vertices, edge thirds, interior); L is
        raised until that estimate is <= 0.8 * ``max_chord_error_m`` (the 20 %
        margin covers the error between grid points; the test measures the
        gap on an independent dense random sample of the mesh). The estimate is
        stored in ``mesh.metadata["chord_error_m"]`` (the request in
        ``"chord_error_requested_m"``). Default (None): 1 % of the smallest
        semi-axis but at least 0.2 % of the bounding radius (1 % of a flat
        fit's 5 cm thickness, 0.5 mm, is neither reachable nor useful on a
        500 m plate), best effort: if even that is not reached within
        ``max_subdivisions`` the finest mesh is returned with its achieved
        error in the metadata, so ``mesh()`` works on every valid shape. An
        explicit ``max_chord_error_m`` that is not reached raises ValueError.
        """
        import trimesh

        default = max_chord_error_m is None
        if default:
            max_chord_error_m = max(0.01 * float(np.min(self.sizes_m)), 0.002 * self.bounding_radius_m)
        tol = float(max_chord_error_m)
        if not math.isfinite(tol) or tol <= 0.0:
            raise ValueError(f"Superellipsoid.mesh max_chord_error_m = {max_chord_error_m!r}: must be > 0")
        err = math.inf
        best = None
        for level in range(1, max_subdivisions + 1):
            sphere = trimesh.creation.icosphere(subdivisions=level)
            verts = self.surface_points_local(sphere.vertices / np.linalg.norm(sphere.vertices, axis=1, keepdims=True))
            err = self._chord_error_local(verts, sphere.faces)
            best = (verts, sphere.faces, level, err)
            if err <= 0.8 * tol:
                break
        verts, faces, level, err = best
        if err > 0.8 * tol and not default:
            raise ValueError(
                f"Superellipsoid.mesh max_chord_error_m = {tol}: not reached with "
                f"max_subdivisions = {max_subdivisions} (estimated error {err:.3g} m)"
            )
        mesh = trimesh.Trimesh(self.to_world(verts), faces, process=False)
        mesh.metadata["chord_error_m"] = err
        mesh.metadata["chord_error_requested_m"] = tol
        mesh.metadata["subdivisions"] = level
        return mesh

    _BARY = np.array(
        [(i / 4, j / 4, 1 - (i + j) / 4) for i in range(5) for j in range(5 - i)], dtype=float
    )

    def chord_gap_local(self, points_local: np.ndarray) -> np.ndarray:
        """Radial gap |y| (1/s - 1) [m] of obstacle-frame points y inside the shape."""
        pts = np.asarray(points_local, float)
        s = radial_scale_local(pts / self.sizes_m, self.exponents)
        norm = np.linalg.norm(pts, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.where(s > 0, norm * (1.0 / s - 1.0), 0.0)
        return np.abs(g)

    def _chord_error_local(self, verts: np.ndarray, faces: np.ndarray) -> float:
        tri = verts[faces]  # (F, 3, 3)
        pts = np.einsum("kb,fbd->fkd", self._BARY, tri).reshape(-1, 3)
        return float(np.max(self.chord_gap_local(pts)))
