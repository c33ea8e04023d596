"""Compiled (numba) residual vector and exact Jacobian of the superellipsoid fit.

The same residuals as ``fitting._Problem.residuals_batch`` (the numpy
reference, thesis eq. 4.40 model; see the ``fitting`` module docstring for
each term), evaluated for one parameter vector in scalar loops: the numpy
version spends most of its time on the overhead of many small array
operations (about 270 hits x 10 parameter vectors per Jacobian). Ordering of
the residual vector: hits (N), free space (N_fs), silhouettes (N_sil, if any),
circular tie (1), depth prior (1), size prior (3, if enabled).

Free-space rays whose tested point has max_i |x_i / a_i| > 1 are outside
(Gamma > 1, so the signed distance is > 0 and the hinge min(0, d) is exactly
0): they are skipped. ``jacobian_exact`` carries the derivatives with respect
to the nine parameters through the same computation (forward mode).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _plane(x0, x1, x2, a0, a1, a2, e0, e1, e2):
    """(d, n0, n1, n2): the supporting-plane distance and unit normal of ``fitting._plane_distance``."""
    au0, au1, au2 = abs(x0 / a0), abs(x1 / a1), abs(x2 / a2)
    f0, f1, f2 = 2.0 * e0, 2.0 * e1, 2.0 * e2
    lu0 = math.log(max(au0, 1e-300))
    lu1 = math.log(max(au1, 1e-300))
    lu2 = math.log(max(au2, 1e-300))
    p0, p1, p2 = math.exp(f0 * lu0), math.exp(f1 * lu1), math.exp(f2 * lu2)
    gam = p0 + p1 + p2
    ew2 = (f0 * p0 + f1 * p1 + f2 * p2) / gam
    ls = math.log(gam) / ew2
    q0 = math.exp((f0 - 1.0) * (lu0 - ls))
    q1 = math.exp((f1 - 1.0) * (lu1 - ls))
    q2 = math.exp((f2 - 1.0) * (lu2 - ls))
    g0, g1, g2 = (f0 / a0) * q0, (f1 / a1) * q1, (f2 / a2) * q2
    gn = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    gx = f0 * q0 * au0 + f1 * q1 * au1 + f2 * q2 * au2
    n0 = math.copysign(g0 / gn, x0) if x0 != 0.0 else 0.0
    n1 = math.copysign(g1 / gn, x1) if x1 != 0.0 else 0.0
    n2 = math.copysign(g2 / gn, x2) if x2 != 0.0 else 0.0
    return (1.0 - math.exp(-ls)) * gx / gn, n0, n1, n2


@numba.njit(cache=True)
def residuals_one(th, pts, dirs, beam_mode, min_cos, steps, reach_m, fs_org, fs_dir, fs_tmax, closest,
                  fs_weight, sil_o, sil_d, sil_sigma, sil_weight, sil_hinge, tie_weight, view, sph_log, sph_sign,
                  depth_weight, depth_ref, log_prior_m, prior_sigma, sig, out):
    """Fill ``out`` with the residual vector at ``th`` (9,) or (10,) (see the module docstring for its layout)."""
    c0, c1, c2 = th[0], th[1], th[2]
    a0, a1, a2 = math.exp(th[3]), math.exp(th[4]), math.exp(th[5])
    cy, sy = math.cos(th[6]), math.sin(th[6])
    e0, e2 = th[7], th[8]
    e1 = th[9] if th.shape[0] > 9 else e0  # q: its own parameter (10), or p's (9: p = q)
    n = pts.shape[0]
    for i in range(n):
        vx, vy, vz = pts[i, 0] - c0, pts[i, 1] - c1, pts[i, 2] - c2
        x0, x1, x2 = vx * cy + vy * sy, -vx * sy + vy * cy, vz
        d, m0, m1, m2 = _plane(x0, x1, x2, a0, a1, a2, e0, e1, e2)
        if beam_mode:
            bx, by, bz = dirs[i, 0], dirs[i, 1], dirs[i, 2]
            b0, b1, b2 = bx * cy + by * sy, -bx * sy + by * cy, bz
            tau = d / max(abs(b0 * m0 + b1 * m1 + b2 * m2), min_cos)
            lim = abs(tau) + reach_m
            for _ in range(steps - 1):
                d1, k0, k1, k2 = _plane(x0 + tau * b0, x1 + tau * b1, x2 + tau * b2, a0, a1, a2, e0, e1, e2)
                tau = tau + d1 / max(abs(b0 * k0 + b1 * k1 + b2 * k2), 0.05)
                tau = min(max(tau, -lim), lim)
            d = tau
        out[i] = d / sig
    k = n
    for i in range(fs_org.shape[0]):
        vx, vy, vz = fs_org[i, 0] - c0, fs_org[i, 1] - c1, fs_org[i, 2] - c2
        o0, o1, o2 = vx * cy + vy * sy, -vx * sy + vy * cy, vz
        bx, by, bz = fs_dir[i, 0], fs_dir[i, 1], fs_dir[i, 2]
        b0, b1, b2 = bx * cy + by * sy, -bx * sy + by * cy, bz
        if closest:
            u0, u1, u2 = o0 / a0, o1 / a1, o2 / a2
            w0, w1, w2 = b0 / a0, b1 / a1, b2 / a2
            t = -(u0 * w0 + u1 * w1 + u2 * w2) / (w0 * w0 + w1 * w1 + w2 * w2)
            t = min(max(t, 0.0), fs_tmax[i])
        else:
            t = fs_tmax[i]
        x0, x1, x2 = o0 + t * b0, o1 + t * b1, o2 + t * b2
        if abs(x0 / a0) > 1.0 or abs(x1 / a1) > 1.0 or abs(x2 / a2) > 1.0:
            out[k + i] = 0.0  # outside: d > 0, the hinge is exactly 0
            continue
        d, m0, m1, m2 = _plane(x0, x1, x2, a0, a1, a2, e0, e1, e2)
        out[k + i] = fs_weight * min(d, 0.0) / sig
    k += fs_org.shape[0]
    for i in range(sil_o.shape[0]):
        vx, vy, vz = sil_o[i, 0] - c0, sil_o[i, 1] - c1, sil_o[i, 2] - c2
        o0, o1, o2 = vx * cy + vy * sy, -vx * sy + vy * cy, vz
        bx, by, bz = sil_d[i, 0], sil_d[i, 1], sil_d[i, 2]
        b0, b1, b2 = bx * cy + by * sy, -bx * sy + by * cy, bz
        u0, u1, u2 = o0 / a0, o1 / a1, o2 / a2
        w0, w1, w2 = b0 / a0, b1 / a1, b2 / a2
        dd = w0 * w0 + w1 * w1 + w2 * w2
        tstar = -(u0 * w0 + u1 * w1 + u2 * w2) / dd
        h = 0.35 / math.sqrt(dd)
        t = tstar - h
        y0 = _plane(o0 + t * b0, o1 + t * b1, o2 + t * b2, a0, a1, a2, e0, e1, e2)[0]
        t = tstar
        y1 = _plane(o0 + t * b0, o1 + t * b1, o2 + t * b2, a0, a1, a2, e0, e1, e2)[0]
        t = tstar + h
        y2 = _plane(o0 + t * b0, o1 + t * b1, o2 + t * b2, a0, a1, a2, e0, e1, e2)[0]
        curv = y0 - 2 * y1 + y2
        ref = y1 - (y2 - y0) ** 2 / (8 * curv) if curv > 1e-12 else y1
        ymin = min(min(y0, y1), y2)
        ref = min(max(ref, ymin - 0.5 * abs(y2 - y0)), ymin)
        if sil_hinge:
            ref = min(ref, 0.0)
        out[k + i] = sil_weight * ref / sil_sigma[i]
    k += sil_o.shape[0]
    out[k] = tie_weight * (th[3] - th[4])
    if prior_sigma > 0:
        for j in range(3):
            out[k + 2 + j] = (th[3 + j] - log_prior_m) / prior_sigma
    # depth: support function along the horizontal view direction on the fixed sphere points
    w0, w1, w2 = view[0] * cy + view[1] * sy, -view[0] * sy + view[1] * cy, view[2]
    i0, i1, i2 = 1.0 / e0, 1.0 / e1, 1.0 / e2
    best = -math.inf
    for j in range(sph_log.shape[0]):
        v = sph_sign[j, 0] * math.exp(sph_log[j, 0] * i0) * a0 * w0 + sph_sign[j, 1] * math.exp(sph_log[j, 1] * i1) * a1 * w1
        if w2 != 0.0:
            v += sph_sign[j, 2] * math.exp(sph_log[j, 2] * i2) * a2 * w2
        if v > best:
            best = v
    out[k + 1] = depth_weight / 0.5 * math.log(2.0 * best / depth_ref)


# ------------------------------------------------------------------ analytic Jacobian (forward mode)
# Parameters theta: centre (0-2), log sizes (3-5), yaw (6), exponents p (7, also q when there are nine)
# and r (8), and q (9) when there are ten. Every quantity below carries its derivative with respect to
# the parameters (arrays (P,) or (3, P), P = 9 or 10).

@numba.njit(cache=True)
def _plane_jac(x0, x1, x2, dx, a0, a1, a2, e0, e1, e2, dd, dn):
    """``_plane`` plus its derivatives: dx (3, P) the derivatives of x; fills dd (P,) and dn (3, P).

    Parameter k enters through dx[:, k], through log a_i (k = 3 + i: d lu_i = -1) and through the
    exponents (P = 9: k = 7: f_0 = f_1 = 2p; P = 10: k = 7: f_0 = 2p, k = 9: f_1 = 2q; k = 8: f_2 = 2r).
    """
    tied = dd.shape[0] == 9
    au0, au1, au2 = abs(x0 / a0), abs(x1 / a1), abs(x2 / a2)
    f0, f1, f2 = 2.0 * e0, 2.0 * e1, 2.0 * e2
    lu0 = math.log(max(au0, 1e-300))
    lu1 = math.log(max(au1, 1e-300))
    lu2 = math.log(max(au2, 1e-300))
    p0, p1, p2 = math.exp(f0 * lu0), math.exp(f1 * lu1), math.exp(f2 * lu2)
    gam = p0 + p1 + p2
    E = f0 * p0 + f1 * p1 + f2 * p2
    ew2 = E / gam
    ls = math.log(gam) / ew2
    q0 = math.exp((f0 - 1.0) * (lu0 - ls))
    q1 = math.exp((f1 - 1.0) * (lu1 - ls))
    q2 = math.exp((f2 - 1.0) * (lu2 - ls))
    g0, g1, g2 = (f0 / a0) * q0, (f1 / a1) * q1, (f2 / a2) * q2
    gn = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    gx = f0 * q0 * au0 + f1 * q1 * au1 + f2 * q2 * au2
    em = math.exp(-ls)
    A = 1.0 - em
    d = A * gx / gn
    s0 = 0.0 if x0 == 0.0 else math.copysign(1.0, x0)
    s1 = 0.0 if x1 == 0.0 else math.copysign(1.0, x1)
    s2 = 0.0 if x2 == 0.0 else math.copysign(1.0, x2)
    r0 = 1.0 / x0 if au0 > 1e-300 else 0.0
    r1 = 1.0 / x1 if au1 > 1e-300 else 0.0
    r2 = 1.0 / x2 if au2 > 1e-300 else 0.0
    ign = 1.0 / gn
    for k in range(dd.shape[0]):
        dl0, dl1, dl2 = dx[0, k] * r0, dx[1, k] * r1, dx[2, k] * r2
        da0 = da1 = da2 = df0 = df2 = 0.0  # parameter k through log a_i (k = 3 + i) and the exponents (7, 8)
        if k == 3:
            da0 = 1.0
        elif k == 4:
            da1 = 1.0
        elif k == 5:
            da2 = 1.0
        elif k == 7:
            df0 = 2.0
        elif k == 8:
            df2 = 2.0
        df1 = df0 if tied else (2.0 if k == 9 else 0.0)
        dl0 -= da0
        dl1 -= da1
        dl2 -= da2
        dp0 = p0 * (df0 * lu0 + f0 * dl0)
        dp1 = p1 * (df1 * lu1 + f1 * dl1)
        dp2 = p2 * (df2 * lu2 + f2 * dl2)
        dgam = dp0 + dp1 + dp2
        dE = df0 * p0 + f0 * dp0 + df1 * p1 + f1 * dp1 + df2 * p2 + f2 * dp2
        dew2 = (dE - ew2 * dgam) / gam
        dls = (dgam / gam - ls * dew2) / ew2
        dq0 = q0 * (df0 * (lu0 - ls) + (f0 - 1.0) * (dl0 - dls))
        dq1 = q1 * (df1 * (lu1 - ls) + (f1 - 1.0) * (dl1 - dls))
        dq2 = q2 * (df2 * (lu2 - ls) + (f2 - 1.0) * (dl2 - dls))
        dg0 = (df0 * q0 + f0 * dq0) / a0 - g0 * da0
        dg1 = (df1 * q1 + f1 * dq1) / a1 - g1 * da1
        dg2 = (df2 * q2 + f2 * dq2) / a2 - g2 * da2
        dgn = (g0 * dg0 + g1 * dg1 + g2 * dg2) * ign
        dgx = ((df0 * q0 + f0 * dq0) * au0 + f0 * q0 * au0 * dl0 + (df1 * q1 + f1 * dq1) * au1
               + f1 * q1 * au1 * dl1 + (df2 * q2 + f2 * dq2) * au2 + f2 * q2 * au2 * dl2)
        dd[k] = (em * dls * gx + A * dgx - d * dgn) * ign
        dn[0, k] = s0 * (dg0 - g0 * dgn * ign) * ign
        dn[1, k] = s1 * (dg1 - g1 * dgn * ign) * ign
        dn[2, k] = s2 * (dg2 - g2 * dgn * ign) * ign
    return d, s0 * g0 * ign, s1 * g1 * ign, s2 * g2 * ign


@numba.njit(cache=True)
def _local_point(px, py, pz, c0, c1, c2, cy, sy, dx):
    """Obstacle-frame coordinates of a world point and their derivatives (into dx (3, P))."""
    vx, vy, vz = px - c0, py - c1, pz - c2
    x0, x1 = vx * cy + vy * sy, -vx * sy + vy * cy
    dx[:, :] = 0.0
    dx[0, 0], dx[0, 1] = -cy, -sy
    dx[1, 0], dx[1, 1] = sy, -cy
    dx[2, 2] = -1.0
    dx[0, 6], dx[1, 6] = x1, -x0
    return x0, x1, vz


@numba.njit(cache=True)
def _local_dir(bx, by, bz, cy, sy):
    b0, b1 = bx * cy + by * sy, -bx * sy + by * cy
    return b0, b1, bz  # d/dyaw: (b1, -b0, 0)


@numba.njit(cache=True)
def jacobian_exact(th, pts, dirs, beam_mode, min_cos, steps, reach_m, fs_org, fs_dir, fs_tmax, closest,
                           fs_weight, sil_o, sil_d, sil_sigma, sil_weight, sil_hinge, tie_weight, view, sph_log,
                           sph_sign, depth_weight, depth_ref, log_prior_m, prior_sigma, sig, r0, jac):
    """The exact derivative of ``residuals_one`` at ``th`` (whose residuals are ``r0``) into ``jac`` (n, P).

    Kinks (hinges, clips, the floored incidence, the arg-max of the support function) take the
    derivative of the active branch. (It fills an array rather than returning one: a cached numba
    function that is also compiled into another one fails to box a returned array, numba 0.68.)
    """
    out = r0
    npar = th.shape[0]
    for i in range(jac.shape[0]):
        for k in range(npar):
            jac[i, k] = 0.0
    c0, c1, c2 = th[0], th[1], th[2]
    a0, a1, a2 = math.exp(th[3]), math.exp(th[4]), math.exp(th[5])
    cy, sy = math.cos(th[6]), math.sin(th[6])
    e0, e2 = th[7], th[8]
    e1 = th[9] if npar > 9 else e0
    dx = np.empty((3, npar))
    dx2 = np.empty((3, npar))
    dd = np.empty(npar)
    dn = np.empty((3, npar))
    dtau = np.empty(npar)
    dlim = np.empty(npar)
    dt = np.empty(npar)  # scratch of the free-space and silhouette rows
    dts = np.empty(npar)
    dh = np.empty(npar)
    dref = np.empty(npar)
    ys = np.empty(3)
    dy = np.empty((3, npar))
    n = pts.shape[0]
    for i in range(n):
        x0, x1, x2 = _local_point(pts[i, 0], pts[i, 1], pts[i, 2], c0, c1, c2, cy, sy, dx)
        d, m0, m1, m2 = _plane_jac(x0, x1, x2, dx, a0, a1, a2, e0, e1, e2, dd, dn)
        if not beam_mode:
            for k in range(npar):
                jac[i, k] = dd[k] / sig
            continue
        b0, b1, b2 = _local_dir(dirs[i, 0], dirs[i, 1], dirs[i, 2], cy, sy)
        cb = b0 * m0 + b1 * m1 + b2 * m2
        den = abs(cb)
        floored = den <= min_cos
        if floored:
            den = min_cos
        tau = d / den
        for k in range(npar):
            dc = b0 * dn[0, k] + b1 * dn[1, k] + b2 * dn[2, k]
            if k == 6:
                dc += b1 * m0 - b0 * m1
            if floored:
                dtau[k] = dd[k] / den
            else:
                dtau[k] = dd[k] / den - d * math.copysign(1.0, cb) * dc / (den * den)
        lim = abs(tau) + reach_m
        st = math.copysign(1.0, tau)
        for k in range(npar):
            dlim[k] = st * dtau[k]
        for _ in range(steps - 1):
            y0, y1, y2 = x0 + tau * b0, x1 + tau * b1, x2 + tau * b2
            for k in range(npar):
                dx2[0, k] = dx[0, k] + dtau[k] * b0
                dx2[1, k] = dx[1, k] + dtau[k] * b1
                dx2[2, k] = dx[2, k] + dtau[k] * b2
            dx2[0, 6] += tau * b1
            dx2[1, 6] -= tau * b0
            d1, k0, k1, k2 = _plane_jac(y0, y1, y2, dx2, a0, a1, a2, e0, e1, e2, dd, dn)
            cb = b0 * k0 + b1 * k1 + b2 * k2
            den = abs(cb)
            floored = den <= 0.05
            if floored:
                den = 0.05
            tn = tau + d1 / den
            if tn > lim:
                tau = lim
                for k in range(npar):
                    dtau[k] = dlim[k]
            elif tn < -lim:
                tau = -lim
                for k in range(npar):
                    dtau[k] = -dlim[k]
            else:
                tau = tn
                for k in range(npar):
                    dc = b0 * dn[0, k] + b1 * dn[1, k] + b2 * dn[2, k]
                    if k == 6:
                        dc += b1 * k0 - b0 * k1
                    if floored:
                        dtau[k] += dd[k] / den
                    else:
                        dtau[k] += dd[k] / den - d1 * math.copysign(1.0, cb) * dc / (den * den)
        for k in range(npar):
            jac[i, k] = dtau[k] / sig
    row = n
    for i in range(fs_org.shape[0]):
        if out[row + i] == 0.0:
            continue  # outside (or on the surface): the hinge is flat
        o0, o1, o2 = _local_point(fs_org[i, 0], fs_org[i, 1], fs_org[i, 2], c0, c1, c2, cy, sy, dx)
        b0, b1, b2 = _local_dir(fs_dir[i, 0], fs_dir[i, 1], fs_dir[i, 2], cy, sy)
        t = fs_tmax[i]
        flat = True
        if closest:
            t = _closest_t(o0, o1, o2, b0, b1, b2, dx, a0, a1, a2, dt)
            flat = False
            if t <= 0.0:
                t = 0.0
                flat = True
            elif t >= fs_tmax[i]:
                t = fs_tmax[i]
                flat = True
        if flat:
            for k in range(npar):
                dt[k] = 0.0
        _ray_point(o0, o1, o2, b0, b1, b2, t, dt, dx, dx2)
        _plane_jac(o0 + t * b0, o1 + t * b1, o2 + t * b2, dx2, a0, a1, a2, e0, e1, e2, dd, dn)
        for k in range(npar):
            jac[row + i, k] = fs_weight * dd[k] / sig
    row += fs_org.shape[0]
    for i in range(sil_o.shape[0]):
        o0, o1, o2 = _local_point(sil_o[i, 0], sil_o[i, 1], sil_o[i, 2], c0, c1, c2, cy, sy, dx)
        b0, b1, b2 = _local_dir(sil_d[i, 0], sil_d[i, 1], sil_d[i, 2], cy, sy)
        tstar = _closest_t(o0, o1, o2, b0, b1, b2, dx, a0, a1, a2, dts)
        w0, w1, w2 = b0 / a0, b1 / a1, b2 / a2
        wd = w0 * w0 + w1 * w1 + w2 * w2
        h = 0.35 / math.sqrt(wd)
        for k in range(npar):
            dw0 = (b1 / a0 if k == 6 else 0.0) - (w0 if k == 3 else 0.0)
            dw1 = (-b0 / a1 if k == 6 else 0.0) - (w1 if k == 4 else 0.0)
            dw2 = -(w2 if k == 5 else 0.0)
            dh[k] = -0.5 * h / wd * 2.0 * (w0 * dw0 + w1 * dw1 + w2 * dw2)
        for j in range(3):
            off = j - 1.0
            t = tstar + off * h
            for k in range(npar):
                dt[k] = dts[k] + off * dh[k]
            _ray_point(o0, o1, o2, b0, b1, b2, t, dt, dx, dx2)
            ys[j] = _plane_jac(o0 + t * b0, o1 + t * b1, o2 + t * b2, dx2, a0, a1, a2, e0, e1, e2, dd, dn)[0]
            for k in range(npar):
                dy[j, k] = dd[k]
        y0, y1, y2 = ys[0], ys[1], ys[2]
        curv = y0 - 2 * y1 + y2
        for k in range(npar):
            dref[k] = dy[1, k]
        ref = y1
        if curv > 1e-12:
            ref = y1 - (y2 - y0) ** 2 / (8 * curv)
            for k in range(npar):
                dcv = dy[0, k] - 2 * dy[1, k] + dy[2, k]
                dg = dy[2, k] - dy[0, k]
                dref[k] = dy[1, k] - (2 * (y2 - y0) * dg * curv - (y2 - y0) ** 2 * dcv) / (8 * curv * curv)
        jmin = 0
        if ys[1] < ys[jmin]:
            jmin = 1
        if ys[2] < ys[jmin]:
            jmin = 2
        ymin = ys[jmin]
        lo = ymin - 0.5 * abs(y2 - y0)
        if ref < lo:
            sgn = math.copysign(1.0, y2 - y0)
            for k in range(npar):
                dref[k] = dy[jmin, k] - 0.5 * sgn * (dy[2, k] - dy[0, k])
            ref = lo
        if ref > ymin:
            for k in range(npar):
                dref[k] = dy[jmin, k]
            ref = ymin
        if sil_hinge and ref > 0.0:
            for k in range(npar):
                dref[k] = 0.0
        for k in range(npar):
            jac[row + i, k] = sil_weight * dref[k] / sil_sigma[i]
    row += sil_o.shape[0]
    jac[row, 3] = tie_weight
    jac[row, 4] = -tie_weight
    # depth prior: derivative of the arg-max sphere point's support value
    w0, w1, w2 = view[0] * cy + view[1] * sy, -view[0] * sy + view[1] * cy, view[2]
    i0, i1, i2 = 1.0 / e0, 1.0 / e1, 1.0 / e2
    best = -math.inf
    jb = 0
    for j in range(sph_log.shape[0]):
        v = sph_sign[j, 0] * math.exp(sph_log[j, 0] * i0) * a0 * w0 + sph_sign[j, 1] * math.exp(sph_log[j, 1] * i1) * a1 * w1
        if w2 != 0.0:
            v += sph_sign[j, 2] * math.exp(sph_log[j, 2] * i2) * a2 * w2
        if v > best:
            best = v
            jb = j
    s0 = sph_sign[jb, 0] * math.exp(sph_log[jb, 0] * i0) * a0
    s1 = sph_sign[jb, 1] * math.exp(sph_log[jb, 1] * i1) * a1
    s2 = sph_sign[jb, 2] * math.exp(sph_log[jb, 2] * i2) * a2 if w2 != 0.0 else 0.0
    fac = depth_weight / 0.5 / best
    jac[row + 1, 3] = fac * s0 * w0
    jac[row + 1, 4] = fac * s1 * w1
    jac[row + 1, 5] = fac * s2 * w2
    jac[row + 1, 6] = fac * (s0 * w1 - s1 * w0)
    l0 = sph_log[jb, 0] if s0 != 0.0 else 0.0
    l1 = sph_log[jb, 1] if s1 != 0.0 else 0.0
    l2 = sph_log[jb, 2] if s2 != 0.0 else 0.0
    if npar > 9:
        jac[row + 1, 7] = fac * s0 * w0 * l0 * (-i0 * i0)
        jac[row + 1, 9] = fac * s1 * w1 * l1 * (-i1 * i1)
    else:
        jac[row + 1, 7] = fac * (s0 * w0 * l0 + s1 * w1 * l1) * (-i0 * i0)
    jac[row + 1, 8] = fac * s2 * w2 * l2 * (-i2 * i2)
    if prior_sigma > 0:
        for j in range(3):
            jac[row + 2 + j, 3 + j] = 1.0 / prior_sigma


@numba.njit(cache=True)
def _closest_t(o0, o1, o2, b0, b1, b2, do, a0, a1, a2, dt):
    """t* = -(u . w) / (w . w) (u = o / a, w = b / a: closest approach in the size-normalised frame); dt* into dt."""
    u0, u1, u2 = o0 / a0, o1 / a1, o2 / a2
    w0, w1, w2 = b0 / a0, b1 / a1, b2 / a2
    num = u0 * w0 + u1 * w1 + u2 * w2
    den = w0 * w0 + w1 * w1 + w2 * w2
    t = -num / den
    for k in range(dt.shape[0]):
        du0, du1, du2 = do[0, k] / a0, do[1, k] / a1, do[2, k] / a2
        dw0 = b1 / a0 if k == 6 else 0.0
        dw1 = -b0 / a1 if k == 6 else 0.0
        dw2 = 0.0
        if k == 3:
            du0 -= u0
            dw0 -= w0
        elif k == 4:
            du1 -= u1
            dw1 -= w1
        elif k == 5:
            du2 -= u2
            dw2 -= w2
        dnum = du0 * w0 + u0 * dw0 + du1 * w1 + u1 * dw1 + du2 * w2 + u2 * dw2
        dden = 2.0 * (w0 * dw0 + w1 * dw1 + w2 * dw2)
        dt[k] = -(dnum * den - num * dden) / (den * den)
    return t


@numba.njit(cache=True)
def _ray_point(o0, o1, o2, b0, b1, b2, t, dt, do, dx):
    """Derivatives (into dx (3, P)) of the local point o + t b (b depends on the yaw only)."""
    for k in range(dx.shape[1]):
        dx[0, k] = do[0, k] + dt[k] * b0
        dx[1, k] = do[1, k] + dt[k] * b1
        dx[2, k] = do[2, k] + dt[k] * b2
    dx[0, 6] += t * b1
    dx[1, 6] -= t * b0
