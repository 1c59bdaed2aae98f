"""Compiled arithmetic of the controllers: eqs. (6), (13)-(14), (17).

The controller classes (:mod:`.mini`, :mod:`.macro`) hold the knowledge and
the checks; the per-step arithmetic on their small vectors runs here. The
kernels share one module because numba checks a cached kernel against its
own file only: a kernel calling a kernel of another module would keep
running the old callee after an edit.

Small dense linear algebra: the mini's task Jacobian is 2x2 (the paper's
arm) or 3x3 (a spatial mini); LAPACK's call overhead costs microseconds at
that size, so square systems are solved here: the 2x2 case in closed form,
larger ones by Gaussian elimination with partial pivoting, the condition
number from singular values by one-sided (Hestenes) Jacobi rotations, which
keep high relative accuracy on the small singular values.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel


@kernel
def condition_2x2(a, b, c, d):  # pragma: no cover - compiled
    """2-norm condition number of ``[[a, b], [c, d]]``; ``inf`` if singular."""
    det = abs(a * d - b * c)
    if det == 0.0:
        return math.inf
    # s_max^2 = (F^2 + sqrt(F^4 - 4 det^2)) / 2 and s_max s_min = |det|,
    # so s_max / s_min = s_max^2 / |det|, free of cancellation.
    frob2 = a * a + b * b + c * c + d * d
    s_max2 = 0.5 * (frob2 + math.sqrt(max(frob2 * frob2 - 4.0 * det * det, 0.0)))
    return s_max2 / det


@kernel
def singular_values(a):  # pragma: no cover - compiled
    """Singular values of a (m, n) matrix with m >= n, largest first.

    One-sided Jacobi: rotate column pairs until all are orthogonal to
    machine precision; the singular values are then the column norms.
    """
    m, n = a.shape
    u = a.copy()
    for _ in range(60):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for i in range(m):
                    alpha += u[i, p] * u[i, p]
                    beta += u[i, q] * u[i, q]
                    gamma += u[i, p] * u[i, q]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                root = math.sqrt(1.0 + zeta * zeta)
                t = math.copysign(1.0, zeta) / (abs(zeta) + root)
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for i in range(m):
                    up = u[i, p]
                    uq = u[i, q]
                    u[i, p] = c * up - s * uq
                    u[i, q] = s * up + c * uq
        if not rotated:
            break
    sigma = np.empty(n)
    for j in range(n):
        total = 0.0
        for i in range(m):
            total += u[i, j] * u[i, j]
        sigma[j] = math.sqrt(total)
    return -np.sort(-sigma)


@kernel
def condition_number(jac):  # pragma: no cover - compiled
    """2-norm condition number of a square matrix; ``inf`` if singular."""
    if jac.shape[0] == 2 and jac.shape[1] == 2:
        return condition_2x2(jac[0, 0], jac[0, 1], jac[1, 0], jac[1, 1])
    sigma = singular_values(jac)
    if sigma[-1] == 0.0:
        return math.inf
    return sigma[0] / sigma[-1]


@kernel
def solve_square(jac, rhs, out):  # pragma: no cover - compiled
    """Solve ``jac @ out = rhs`` for square ``jac``, in place; return cond(jac).

    The caller checks the condition number before trusting ``out``; for a
    singular matrix ``out`` is NaN.
    """
    n = rhs.size
    cond = condition_number(jac)
    if not math.isfinite(cond):
        out[:] = np.nan
        return cond
    if n == 2:
        a, b, c, d = jac[0, 0], jac[0, 1], jac[1, 0], jac[1, 1]
        det = a * d - b * c
        out[0] = (d * rhs[0] - b * rhs[1]) / det
        out[1] = (a * rhs[1] - c * rhs[0]) / det
        return cond
    lu = jac.copy()
    x = rhs.copy()
    for k in range(n):  # elimination with partial pivoting
        pivot = k
        for i in range(k + 1, n):
            if abs(lu[i, k]) > abs(lu[pivot, k]):
                pivot = i
        if pivot != k:
            for j in range(n):
                lu[k, j], lu[pivot, j] = lu[pivot, j], lu[k, j]
            x[k], x[pivot] = x[pivot], x[k]
        for i in range(k + 1, n):
            f = lu[i, k] / lu[k, k]
            for j in range(k, n):
                lu[i, j] -= f * lu[k, j]
            x[i] -= f * x[k]
    for k in range(n - 1, -1, -1):  # back substitution
        total = x[k]
        for j in range(k + 1, n):
            total -= lu[k, j] * out[j]
        out[k] = total / lu[k, k]
    return cond


@kernel
def task_errors(x_r, xd_r, x, xd, lam, errors):  # pragma: no cover - compiled
    r"""Task errors into the rows of ``errors`` (3, m), in place (eqs. 13-14).

    Rows: :math:`e = x_r - x` [m], :math:`\dot e = \dot x_r - \dot x` [m/s]
    and the filtered error :math:`e_v = \dot e + \lambda e` [m/s].
    """
    for k in range(x.size):
        e = x_r[k] - x[k]
        e_dot = xd_r[k] - xd[k]
        errors[0, k] = e
        errors[1, k] = e_dot
        errors[2, k] = e_dot + lam[k] * e


@kernel
def square_task_torque(
    mass, nle, jac, jdv, xdd_r, gains, errors, correction, tau
):  # pragma: no cover - compiled
    r"""Eq. (17) for a square task Jacobian: ``tau`` in place; returns cond(J).

    .. math::

        \ddot x^* = \ddot x_r + K_d\dot e + K_p e - \dot J\dot\theta + NN,
        \qquad \tau = \tilde M_{22} J^{-1}\ddot x^* + \tilde C

    Args:
        mass: (n, n) mini inertia block [kg m^2].
        nle: (n,) :math:`\tilde C` [N m].
        jac: (n, n) task Jacobian [m/rad].
        jdv: (n,) :math:`\dot J\dot\theta` [m/s^2].
        xdd_r: (n,) reference acceleration [m/s^2].
        gains: (2, n) rows :math:`K_p` [1/s^2] and :math:`K_d` [1/s].
        errors: (3, n) from :func:`task_errors`.
        correction: (n,) NN [m/s^2].
        tau: (n,) output torque [N m]; NaN if J is singular.
    """
    n = tau.size
    task_accel = np.empty(n)
    for k in range(n):
        task_accel[k] = (
            xdd_r[k]
            + gains[1, k] * errors[1, k]
            + gains[0, k] * errors[0, k]
            - jdv[k]
            + correction[k]
        )
    joint_accel = np.empty(n)
    cond = solve_square(jac, task_accel, joint_accel)
    for i in range(n):
        total = 0.0
        for j in range(n):
            total += mass[i, j] * joint_accel[j]
        tau[i] = total + nle[i]
    return cond


@kernel
def pd_torque(q_r, v_r, stiffness, damping, q, v, offset):  # pragma: no cover
    """Joint PD torque ``S (q_r - q) + D (v_r - v) + offset``, a new (n,) array.

    The macro's joint laws: eq. (6) holding a set-point (S = M kp, D = M kd,
    v_r = 0) and the PD + gravity controller (S = diag kp, D = diag kd).

    Args:
        q_r: (n,) reference position [rad].
        v_r: (n,) reference velocity [rad/s].
        stiffness: (n, n) S [N m/rad].
        damping: (n, n) D [N m s/rad].
        q: (n,) joint readings [rad].
        v: (n,) joint velocity readings [rad/s].
        offset: (n,) added torque (gravity compensation, or zeros) [N m].
    """
    n = q.size
    tau = np.empty(n)
    for i in range(n):
        total = 0.0
        for j in range(n):
            total += stiffness[i, j] * (q_r[j] - q[j])
        for j in range(n):
            total += damping[i, j] * (v_r[j] - v[j])
        tau[i] = total + offset[i]
    return tau
