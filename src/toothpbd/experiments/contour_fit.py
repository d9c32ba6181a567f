"""The elastic-plastic contour fit of :func:`toothpbd.experiments.measures.elastic_slope`, compiled.

The fit is ``scipy.optimize.least_squares`` with bounds, in its defaults: the
Trust Region Reflective method (Branch, Coleman & Li 1999) with the exact
trust-region solver (one SVD of the augmented Jacobian per iteration and
Moré's iteration for the Levenberg-Marquardt parameter; the SVD here by
one-sided Jacobi rotations, scipy's by LAPACK), ``x_scale`` 1, the
linear loss, ``ftol = xtol = gtol = 1e-8`` and at most 100 evaluations per
parameter. :func:`fit_elastic_contour` takes the same steps, to rounding
(scipy's ``trf_bounds``, ``select_step`` and ``solve_lsq_trust_region`` and
their helpers in ``scipy.optimize._lsq``, in their order), for the one residual
``A tanh(k max(0, θ − θ₀) / A) − y`` and its analytic Jacobian, compiled with
Numba: one fit costs microseconds where scipy's Python loop costs
milliseconds, and an FCE trial fits two paths per excursion.

It is not bit-identical to scipy (sums over the samples run in another order
and the SVD is computed otherwise), so ``tests/test_fce.py`` checks it against
``least_squares`` on contours that bend, that stay straight (the plateau at its
bound), that start at the dead zone's bound and that are mostly noise: the
same success and the same parameters to a relative 1e-6, the same termination
status and number of evaluations in all but a few, and the same point when the
budget runs out. Division follows NumPy (``error_model="numpy"``: inf or NaN,
not an exception), as scipy's arrays do.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.optimize import OptimizeResult, least_squares

_EPS = float(np.finfo(float).eps)
_TOL = 1e-8          # ftol, xtol and gtol: least_squares' defaults
_NOT_DONE = -99      # termination status "None" in scipy's loop


@numba.njit(cache=True, error_model="numpy")
def _residual(p, x, y):
    a, k, t0 = p[0], p[1], p[2]
    r = np.empty(len(x))
    for i in range(len(x)):
        u = x[i] - t0
        if u < 0.0:
            u = 0.0
        r[i] = a * math.tanh(k * u / a) - y[i]
    return r


@numba.njit(cache=True, error_model="numpy")
def _jacobian(p, x):
    a, k, t0 = p[0], p[1], p[2]
    jac = np.empty((len(x), 3))
    for i in range(len(x)):
        u = x[i] - t0
        if u < 0.0:
            u = 0.0
        z = k * u / a
        th = math.tanh(z)
        sech2 = 1.0 - th * th
        jac[i, 0] = th - z * sech2
        jac[i, 1] = u * sech2
        jac[i, 2] = -k * sech2 * (1.0 if x[i] > t0 else 0.0)
    return jac


@numba.njit(cache=True, error_model="numpy")
def _dot(u, v):
    s = 0.0
    for i in range(len(u)):
        s += u[i] * v[i]
    return s


@numba.njit(cache=True, error_model="numpy")
def _norm(u):
    return math.sqrt(_dot(u, u))


@numba.njit(cache=True, error_model="numpy")
def _strictly_feasible(x, lb, ub, rstep):
    """scipy's ``make_strictly_feasible`` (finite bounds)."""
    out = x.copy()
    for i in range(len(x)):
        if rstep == 0.0:
            if x[i] <= lb[i]:
                out[i] = np.nextafter(lb[i], ub[i])
            elif x[i] >= ub[i]:
                out[i] = np.nextafter(ub[i], lb[i])
        else:
            lo_d, up_d = x[i] - lb[i], ub[i] - x[i]
            lo_t = rstep * max(1.0, abs(lb[i]))
            up_t = rstep * max(1.0, abs(ub[i]))
            active = 0
            if lo_d <= min(up_d, lo_t):
                active = -1
            if up_d <= min(lo_d, up_t):
                active = 1
            if active == -1:
                out[i] = lb[i] + lo_t
            elif active == 1:
                out[i] = ub[i] - up_t
        if out[i] < lb[i] or out[i] > ub[i]:
            out[i] = 0.5 * (lb[i] + ub[i])
    return out


@numba.njit(cache=True, error_model="numpy")
def _scaling_vector(x, g, lb, ub):
    """scipy's ``CL_scaling_vector`` (finite bounds)."""
    v = np.ones(len(x))
    dv = np.zeros(len(x))
    for i in range(len(x)):
        if g[i] < 0.0:
            v[i] = ub[i] - x[i]
            dv[i] = -1.0
        if g[i] > 0.0:
            v[i] = x[i] - lb[i]
            dv[i] = 1.0
    return v, dv


@numba.njit(cache=True, error_model="numpy")
def _step_to_bound(x, s, lb, ub):
    """scipy's ``step_size_to_bound``: the step along ``s`` to the first bound, and the hits."""
    n = len(x)
    steps = np.full(n, np.inf)
    for i in range(n):
        if s[i] != 0.0:
            steps[i] = max((lb[i] - x[i]) / s[i], (ub[i] - x[i]) / s[i])
    m = steps.min()
    hits = np.zeros(n)
    for i in range(n):
        if steps[i] == m:
            hits[i] = np.sign(s[i])
    return m, hits


@numba.njit(cache=True, error_model="numpy")
def _quadratic_1d(jh, g, s, diag, s0):
    """scipy's ``build_quadratic_1d`` with ``s0`` given: a, b, c of f(t) along s0 + t s."""
    v = _matvec(jh, s)
    a = 0.5 * (_dot(v, v) + _dot(s * diag, s))
    u = _matvec(jh, s0)
    b = _dot(g, s) + _dot(u, v) + _dot(s0 * diag, s)
    c = 0.5 * _dot(u, u) + _dot(g, s0) + 0.5 * _dot(s0 * diag, s0)
    return a, b, c


@numba.njit(cache=True, error_model="numpy")
def _min_quadratic_1d(a, b, lo, hi, c):
    """scipy's ``minimize_quadratic_1d``: the first minimum over lo, hi and the extremum."""
    t_best, y_best = lo, lo * (a * lo + b) + c
    y_hi = hi * (a * hi + b) + c
    if y_hi < y_best:
        t_best, y_best = hi, y_hi
    if a != 0.0:
        ext = -0.5 * b / a
        if lo < ext < hi:
            y_ext = ext * (a * ext + b) + c
            if y_ext < y_best:
                t_best, y_best = ext, y_ext
    return t_best, y_best


@numba.njit(cache=True, error_model="numpy")
def _eval_quadratic(jh, g, s, diag):
    js = _matvec(jh, s)
    return 0.5 * (_dot(js, js) + _dot(s * diag, s)) + _dot(s, g)


@numba.njit(cache=True, error_model="numpy")
def _in_bounds(x, lb, ub):
    for i in range(len(x)):
        if not (x[i] >= lb[i] and x[i] <= ub[i]):       # NaN is out of bounds
            return False
    return True


@numba.njit(cache=True, error_model="numpy")
def _select_step(x, jh, diag_h, g_h, p, p_h, d, delta, lb, ub, theta):
    """scipy's ``select_step`` of the Trust Region Reflective method."""
    if _in_bounds(x + p, lb, ub):
        return p, p_h, -_eval_quadratic(jh, g_h, p_h, diag_h)
    p_stride, hits = _step_to_bound(x, p, lb, ub)
    r_h = p_h.copy()
    for i in range(len(r_h)):
        if hits[i] != 0.0:
            r_h[i] = -r_h[i]
    r = d * r_h
    p = p * p_stride
    p_h = p_h * p_stride
    x_on_bound = x + p
    # intersect_trust_region(p_h, r_h, delta): the positive root
    qa = _dot(r_h, r_h)
    if qa == 0.0:
        raise ValueError("`s` is zero.")
    qb = _dot(p_h, r_h)
    qc = _dot(p_h, p_h) - delta ** 2
    if qc > 0.0:
        raise ValueError("`x` is not within the trust region.")
    disc = math.sqrt(qb * qb - qa * qc)
    q = -(qb + math.copysign(disc, qb))
    t1, t2 = q / qa, qc / q
    to_tr = t2 if t1 < t2 else t1
    to_bound, _ = _step_to_bound(x_on_bound, r, lb, ub)
    r_stride = min(to_bound, to_tr)
    if r_stride > 0:
        r_stride_l = (1 - theta) * p_stride / r_stride
        r_stride_u = theta * to_bound if r_stride == to_bound else to_tr
    else:
        r_stride_l = 0.0
        r_stride_u = -1.0
    if r_stride_l <= r_stride_u:
        a, b, c = _quadratic_1d(jh, g_h, r_h, diag_h, p_h)
        r_stride, r_value = _min_quadratic_1d(a, b, r_stride_l, r_stride_u, c)
        r_h = r_h * r_stride + p_h
        r = r_h * d
    else:
        r_value = np.inf
    p = p * theta
    p_h = p_h * theta
    p_value = _eval_quadratic(jh, g_h, p_h, diag_h)
    ag_h = -g_h
    ag = d * ag_h
    to_tr = delta / _norm(ag_h)
    to_bound, _ = _step_to_bound(x, ag, lb, ub)
    ag_stride = theta * to_bound if to_bound < to_tr else to_tr
    zero = np.zeros(len(x))
    a, b, _c = _quadratic_1d(jh, g_h, ag_h, diag_h, zero)
    ag_stride, ag_value = _min_quadratic_1d(a, b, 0.0, ag_stride, 0.0)
    ag_h = ag_h * ag_stride
    ag = ag * ag_stride
    if p_value < r_value and p_value < ag_value:
        return p, p_h, -p_value
    if r_value < p_value and r_value < ag_value:
        return r, r_h, -r_value
    return ag, ag_h, -ag_value


@numba.njit(cache=True, error_model="numpy")
def _phi(alpha, suf, s, delta):
    p_norm = 0.0
    dsum = 0.0
    for i in range(len(s)):
        den = s[i] ** 2 + alpha
        p_norm += (suf[i] / den) ** 2
        dsum += suf[i] ** 2 / den ** 3
    p_norm = math.sqrt(p_norm)
    return p_norm - delta, -dsum / p_norm


@numba.njit(cache=True, error_model="numpy")
def _solve_trust_region(n, m, uf, s, v, delta, alpha):
    """scipy's ``solve_lsq_trust_region`` (rtol 0.01, 10 iterations)."""
    suf = s * uf
    full_rank = False
    if m >= n:
        full_rank = s[-1] > _EPS * m * s[0]
    if full_rank:
        p = -(_matvec(v, uf / s))
        if _norm(p) <= delta:
            return p, 0.0
    alpha_upper = _norm(suf) / delta
    alpha_lower = 0.0
    if full_rank:
        phi, phi_prime = _phi(0.0, suf, s, delta)
        alpha_lower = -phi / phi_prime
    if not full_rank and alpha == 0.0:
        alpha = max(0.001 * alpha_upper, (alpha_lower * alpha_upper) ** 0.5)
    for _ in range(10):
        if alpha < alpha_lower or alpha > alpha_upper:
            alpha = max(0.001 * alpha_upper, (alpha_lower * alpha_upper) ** 0.5)
        phi, phi_prime = _phi(alpha, suf, s, delta)
        if phi < 0:
            alpha_upper = alpha
        ratio = phi / phi_prime
        alpha_lower = max(alpha_lower, alpha - ratio)
        alpha -= (phi + delta) * ratio / delta
        if abs(phi) < 0.01 * delta:
            break
    p = -(_matvec(v, suf / (s ** 2 + alpha)))
    p *= delta / _norm(p)
    return p, alpha


@numba.njit(cache=True, error_model="numpy")
def _matvec(a, u):
    """a u, summed in index order (Jᵀf as ``_matvec(jac.T, f)``)."""
    out = np.zeros(a.shape[0])
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            out[i] += a[i, j] * u[j]
    return out


@numba.njit(cache=True, error_model="numpy")
def _thin_svd_projection(a, f):
    """Singular values (descending), right singular vectors V and Uᵀf of a tall ``a``.

    One-sided Jacobi (Hestenes): plane rotations of ``a``'s columns, accumulated in
    V, until every pair of columns is orthogonal to working precision; the singular
    values are then the column norms and U the normalised columns. It is as
    accurate as LAPACK's SVD for these three columns and needs no LAPACK (whose
    bindings took 0.6–1.0 s to load in a fresh process here, cached code or not).
    """
    m, n = a.shape
    w = a.copy()
    v = np.eye(n)
    for _ in range(60):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for i in range(m):
                    alpha += w[i, p] * w[i, p]
                    beta += w[i, q] * w[i, q]
                    gamma += w[i, p] * w[i, q]
                if gamma == 0.0 or abs(gamma) <= _EPS * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                sn = c * t
                for i in range(m):
                    wp, wq = w[i, p], w[i, q]
                    w[i, p] = c * wp - sn * wq
                    w[i, q] = sn * wp + c * wq
                for i in range(n):
                    vp, vq = v[i, p], v[i, q]
                    v[i, p] = c * vp - sn * vq
                    v[i, q] = sn * vp + c * vq
        if not rotated:
            break
    norms = np.zeros(n)
    for j in range(n):
        sq = 0.0
        for i in range(m):
            sq += w[i, j] * w[i, j]
        norms[j] = math.sqrt(sq)
    order = np.argsort(-norms, kind="mergesort")
    s = np.zeros(n)
    vs = np.zeros((n, n))
    uf = np.zeros(n)
    for k in range(n):
        j = order[k]
        s[k] = norms[j]
        for i in range(n):
            vs[i, k] = v[i, j]
        if norms[j] > 0.0:
            proj = 0.0
            for i in range(m):
                proj += w[i, j] * f[i]
            uf[k] = proj / norms[j]
    return s, vs, uf


@numba.njit(cache=True, error_model="numpy")
def fit_elastic_contour(x, y, start, lb, ub, max_nfev=300):
    """Least-squares fit of ``y ≈ A tanh(k max(0, x − θ₀) / A)`` within the bounds.

    Parameters
    ----------
    x, y : ndarray
        The samples' angle (rad) and torque above the floor (Nm), float64.
    start, lb, ub : ndarray
        ``[A, k, θ₀]`` to start from (within the bounds) and the bounds.
    max_nfev : int
        The budget of residual evaluations (``least_squares``' default for three
        parameters, 300).

    Returns
    -------
    tuple
        The parameters, scipy's termination status (> 0: converged; 0: the
        evaluation budget ran out) and the residual evaluations made.

    Raises
    ------
    ValueError
        As ``least_squares`` does: a lower bound not below its upper bound, a start
        outside the bounds, or residuals that are not finite at the start.
    """
    n, m = 3, len(x)
    for i in range(n):
        if not lb[i] < ub[i]:
            raise ValueError("Each lower bound must be strictly less than each upper bound.")
    if not _in_bounds(start, lb, ub):
        raise ValueError("Initial guess is outside of provided bounds")
    xk = _strictly_feasible(start, lb, ub, 1e-10)
    f = _residual(xk, x, y)
    if not np.all(np.isfinite(f)):
        raise ValueError("Residuals are not finite in the initial point.")
    jac = _jacobian(xk, x)
    nfev = 1
    cost = 0.5 * _dot(f, f)
    g = _matvec(jac.T, f)
    v, dv = _scaling_vector(xk, g, lb, ub)
    delta = _norm(xk / v ** 0.5)
    if delta == 0:
        delta = 1.0
    f_aug = np.zeros(m + n)
    j_aug = np.zeros((m + n, n))
    alpha = 0.0
    status = _NOT_DONE
    x_new = xk
    f_new = f
    cost_new = cost
    while True:
        v, dv = _scaling_vector(xk, g, lb, ub)
        g_norm = np.abs(g * v).max()
        if g_norm < _TOL:
            status = 1
        if status != _NOT_DONE or nfev == max_nfev:
            break
        d = v ** 0.5
        diag_h = g * dv
        g_h = d * g
        f_aug[:m] = f
        for i in range(m):
            for j in range(n):
                j_aug[i, j] = jac[i, j] * d[j]
        for j in range(n):
            for i in range(n):
                j_aug[m + i, j] = diag_h[j] ** 0.5 if i == j else 0.0
        jh = j_aug[:m].copy()
        s, vmat, uf = _thin_svd_projection(j_aug, f_aug)
        theta = max(0.995, 1 - g_norm)
        actual_reduction = -1.0
        while actual_reduction <= 0 and nfev < max_nfev:
            p_h, alpha = _solve_trust_region(n, m, uf, s, vmat, delta, alpha)
            p = d * p_h
            step, step_h, predicted = _select_step(xk, jh, diag_h, g_h, p, p_h, d, delta,
                                                   lb, ub, theta)
            x_new = _strictly_feasible(xk + step, lb, ub, 0.0)
            f_new = _residual(x_new, x, y)
            nfev += 1
            step_h_norm = _norm(step_h)
            if not np.all(np.isfinite(f_new)):
                delta = 0.25 * step_h_norm
                continue
            cost_new = 0.5 * _dot(f_new, f_new)
            actual_reduction = cost - cost_new
            # update_tr_radius
            if predicted > 0:
                ratio = actual_reduction / predicted
            elif predicted == 0 and actual_reduction == 0:
                ratio = 1.0
            else:
                ratio = 0.0
            delta_new = delta
            if ratio < 0.25:
                delta_new = 0.25 * step_h_norm
            elif ratio > 0.75 and step_h_norm > 0.95 * delta:
                delta_new = 2.0 * delta
            # check_termination
            step_norm = _norm(step)
            ftol_ok = actual_reduction < _TOL * cost and ratio > 0.25
            xtol_ok = step_norm < _TOL * (_TOL + _norm(xk))
            if ftol_ok and xtol_ok:
                status = 4
            elif ftol_ok:
                status = 2
            elif xtol_ok:
                status = 3
            if status != _NOT_DONE:
                break
            alpha *= delta / delta_new
            delta = delta_new
        if actual_reduction > 0:
            xk = x_new
            f = f_new
            cost = cost_new
            jac = _jacobian(xk, x)
            g = _matvec(jac.T, f)
    if status == _NOT_DONE:
        status = 0
    return xk, status, nfev


def least_squares_reference(x: np.ndarray, y: np.ndarray, start: np.ndarray, lb: np.ndarray,
                            ub: np.ndarray, **kwargs) -> OptimizeResult:
    """The same fit by ``scipy.optimize.least_squares`` itself (keyword arguments go to
    it): the reference :func:`fit_elastic_contour` is checked and timed against."""

    def residual(p: np.ndarray) -> np.ndarray:
        a, k, t0 = p
        return a * np.tanh(k * np.maximum(0.0, x - t0) / a) - y

    def jacobian(p: np.ndarray) -> np.ndarray:
        a, k, t0 = p
        u = np.maximum(0.0, x - t0)
        z = k * u / a
        th = np.tanh(z)
        sech2 = 1.0 - th * th
        return np.column_stack([th - z * sech2, u * sech2, -k * sech2 * (x > t0)])

    return least_squares(residual, start, jac=jacobian, bounds=(lb, ub), **kwargs)
