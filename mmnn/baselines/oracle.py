r"""The model-based reference decoupler: cancels the true coupling.

Unlike every decoupler, the oracle is handed the true plant. It computes the
coupling residual :math:`r` (:meth:`mmnn.MacroMiniModel.coupling_residual`)
at the measured state, with the macro's acceleration taken from the
encoders as the backward difference of the measured macro velocity (the
previous step's mean acceleration). That one-step-old acceleration is all a
causal controller can have, so the oracle is a reference, not an upper
bound: an adaptive network that learns the periodic part of the coupling,
or integral action that removes the slow part, can beat it.
"""

from __future__ import annotations

import numpy as np

from .._validation import positive
from ..errors import ConfigurationError
from ..interfaces import Plant, PlantSnapshot, TaskErrors
from ..sensors import Measurement


class OracleDecoupler:
    """Cancels the true task-space coupling (privileged).

    Args:
        task_dim: task dimension m.
        dt: control period [s], for the acceleration estimate.

    Attributes:
        weights: None (it learns nothing).
    """

    weights = None

    def __init__(self, task_dim: int, dt: float):
        self.task_dim = int(task_dim)
        self.dt = positive(dt, "dt")
        self._plant: Plant | None = None
        self.reset()

    def reset(self) -> None:
        """Forget the previous macro velocity."""
        self._v_macro_prev: np.ndarray | None = None

    def observe_plant(self, plant: Plant, snapshot: PlantSnapshot) -> None:
        """Take the true plant (its state is not used: the oracle is causal)."""
        self._plant = plant

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        """The true coupling at the measured state, (m,) [m/s^2]."""
        if self._plant is None:
            raise ConfigurationError(
                "OracleDecoupler needs the true plant: pass it to the Simulator "
                "as one of its observers"
            )
        meas = measurement
        if self._v_macro_prev is None:
            a_macro = np.zeros_like(meas.v_macro)
        else:
            a_macro = (meas.v_macro - self._v_macro_prev) / self.dt
        self._v_macro_prev = meas.v_macro
        return self._plant.coupling_residual(meas.q, meas.v, a_macro).total
