"""Small dense linear algebra for the control loop, as compiled kernels.

The mini's task Jacobian is 2x2 (the paper's arm) or 3x3 (a spatial mini);
LAPACK's call overhead costs microseconds at that size, so square systems
are solved here: the 2x2 case in closed form, larger ones by Gaussian
elimination with partial pivoting, the condition number from singular
values by one-sided (Hestenes) Jacobi rotations, which keep high relative
accuracy on the small singular values.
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
