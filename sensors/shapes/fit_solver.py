# This module ports SciPy's scipy/optimize/_lsq/trf.py (trf_bounds) and helpers of common.py to numba;
# SciPy's license, which covers the ported code:
#
# Copyright (c) 2001-2002 Enthought, Inc. 2003, SciPy Developers.
# All rights reserved.
#
# Redistribution and use in source and binary forms, with or without
# modification, are permitted provided that the following conditions
# are met:
#
# 1. Redistributions of source code must retain the above copyright
#    notice, this list of conditions and the following disclaimer.
#
# 2. Redistributions in binary form must reproduce the above
#    copyright notice, this list of conditions and the following
#    disclaimer in the documentation and/or other materials provided
#    with the distribution.
#
# 3. Neither the name of the copyright holder nor the names of its
#    contributors may be used to endorse or promote products derived
#    from this software without specific prior written permission.
#
# THIS SOFTWARE IS PROVIDED BY THE COPYRIGHT HOLDERS AND CONTRIBUTORS
# "AS IS" AND ANY EXPRESS OR IMPLIED WARRANTIES, INCLUDING, BUT NOT
# LIMITED TO, THE IMPLIED WARRANTIES OF MERCHANTABILITY AND FITNESS FOR
# A PARTICULAR PURPOSE ARE DISCLAIMED. IN NO EVENT SHALL THE COPYRIGHT
# OWNER OR CONTRIBUTORS BE LIABLE FOR ANY DIRECT, INDIRECT, INCIDENTAL,
# SPECIAL, EXEMPLARY, OR CONSEQUENTIAL DAMAGES (INCLUDING, BUT NOT
# LIMITED TO, PROCUREMENT OF SUBSTITUTE GOODS OR SERVICES; LOSS OF USE,
# DATA, OR PROFITS; OR BUSINESS INTERRUPTION) HOWEVER CAUSED AND ON ANY
# THEORY OF LIABILITY, WHETHER IN CONTRACT, STRICT LIABILITY, OR TORT
# (INCLUDING NEGLIGENCE OR OTHERWISE) ARISING IN ANY WAY OUT OF THE USE
# OF THIS SOFTWARE, EVEN IF ADVISED OF THE POSSIBILITY OF SUCH DAMAGE.

"""Compiled bounded least squares for the superellipsoid fit: SciPy's ``trf`` in numba.

A line-by-line port of ``scipy.optimize.least_squares(method="trf",
x_scale="jac", loss="linear", tr_solver="exact")`` (SciPy 1.17,
``scipy/optimize/_lsq/trf.py::trf_bounds`` and its helpers in ``common.py``;
BSD-3-Clause, Copyright (c) 2001-2002 Enthought, Inc. 2003, SciPy Developers):
Coleman-Li scaling, the exact trust-region subproblem by SVD, reflective
steps at the bounds, the same termination tests (ftol, xtol, gtol, max_nfev).
The residual and its Jacobian are the compiled ``fit_kernel`` functions, so a
whole solve runs without returning to Python (SciPy's per-iteration Python
overhead was about half of a fit's time). ``tests/test_fitting.py`` checks it
against ``scipy.optimize.least_squares`` on the fitter's problems.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from sensors.shapes.fit_kernel import jacobian_exact, residuals_one

# numba's on-disk cache of solve_trf holds the fit_kernel functions it calls compiled in, and is keyed on
# this file alone: a change of fit_kernel with this file untouched loads the old kernels (the fitting
# family's self-check, which compares with the Python source, then switches the fast path off). Since
# fit_kernel takes 9 or 10 parameters (q apart: FitConfig.independent_q).

_EPS = float(np.finfo(float).eps)


@numba.njit(cache=True)
def _active(x, lb, ub, rtol):
    n = x.shape[0]
    act = np.zeros(n, dtype=np.int64)
    for i in range(n):
        if rtol == 0.0:
            if x[i] <= lb[i]:
                act[i] = -1
            if x[i] >= ub[i]:
                act[i] = 1
            continue
        ld, ud = x[i] - lb[i], ub[i] - x[i]
        lt, ut = rtol * max(1.0, abs(lb[i])), rtol * max(1.0, abs(ub[i]))
        if np.isfinite(lb[i]) and ld <= min(ud, lt):
            act[i] = -1
        if np.isfinite(ub[i]) and ud <= min(ld, ut):
            act[i] = 1
    return act


@numba.njit(cache=True)
def _strictly_feasible(x, lb, ub, rstep):
    xn = x.copy()
    act = _active(x, lb, ub, rstep)
    for i in range(x.shape[0]):
        if act[i] == -1:
            xn[i] = np.nextafter(lb[i], ub[i]) if rstep == 0.0 else lb[i] + rstep * max(1.0, abs(lb[i]))
        elif act[i] == 1:
            xn[i] = np.nextafter(ub[i], lb[i]) if rstep == 0.0 else ub[i] - rstep * max(1.0, abs(ub[i]))
        if xn[i] < lb[i] or xn[i] > ub[i]:
            xn[i] = 0.5 * (lb[i] + ub[i])
    return xn


@numba.njit(cache=True)
def _cl_scaling(x, g, lb, ub):
    n = x.shape[0]
    v = np.ones(n)
    dv = np.zeros(n)
    for i in range(n):
        if g[i] < 0 and np.isfinite(ub[i]):
            v[i] = ub[i] - x[i]
            dv[i] = -1.0
        if g[i] > 0 and np.isfinite(lb[i]):
            v[i] = x[i] - lb[i]
            dv[i] = 1.0
    return v, dv


@numba.njit(cache=True)
def _step_to_bound(x, s, lb, ub):
    n = x.shape[0]
    steps = np.full(n, np.inf)
    for i in range(n):
        if s[i] != 0.0:
            steps[i] = max((lb[i] - x[i]) / s[i], (ub[i] - x[i]) / s[i])
    m = np.min(steps)
    hits = np.zeros(n, dtype=np.int64)
    for i in range(n):
        if steps[i] == m:
            hits[i] = 1 if s[i] > 0 else (-1 if s[i] < 0 else 0)
    return m, hits


@numba.njit(cache=True)
def _quad(J, g, s, diag):
    Js = J @ s
    return 0.5 * (Js @ Js + (s * diag) @ s) + s @ g


@numba.njit(cache=True)
def _min_quad_1d(a, b, lo, hi, c):
    best_t, best_y = lo, lo * (a * lo + b) + c
    y = hi * (a * hi + b) + c
    if y < best_y:
        best_t, best_y = hi, y
    if a != 0:
        ext = -0.5 * b / a
        if lo < ext < hi:
            y = ext * (a * ext + b) + c
            if y < best_y:
                best_t, best_y = ext, y
    return best_t, best_y


@numba.njit(cache=True)
def _select_step(x, J_h, diag_h, g_h, p, p_h, d, Delta, lb, ub, theta):
    xp = x + p
    if np.all((xp >= lb) & (xp <= ub)):
        return p, p_h, -_quad(J_h, g_h, p_h, diag_h)
    p_stride, hits = _step_to_bound(x, p, lb, ub)
    r_h = p_h.copy()
    for i in range(r_h.shape[0]):
        if hits[i] != 0:
            r_h[i] = -r_h[i]
    r = d * r_h
    p = p * p_stride
    p_h = p_h * p_stride
    x_on = x + p
    # intersect_trust_region(p_h, r_h, Delta): the larger root
    a = r_h @ r_h
    b = p_h @ r_h
    c = p_h @ p_h - Delta * Delta
    dsc = math.sqrt(b * b - a * c)
    q = -(b + math.copysign(dsc, b))
    t1, t2 = q / a, c / q
    to_tr = max(t1, t2)
    to_bound = _step_to_bound(x_on, r, lb, ub)[0]
    r_stride = min(to_bound, to_tr)
    if r_stride > 0:
        r_lo = (1 - theta) * p_stride / r_stride
        r_hi = theta * to_bound if r_stride == to_bound else to_tr
    else:
        r_lo, r_hi = 0.0, -1.0
    if r_lo <= r_hi:
        v = J_h @ r_h
        u = J_h @ p_h
        qa = 0.5 * (v @ v + (r_h * diag_h) @ r_h)
        qb = g_h @ r_h + u @ v + (p_h * diag_h) @ r_h
        qc = 0.5 * (u @ u) + g_h @ p_h + 0.5 * ((p_h * diag_h) @ p_h)
        r_stride, r_value = _min_quad_1d(qa, qb, r_lo, r_hi, qc)
        r_h = r_h * r_stride + p_h
        r = r_h * d
    else:
        r_value = np.inf
    p = p * theta
    p_h = p_h * theta
    p_value = _quad(J_h, g_h, p_h, diag_h)
    ag_h = -g_h
    ag = d * ag_h
    to_tr = Delta / math.sqrt(ag_h @ ag_h)
    to_bound = _step_to_bound(x, ag, lb, ub)[0]
    ag_stride = theta * to_bound if to_bound < to_tr else to_tr
    v = J_h @ ag_h
    qa = 0.5 * (v @ v + (ag_h * diag_h) @ ag_h)
    qb = g_h @ ag_h
    ag_stride, ag_value = _min_quad_1d(qa, qb, 0.0, ag_stride, 0.0)
    ag_h = ag_h * ag_stride
    ag = ag * ag_stride
    if p_value < r_value and p_value < ag_value:
        return p, p_h, -p_value
    elif r_value < p_value and r_value < ag_value:
        return r, r_h, -r_value
    return ag, ag_h, -ag_value


@numba.njit(cache=True)
def _tr_subproblem(n, m, uf, s, V, Delta, alpha0):
    """``solve_lsq_trust_region`` (rtol 0.01, 10 iterations) with a given initial alpha."""
    suf = s * uf
    full_rank = s[-1] > _EPS * m * s[0] if m >= n else False
    if full_rank:
        p = -V @ (uf / s)
        if math.sqrt(p @ p) <= Delta:
            return p, 0.0
    alpha_upper = math.sqrt(suf @ suf) / Delta
    if full_rank:
        den = s * s
        pn = math.sqrt(np.sum((suf / den) ** 2))
        phi, dphi = pn - Delta, -np.sum(suf ** 2 / den ** 3) / pn
        alpha_lower = -phi / dphi
    else:
        alpha_lower = 0.0
    if not full_rank and alpha0 == 0:
        alpha = max(0.001 * alpha_upper, (alpha_lower * alpha_upper) ** 0.5)
    else:
        alpha = alpha0
    for _ in range(10):
        if alpha < alpha_lower or alpha > alpha_upper:
            alpha = max(0.001 * alpha_upper, (alpha_lower * alpha_upper) ** 0.5)
        den = s * s + alpha
        pn = math.sqrt(np.sum((suf / den) ** 2))
        phi, dphi = pn - Delta, -np.sum(suf ** 2 / den ** 3) / pn
        if phi < 0:
            alpha_upper = alpha
        ratio = phi / dphi
        alpha_lower = max(alpha_lower, alpha - ratio)
        alpha -= (phi + Delta) * ratio / Delta
        if abs(phi) < 0.01 * Delta:
            break
    p = -V @ (suf / (s * s + alpha))
    p *= Delta / math.sqrt(p @ p)
    return p, alpha


@numba.njit(cache=True)
def _finite(v):
    for i in range(v.shape[0]):
        if not math.isfinite(v[i]):
            return False
    return True


@numba.njit(cache=True)
def _col_norms(J, out):
    """out[j] = |J[:, j]| (scalar loops: numba compiles them much faster than np.sum(axis=0))."""
    m, n = J.shape
    for j in range(n):
        out[j] = 0.0
    for i in range(m):
        for j in range(n):
            out[j] += J[i, j] * J[i, j]
    for j in range(n):
        out[j] = math.sqrt(out[j])


@numba.njit(cache=True)
def solve_trf(x0, lb, ub, ftol, xtol, gtol, max_nfev, args):
    """least_squares(trf, x_scale="jac") of the fit residuals ``residuals_one(x, *args, out)``.

    Returns (x, cost, f, J, nfev, status) as ``OptimizeResult`` x, cost, fun, jac, nfev, status.
    """
    x = _strictly_feasible(x0, lb, ub, 1e-10)
    n = x.shape[0]
    f = np.empty(args[0].shape[0] + args[6].shape[0] + args[11].shape[0] + 2 + (3 if args[23] > 0 else 0))
    residuals_one(x, *args, f)
    m = f.shape[0]
    nfev = 1
    J = np.empty((m, n))
    if not _finite(f):
        return x, np.inf, f, J, nfev, -3  # least_squares raises: "not finite in the initial point"
    jacobian_exact(x, *args, f, J)
    cost = 0.5 * (f @ f)
    g = J.T @ f
    scale_inv = np.empty(n)
    _col_norms(J, scale_inv)
    for i in range(n):
        if scale_inv[i] == 0:
            scale_inv[i] = 1.0
    scale = 1.0 / scale_inv
    v, dv = _cl_scaling(x, g, lb, ub)
    Delta = 0.0
    for i in range(n):
        if dv[i] != 0:
            v[i] *= scale_inv[i]
        Delta += (x[i] * scale_inv[i] / math.sqrt(v[i])) ** 2
    Delta = math.sqrt(Delta)
    if Delta == 0:
        Delta = 1.0
    f_aug = np.zeros(m + n)
    J_aug = np.zeros((m + n, n))
    alpha = 0.0
    status = -1
    f_new = np.empty(m)
    d = np.empty(n)
    diag_h = np.empty(n)
    g_h = np.empty(n)
    cn = np.empty(n)
    while True:
        v, dv = _cl_scaling(x, g, lb, ub)
        g_norm = 0.0
        for i in range(n):
            g_norm = max(g_norm, abs(g[i] * v[i]))
        if g_norm < gtol:
            status = 1
        if status != -1 or nfev == max_nfev:
            break
        for i in range(n):
            if dv[i] != 0:
                v[i] *= scale_inv[i]
            d[i] = math.sqrt(v[i]) * scale[i]
            diag_h[i] = g[i] * dv[i] * scale[i]
            g_h[i] = d[i] * g[i]
        f_aug[:m] = f
        for i in range(m):
            for j in range(n):
                J_aug[i, j] = J[i, j] * d[j]
        for j in range(n):
            J_aug[m + j, j] = math.sqrt(diag_h[j])
        J_h = J_aug[:m]
        U, s, Vt = np.linalg.svd(J_aug, full_matrices=False)
        V = Vt.T
        uf = U.T @ f_aug
        theta = max(0.995, 1 - g_norm)
        actual_reduction = -1.0
        x_new = x
        cost_new = cost
        while actual_reduction <= 0 and nfev < max_nfev:
            p_h, alpha = _tr_subproblem(n, m, uf, s, V, Delta, alpha)
            p = d * p_h
            step, step_h, predicted = _select_step(x, J_h, diag_h, g_h, p, p_h, d, Delta, lb, ub, theta)
            x_new = _strictly_feasible(x + step, lb, ub, 0.0)
            residuals_one(x_new, *args, f_new)
            nfev += 1
            step_h_norm = math.sqrt(step_h @ step_h)
            if not _finite(f_new):
                Delta = 0.25 * step_h_norm
                continue
            cost_new = 0.5 * (f_new @ f_new)
            actual_reduction = cost - cost_new
            # update_tr_radius
            if predicted > 0:
                ratio = actual_reduction / predicted
            elif predicted == actual_reduction and actual_reduction == 0:
                ratio = 1.0
            else:
                ratio = 0.0
            Delta_new = Delta
            if ratio < 0.25:
                Delta_new = 0.25 * step_h_norm
            elif ratio > 0.75 and step_h_norm > 0.95 * Delta:
                Delta_new = Delta * 2.0
            step_norm = math.sqrt(step @ step)
            # check_termination
            ftol_ok = actual_reduction < ftol * cost and ratio > 0.25
            xtol_ok = step_norm < xtol * (xtol + math.sqrt(x @ x))
            if ftol_ok and xtol_ok:
                status = 4
            elif ftol_ok:
                status = 2
            elif xtol_ok:
                status = 3
            if status != -1:
                break
            alpha *= Delta / Delta_new
            Delta = Delta_new
        if actual_reduction > 0:
            x = x_new
            f = f_new.copy()
            cost = cost_new
            jacobian_exact(x, *args, f, J)
            g = J.T @ f
            _col_norms(J, cn)
            for i in range(n):
                scale_inv[i] = max(cn[i], scale_inv[i])
                scale[i] = 1.0 / scale_inv[i]
    if status == -1:
        status = 0
    return x, cost, f, J, nfev, status
