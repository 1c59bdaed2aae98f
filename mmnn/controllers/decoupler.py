"""The decoupler that does nothing: eq. (7) as eq. (17) with NN = 0."""

from __future__ import annotations

import numpy as np

from ..interfaces import TaskErrors
from ..signals import Measurement
from ..stacking import Stacked


class NoDecoupler(Stacked):
    """No correction: the mini's controller is eq. (7).

    Args:
        task_dim: task dimension m.

    Attributes:
        weights: None (it learns nothing).
    """

    weights = None
    shared = ("task_dim",)

    def __init__(self, task_dim: int):
        self.task_dim = int(task_dim)
        self.n_env = 1
        self._allocate()

    def _allocate(self) -> None:
        self._zero = np.zeros((self.n_env, self.task_dim))

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        """Zero, (N, m)."""
        return self._zero

    def reset(self) -> None:
        """No state."""
