"""Small dense linear algebra for the control loop (2x2 fast path).

The mini's task Jacobian is 2x2 for the paper's arm; numpy's LAPACK calls
cost microseconds of overhead there, so the 2x2 case is solved in closed
form on Python floats.
"""

from __future__ import annotations

import math

import numpy as np


def condition_number(jac: np.ndarray) -> float:
    """2-norm condition number sigma_max / sigma_min of a (m, n) matrix, m <= n.

    Returns ``inf`` for a rank-deficient matrix.
    """
    if jac.shape == (2, 2):
        (a, b), (c, d) = jac.tolist()
        return _condition_2x2(a, b, c, d)
    sigma = np.linalg.svd(jac, compute_uv=False)
    return math.inf if sigma[-1] == 0.0 else float(sigma[0] / sigma[-1])


def _condition_2x2(a: float, b: float, c: float, d: float) -> float:
    det = abs(a * d - b * c)
    if det == 0.0:
        return math.inf
    # s_max^2 = (F^2 + sqrt(F^4 - 4 det^2)) / 2 and s_max s_min = |det|,
    # so s_max / s_min = s_max^2 / |det|, free of cancellation.
    frob2 = a * a + b * b + c * c + d * d
    s_max2 = 0.5 * (frob2 + math.sqrt(max(frob2 * frob2 - 4.0 * det * det, 0.0)))
    return s_max2 / det


def solve_square(jac: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, float]:
    """Solve ``jac @ x = rhs`` for square ``jac``; also return cond(jac).

    The caller checks the condition number before trusting ``x``; for a
    singular 2x2 matrix ``x`` is returned as NaN.
    """
    if jac.shape == (2, 2):
        (a, b), (c, d) = jac.tolist()
        cond = _condition_2x2(a, b, c, d)
        det = a * d - b * c
        if det == 0.0:
            return np.full(2, np.nan), cond
        r0, r1 = rhs.tolist()
        return np.array([(d * r0 - b * r1) / det, (a * r1 - c * r0) / det]), cond
    cond = condition_number(jac)
    if not math.isfinite(cond):
        return np.full(jac.shape[0], np.nan), cond
    return np.linalg.solve(jac, rhs), cond
