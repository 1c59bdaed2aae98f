"""The cell's initial posture, away from the singularities (see :mod:`.`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import CellError, InvalidParameter
from .request import MINI_POSTURES, POSTURE_CANDIDATES, POSTURE_SEED, is_shipped


@dataclass(frozen=True)
class Posture:
    """A cell's initial posture and how well placed it is.

    Attributes:
        q: every joint's angle, macro then mini [rad].
        manipulability: the macro's at the flange (dimensionless; see
            :func:`posture_scores`).
        mini_sigma_min: the smallest singular value of the mini's task
            Jacobian [m/rad].
        tip_distance: the tip's distance from the vertical through the first
            macro joint, as a fraction of the macro's reach.
        tip_height: the tip's height above the root link, as a fraction of
            the macro's reach.
        searched: True when the rule chose it, False when it was given.
    """

    q: np.ndarray
    manipulability: float
    mini_sigma_min: float
    tip_distance: float
    tip_height: float
    searched: bool


def _ranges(model, indices) -> tuple[np.ndarray, np.ndarray]:
    """The middle 80 % of each joint's range, within +-pi."""
    lower = np.maximum(model.lower_limits[indices], -np.pi)
    upper = np.minimum(model.upper_limits[indices], np.pi)
    span = upper - lower
    return lower + 0.1 * span, upper - 0.1 * span


def flange_jacobian(model, q: np.ndarray, step: float = 1e-6) -> np.ndarray:
    """The flange's world Jacobian w.r.t. the macro joints, (6, n) (linear first).

    By central differences of the flange frame's placement (the frame at
    the mini's first joint, carried by the macro).
    """
    n = model.n_macro
    out = np.empty((6, n))
    for j in range(n):
        plus, minus = q.copy(), q.copy()
        plus[j] += step
        minus[j] -= step
        r_plus, p_plus = model.frame_placement(plus, model.mini_base_frame)
        r_minus, p_minus = model.frame_placement(minus, model.mini_base_frame)
        out[:3, j] = (p_plus - p_minus) / (2 * step)
        skew = r_plus @ r_minus.T
        out[3:, j] = (
            0.5
            * np.array(
                [
                    skew[2, 1] - skew[1, 2],
                    skew[0, 2] - skew[2, 0],
                    skew[1, 0] - skew[0, 1],
                ]
            )
            / (2 * step)
        )
    return out


def _up(model) -> np.ndarray:
    """The world's up direction (against gravity; +z without gravity)."""
    gravity = model.gravity
    norm = np.linalg.norm(gravity)
    return -gravity / norm if norm > 0 else np.array([0.0, 0.0, 1.0])


def posture_scores(model, q: np.ndarray, reach: float) -> dict:
    """The posture rule's figures at ``q`` (see the module's rules).

    Args:
        model: the composed cell.
        q: every joint's angle [rad].
        reach: the macro's reach L [m] (:attr:`MacroStructure.reach`).

    Returns:
        ``manipulability`` (the geometric mean of the singular values of the
        flange Jacobian, linear rows over L), ``mini_sigma_min`` [m/rad],
        ``tip_distance`` (from the vertical through the root link's origin),
        ``tip_height`` and ``flange_height`` (above that origin), in L.
    """
    jac = flange_jacobian(model, q)
    jac[:3] /= reach
    sigma = np.linalg.svd(jac, compute_uv=False)[: min(6, model.n_macro)]
    manipulability = float(np.exp(np.mean(np.log(np.maximum(sigma, 1e-300)))))
    mini = np.linalg.svd(
        model.task_jacobian(q)[:, model.n_macro :], compute_uv=False
    ).min()
    up = _up(model)
    tip = model.task_position(q)
    flange = model.flange_position(q)
    horizontal = tip - np.dot(tip, up) * up
    return {
        "manipulability": manipulability,
        "mini_sigma_min": float(mini),
        "tip_distance": float(np.linalg.norm(horizontal) / reach),
        "tip_height": float(np.dot(tip, up) / reach),
        "flange_height": float(np.dot(flange, up) / reach),
    }


def choose_mini_posture(model, mini: str) -> np.ndarray:
    """The mini's initial angles [rad] (see the module's rules).

    The shipped mini's posture from :data:`MINI_POSTURES`; another mini's by
    the search: the largest smallest singular value of its task Jacobian
    among the candidates whose tip is at least 70 % of the farthest
    candidate's distance from the mini's base (not folded).

    Raises:
        CellError: no candidate (then give every angle with --q0).
    """
    key = Path(str(mini)).name
    if key in MINI_POSTURES and is_shipped(mini):
        values = np.array(MINI_POSTURES[key], dtype=float)
        if values.size == model.n_mini:
            return values
    n = model.n_macro
    lower, upper = _ranges(model, np.arange(n, model.nv))
    rng = np.random.default_rng(POSTURE_SEED)
    q = np.zeros(model.nq)
    candidates = rng.uniform(lower, upper, (POSTURE_CANDIDATES, model.n_mini))
    distance, score = np.empty(len(candidates)), np.empty(len(candidates))
    for k, angles in enumerate(candidates):
        q[n:] = angles
        base = model.frame_placement(q, model.mini_base_frame)[1]
        distance[k] = np.linalg.norm(model.task_position(q) - base)
        score[k] = np.linalg.svd(model.task_jacobian(q)[:, n:], compute_uv=False).min()
    score[distance < 0.7 * distance.max()] = -np.inf
    if not np.isfinite(score.max()) or score.max() <= 0.0:
        raise CellError(
            f"no posture of the mini {mini} is away from its singularities; give "
            "every joint's angle with --q0 (macro then mini)"
        )
    return np.round(candidates[int(np.argmax(score))], 4)


def choose_posture(model, mini: str, reach: float) -> Posture:
    """The cell's q0 by the posture rule (see the module's rules).

    Raises:
        CellError: no candidate meets the rule's bounds (then give --q0).
    """
    n = model.n_macro
    q_mini = choose_mini_posture(model, mini)
    lower, upper = _ranges(model, np.arange(n))
    rng = np.random.default_rng(POSTURE_SEED)
    best, best_score = None, -np.inf
    q = np.zeros(model.nq)
    q[n:] = q_mini
    for _ in range(POSTURE_CANDIDATES):
        q[:n] = rng.uniform(lower, upper)
        scores = posture_scores(model, q, reach)
        if (
            scores["tip_distance"] < 0.25
            or scores["tip_height"] < 0.05
            or scores["flange_height"] < 0.05
        ):
            continue
        if scores["manipulability"] > best_score:
            best, best_score = q.copy(), scores["manipulability"]
    if best is None:
        raise CellError(
            f"no posture of {POSTURE_CANDIDATES} candidates keeps the tip a quarter "
            "of the macro's reach from its base axis and above its root link; "
            "give one with --q0"
        )
    return _posture(model, np.round(best, 4), reach, searched=True)


def _posture(model, q: np.ndarray, reach: float, searched: bool) -> Posture:
    """A posture and its scores (:func:`posture_scores`) at ``q``."""
    scores = posture_scores(model, q, reach)
    return Posture(
        q,
        scores["manipulability"],
        scores["mini_sigma_min"],
        scores["tip_distance"],
        scores["tip_height"],
        searched,
    )


def given_posture(model, mini: str, q0: Sequence[float], reach: float) -> Posture:
    """``--q0`` as a posture: the macro's angles (the mini's by the rule) or all.

    Raises:
        InvalidParameter: a wrong count, or an angle outside its joint's
            limits (named).
    """
    values = np.asarray(q0, dtype=float)
    n = model.n_macro
    if values.size == n:
        values = np.concatenate([values, choose_mini_posture(model, mini)])
    elif values.size != model.nq:
        raise InvalidParameter(
            "--q0",
            list(q0),
            f"give the {n} macro angles, or all {model.nq} (macro then mini) [rad]",
        )
    for name, value, low, high in zip(
        model.joint_names, values, model.lower_limits, model.upper_limits, strict=True
    ):
        if not low - 1e-12 <= value <= high + 1e-12:
            raise InvalidParameter(
                "--q0", list(q0), f"{name} = {value:g} is outside [{low:g}, {high:g}]"
            )
    return _posture(model, np.array(values), reach, searched=False)
