r"""The model-based reference decoupler: cancels the true coupling.

Unlike every decoupler, the oracle is handed the true plant. It computes the
coupling residual :math:`r` (:meth:`mmnn.MacroMiniModel.coupling_residual`)
at the measured state, with the macro's acceleration taken from the
encoders as the backward difference of the measured macro velocity (the
previous step's mean acceleration). That one-step-old acceleration is all a
causal controller can have, so the oracle is a reference, not an upper
bound: an adaptive network that learns the periodic part of the coupling,
or integral action that removes the slow part, can beat it.

It runs the mini's own :class:`mmnn.Controller` (the same processing of the
readings and the same law, eq. 17) with the true coupling as NN; it lives
here, on the simulator's side of the knowledge boundary.
"""

from __future__ import annotations

import numpy as np

from ..controllers import Controller
from ..errors import ConfigurationError
from ..interfaces import PlantSnapshot, PlantTruth
from ..signals import Readings
from .reference import PrivilegedReference


class OracleDecoupler(PrivilegedReference):
    """The mini's controller with the true coupling as its NN (privileged).

    Args:
        controller: the mini's controller (its decoupler is not used).
        dt: control period [s], for the acceleration estimate.
    """

    env_fields = ("_v_macro_prev",)

    def __init__(self, controller: Controller, dt: float):
        super().__init__(controller, dt)
        self.reset()

    def _allocate(self) -> None:
        super()._allocate()
        self._a_macro = np.zeros(
            (self.n_env, self.controller.measurement.q_macro.shape[1])
        )

    def reset(self) -> None:
        """Forget the previous macro velocity."""
        super().reset()
        self._v_macro_prev = None

    def tick(self, t: float, readings: Readings, strict: bool = True) -> np.ndarray:
        """The mini torques with NN the true coupling at the measured state."""
        if self._plant is None:
            raise ConfigurationError(
                "OracleDecoupler needs the true plant: the Simulator hands it over "
                "(observe_plant) before every step"
            )
        controller = self.controller
        meas = controller.measurement
        controller.processing.process(t, readings, meas)
        controller.law.task_errors(meas)
        v_macro = meas.v_macro
        if self._v_macro_prev is None:
            self._a_macro[:] = 0.0
            self._v_macro_prev = np.array(v_macro)
        else:
            np.subtract(v_macro, self._v_macro_prev, out=self._a_macro)
            np.divide(self._a_macro, self.dt, out=self._a_macro)
            self._v_macro_prev[:] = v_macro
        self._plant.coupling_residual(
            meas.q, meas.v, self._a_macro, self.correction, self._rows
        )
        return self._torque(self.correction, strict)

    def observe_plant(self, truth: PlantTruth, snapshot: PlantSnapshot) -> None:
        """Take the true plant's truth (its state is not used: the oracle is causal)."""
        self._plant, self._rows = truth, snapshot.rows
