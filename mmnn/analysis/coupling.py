"""The true task-space coupling along a recorded run."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import ShapeMismatch
from ..model import MacroMiniModel
from ..simulation import SimulationLog


def full_states(
    model: MacroMiniModel, log: SimulationLog, passive: Sequence[str] = ()
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every joint's q, v and a along the log, in ``model``'s order.

    The log speaks of the actuated joints; a flexible plant's passive joints
    come from its ``deflection``, ``deflection_rate`` and
    ``deflection_accel`` columns.

    Returns:
        ``(q, v, a)``, each (steps, model.nv).

    Raises:
        ShapeMismatch: the log's joints and ``passive`` do not make up the
            model's joints.
    """
    if log.q.shape[1] + len(passive) != model.nv:
        raise ShapeMismatch(
            "logged joints + passive joints",
            (model.nv,),
            (log.q.shape[1] + len(passive),),
        )
    if not passive:
        return log.q, log.v, log.a
    pas = [model.joint_index(name) for name in passive]
    act = [i for i in range(model.nv) if i not in pas]
    out = []
    for actuated, hidden in (
        (log.q, log.deflection),
        (log.v, log.deflection_rate),
        (log.a, log.deflection_accel),
    ):
        full = np.empty((log.steps, model.nv))
        full[:, act], full[:, pas] = actuated, hidden
        out.append(full)
    return tuple(out)


def coupling_series(
    model: MacroMiniModel, log: SimulationLog, passive: Sequence[str] = ()
) -> np.ndarray:
    r"""True coupling residual :math:`r(t_k)` at every logged step, (steps, m).

    Uses the logged true state and the plant's acceleration at the start of
    each step, so that :math:`\ddot x(t_k) = a_{des} + NN - r(t_k)` holds
    exactly (see :meth:`MacroMiniModel.coupling_residual`). This is what an
    ideal decoupler's output NN would be.

    Args:
        model: the true model the run integrated (the plant's).
        log: the run.
        passive: the plant's passive joints (a flexible macro), counted
            with the macro: their motion is part of what shakes the mini.
    """
    return coupling_and_flange_series(model, log, passive)[0]


def coupling_and_flange_series(
    model: MacroMiniModel, log: SimulationLog, passive: Sequence[str] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`coupling_series` and the flange position at every step, (steps, 3) [m].

    One pass of Pinocchio per step for both
    (:meth:`MacroMiniModel.coupling_and_flange_rows`).
    """
    q, v, a = full_states(model, log, passive)
    if log.steps == 0:
        return np.empty((0, model.task_dim)), np.empty((0, 3))
    return model.coupling_and_flange_rows(q, v, a[:, : model.n_macro])
