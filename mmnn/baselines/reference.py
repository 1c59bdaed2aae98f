"""What the privileged references share: the mini's controller, and the plant.

A reference runs the mini's own :class:`mmnn.Controller` — its processing of
the readings and its law — and is handed the true plant before every step
(``observe_plant``); it has the controller's surface, so the simulator ticks
it as it ticks a controller.
"""

from __future__ import annotations

import numpy as np

from .._validation import positive
from ..controllers import Controller
from ..interfaces import PlantTruth
from ..stacking import Stacked


class PrivilegedReference(Stacked):
    """A privileged reference built on the mini's controller.

    Args:
        controller: the mini's controller (its decoupler is not used).
        dt: control period [s].

    Attributes:
        correction: this tick's NN (what the law would have needed), (N, m).
        weights: None (a reference learns nothing).
    """

    weights = None
    shared = ("dt",)
    parts = ("controller",)

    def __init__(self, controller: Controller, dt: float):
        self.controller = controller
        self.dt = positive(dt, "dt")
        self.n_env = controller.n_env
        self._plant: PlantTruth | None = None  # the true plant's truth
        self._rows = slice(None)
        self._allocate()

    def _allocate(self) -> None:
        self.correction = np.zeros((self.n_env, self.controller.task_dim))

    @property
    def task_dim(self) -> int:
        """Task dimension m."""
        return self.controller.task_dim

    @property
    def reference(self):
        """The task reference the law tracks."""
        return self.controller.reference

    @property
    def processing(self):
        """The controller's processing of the readings."""
        return self.controller.processing

    @property
    def decoupler(self):
        """The controller's decoupler (unused by the reference)."""
        return self.controller.decoupler

    @property
    def measurement(self):
        """This tick's signals (the controller's)."""
        return self.controller.measurement

    @property
    def filtered_error(self) -> np.ndarray:
        """This tick's filtered error e_v, (N, m) [m/s]."""
        return self.controller.filtered_error

    @property
    def condition(self) -> np.ndarray:
        """The task Jacobian's condition number this tick, (N,)."""
        return self.controller.condition

    def weight_groups(self) -> list[tuple[int, int, None]]:
        """A reference learns nothing: ``[(0, N, None)]``."""
        return [(0, self.n_env, None)]

    def readings(self):
        """Empty readings of the controller's layout."""
        return self.controller.readings()

    def reset(self) -> None:
        """Reset the controller."""
        self.controller.reset()

    def singular(self) -> np.ndarray:
        """Environments whose task Jacobian was singular this tick, (N,) bool."""
        return self.controller.singular()

    @property
    def n_singular(self) -> int:
        """How many environments' task Jacobians were singular this tick."""
        return int(self.singular().sum())

    def singular_error(self, e: int):
        """The :class:`~mmnn.errors.SingularJacobian` of environment ``e``."""
        return self.controller.singular_error(e)

    def _torque(self, correction: np.ndarray, strict: bool) -> np.ndarray:
        """The law's torques with this NN (checked as the controller checks them)."""
        controller = self.controller
        tau = controller.law.torque(correction, controller.measurement)
        if strict and controller.n_singular:
            raise controller.singular_error(int(np.argmax(controller.singular())))
        return tau
