"""Ultimate bounds of Theorem 1 (eqs. 38, 40, 41) evaluated on a run."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mmnn.analysis import lyapunov_check
from mmnn.errors import InvalidParameter
from mmnn.experiments import load_scenario, run_scenario


@pytest.fixture(scope="module")
def result():
    """Experiment A, 6 s, the paper's network (sigma = 0.1): a converged run."""
    scenario = dataclasses.replace(
        load_scenario("paper_a"), duration=6.0, metrics_window=(3.0, 6.0)
    )
    return run_scenario(scenario, baseline=False)


def test_bounds_follow_the_formulas(result):
    """The bounds are eqs. (38), (40), (41) and the level set, from Sigma and W."""
    for check in result.lyapunov:
        assert check.Q == 20.0 and check.lam == 20.0 and check.sigma == 0.1
        b38 = (check.sigma * check.W**2 / 4 + check.Sigma) / check.Q
        assert check.bound_38 == pytest.approx(b38, rel=1e-12)
        b40 = check.W / 2 + math.sqrt(check.W**2 / 4 + check.Sigma / check.sigma)
        assert check.bound_40 == pytest.approx(b40, rel=1e-12)
        assert check.bound_41 == pytest.approx(b38 / 20.0, rel=1e-12)
        level = math.sqrt(b38**2 + b40**2 / check.gain)
        assert check.bound_level_set == pytest.approx(level, rel=1e-12)


def test_estimates_come_from_the_run(result):
    """Sigma is the largest |r - NN| and W the largest weight norm, per axis."""
    log = result.log
    mask = log.window(3.0, 6.0)
    for k, check in enumerate(result.lyapunov):
        sigma = np.max(np.abs(result.coupling[mask, k] - log.correction[mask, k]))
        assert check.Sigma == pytest.approx(sigma, rel=1e-12)
        w = np.max(np.linalg.norm(log.weights[:, :, k], axis=1))
        assert check.W == pytest.approx(w, rel=1e-12)
        assert check.max_error == pytest.approx(np.max(np.abs(log.error[mask, k])))


def test_converged_run_stays_inside_the_bounds(result):
    """After convergence the run satisfies (38), (40) and (41) on both axes.

    With de_v/dt = -Q e_v + (r - NN) exactly, |e_v| <= Sigma / Q once the
    initial transient has decayed (exp(-20 * 3) here), so (38) and (41) must
    hold; (40) holds with the smallest-norm ideal weights.
    """
    for check in result.lyapunov:
        assert check.inside_38 and check.inside_41 and check.inside_40, check


def test_gains_outside_assumption_3_are_refused(result):
    """Lambda must be a root of lam^2 - kd lam + kp: lam = 10 gives no Q."""
    with pytest.raises(InvalidParameter, match="Assumption 3"):
        lyapunov_check(
            result.log, result.coupling, 400.0, 40.0, 10.0, 0.1, 1e4, (3.0, 6.0)
        )


def test_without_leakage_the_weight_bound_is_infinite(result):
    """Without leakage (sigma = 0) eq. (40) gives no bound on the weights."""
    checks = lyapunov_check(
        result.log, result.coupling, 400.0, 40.0, 20.0, 0.0, 1e4, (3.0, 6.0)
    )
    assert all(math.isinf(c.bound_40) for c in checks)
    assert all(not c.inside_40 for c in checks)
