"""The control loop's small linear algebra (:mod:`mmnn.controllers._kernels`).

The compiled solve and condition number against numpy's LAPACK, on seeded
random square matrices of the sizes a mini's task Jacobian has, including
badly conditioned ones. Tolerances: the solve is backward stable (residual
a few eps relative); the condition number from one-sided Jacobi has relative
accuracy ~eps * cond on the smallest singular value, and so has LAPACK's,
so the two agree to ~1e-15 * cond.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mmnn.controllers._kernels import condition_number, singular_values, solve_square

EPS = np.finfo(float).eps


def matrices(n: int, seed: int):
    """Seeded (n, n) matrices, every third one with cond in [10, 1e9]."""
    rng = np.random.default_rng(seed)
    for k in range(150):
        a = rng.normal(size=(n, n))
        if k % 3 == 0:
            u, s, vt = np.linalg.svd(a)
            s[-1] = s[0] * 10.0 ** rng.uniform(-9.0, -1.0)
            a = u @ np.diag(s) @ vt
        yield a, rng.normal(size=n)


@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_solve_is_backward_stable_and_cond_matches_lapack(n):
    for a, b in matrices(n, seed=n):
        x = np.empty(n)
        cond = solve_square(a, b, x)
        residual = np.linalg.norm(a @ x - b)
        assert residual <= 50 * EPS * np.linalg.norm(a, 2) * np.linalg.norm(x)
        reference = np.linalg.cond(a)
        assert abs(cond - reference) <= 1e-15 * reference * reference + 1e-13 * cond


@pytest.mark.parametrize("n", [3, 4])
def test_singular_values_match_lapack(n):
    for a, _ in matrices(n, seed=10 + n):
        s = singular_values(a)
        ref = np.linalg.svd(a, compute_uv=False)
        np.testing.assert_allclose(s, ref, rtol=0, atol=50 * EPS * ref[0])


@pytest.mark.parametrize("n", [2, 3])
def test_singular_matrix_gives_inf_condition_and_nan_solution(n):
    a = np.ones((n, n))
    x = np.empty(n)
    assert math.isinf(solve_square(a, np.ones(n), x))
    assert np.all(np.isnan(x))
    assert math.isinf(condition_number(a))
