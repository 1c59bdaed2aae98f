"""The true task-space coupling along a recorded run."""

from __future__ import annotations

import numpy as np

from ..model import MacroMiniModel
from ..simulation import SimulationLog


def coupling_series(model: MacroMiniModel, log: SimulationLog) -> np.ndarray:
    r"""True coupling residual :math:`r(t_k)` at every logged step, (steps, m).

    Uses the logged true state and the plant's acceleration at the start of
    each step, so that :math:`\ddot x(t_k) = a_{des} + NN - r(t_k)` holds
    exactly (see :meth:`MacroMiniModel.coupling_residual`). This is what an
    ideal decoupler's output NN would be.
    """
    nm = model.n_macro
    out = np.empty((log.steps, model.task_dim))
    for k in range(log.steps):
        out[k] = model.coupling_residual_unchecked(
            log.q[k], log.v[k], log.a[k, :nm]
        ).total
    return out
