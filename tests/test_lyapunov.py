"""Ultimate bounds of Theorem 1 (eqs. 38, 40, 41) evaluated on a run.

Sigma and W come from the network's ideal weights for the true coupling,
not from what the network did, so a run can be outside the bounds: one
converged run is inside, one limit-cycling run is outside.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mmnn.analysis import lyapunov_check
from mmnn.analysis.lyapunov import ideal_weights
from mmnn.errors import InvalidParameter
from mmnn.experiments import load_scenario, run_scenario
from mmnn.experiments.sweep import patched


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


def test_estimates_come_from_the_ideal_weights(result):
    """W = ||w*|| and Sigma = max |r - phi^T w*|, w* the best weights for r.

    w* is the smallest-norm least-squares fit of the true coupling on the
    recorded activations over the window, recomputed here; it does not
    depend on the weights the network reached.
    """
    log = result.log
    mask = log.window(3.0, 6.0)
    phi = result.activations[mask]
    w_star, *_ = np.linalg.lstsq(phi, result.coupling[mask], rcond=1e-6)
    np.testing.assert_allclose(ideal_weights(phi, result.coupling[mask]), w_star)
    for k, check in enumerate(result.lyapunov):
        assert check.W == pytest.approx(np.linalg.norm(w_star[:, k]), rel=1e-12)
        residual = result.coupling[mask, k] - phi @ w_star[:, k]
        assert check.Sigma == pytest.approx(np.max(np.abs(residual)), rel=1e-12)
        assert check.max_error == pytest.approx(np.max(np.abs(log.error[mask, k])))
        reached = np.linalg.norm(log.weights[:, :, k], axis=1).max()
        assert check.W != pytest.approx(reached, rel=1e-3)  # not the weights it ran


def test_converged_run_stays_inside_the_bounds(result):
    """The paper's network on A, converged, satisfies (38), (40) and (41).

    Its coupling is a function of its inputs (Sigma ~ 1e-5 m/s^2 against a
    coupling of 0.24 m/s^2) and it has converged near w*.
    """
    for check in result.lyapunov:
        assert check.inside_38 and check.inside_41 and check.inside_40, check


def test_limit_cycling_run_is_outside_the_bounds():
    """Use-then-update at Gamma = 1e4 limit-cycles (admissible: 8.2e3): outside.

    The one-step delay in the adaptation loop puts the gain past its limit;
    the leakage holds the weights in a limit cycle whose e_v is far beyond
    what the ideal weights' residual allows, and (38) fails on both axes.
    """
    scenario = patched(
        load_scenario("paper_a"),
        {
            "duration": 6.0,
            "metrics_window": [3.0, 6.0],
            "decoupler.rbf.order": "use_then_update",
        },
    )
    checks = run_scenario(scenario, baseline=False).lyapunov
    assert checks and not any(check.inside_38 for check in checks), checks


def test_gains_outside_assumption_3_are_refused(result):
    """Lambda must be a root of lam^2 - kd lam + kp: lam = 10 gives no Q."""
    with pytest.raises(InvalidParameter, match="Assumption 3"):
        lyapunov_check(
            result.log,
            result.coupling,
            400.0,
            40.0,
            10.0,
            0.1,
            1e4,
            (3.0, 6.0),
            result.activations,
        )


def test_without_leakage_the_weight_bound_does_not_apply(result):
    """Without leakage eq. (40) does not apply: its bound and verdict are None."""
    checks = lyapunov_check(
        result.log,
        result.coupling,
        400.0,
        40.0,
        20.0,
        0.0,
        1e4,
        (3.0, 6.0),
        result.activations,
    )
    for check in checks:
        assert check.bound_40 is None and check.inside_40 is None
        assert check.bound_level_set is None
        assert check.to_dict()["inside_40"] is None
