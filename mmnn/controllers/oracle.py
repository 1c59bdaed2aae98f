r"""The model-based reference decoupler: cancels the true coupling.

Unlike every other controller, the oracle is handed the *full* model. It
computes the coupling residual :math:`r` of
:meth:`mmnn.MacroMiniModel.coupling_residual` at the measured state, with the
macro's acceleration taken from the encoders as the backward difference of
the measured macro velocity (the previous step's mean acceleration). That
one-step-old acceleration is all a causal controller can have, so the oracle
is a reference, not an upper bound: an adaptive network that learns the
periodic part of the coupling, or integral action that removes the slow
part, can beat it.
"""

from __future__ import annotations

import numpy as np

from .._validation import positive
from ..model import MacroMiniModel
from ..sensors import Measurement


class OracleDecoupler:
    """Cancels the true task-space coupling with the full model.

    Args:
        model: the full macro-mini model (what no real mini knows).
        dt: control period [s], for the acceleration estimate.
    """

    def __init__(self, model: MacroMiniModel, dt: float):
        self.model = model
        self.task_dim = model.task_dim
        self.dt = positive(dt, "dt")
        self.reset()

    def reset(self) -> None:
        """Forget the previous macro velocity."""
        self._v_macro_prev: np.ndarray | None = None

    def compute_correction(
        self, measurement: Measurement, x_r: np.ndarray, filtered_error: np.ndarray
    ) -> np.ndarray:
        """The true coupling at the measured state, (m,) [m/s^2]."""
        meas = measurement
        if self._v_macro_prev is None:
            a_macro = np.zeros_like(meas.v_macro)
        else:
            a_macro = (meas.v_macro - self._v_macro_prev) / self.dt
        self._v_macro_prev = meas.v_macro
        return self.model.coupling_residual_unchecked(meas.q, meas.v, a_macro).total
