"""The decoupler that does nothing: eq. (7) as eq. (17) with NN = 0."""

from __future__ import annotations

import numpy as np

from ..interfaces import TaskErrors
from ..sensors import Measurement


class NoDecoupler:
    """No correction: the mini's controller is eq. (7).

    Args:
        task_dim: task dimension m.

    Attributes:
        weights: None (it learns nothing).
    """

    weights = None

    def __init__(self, task_dim: int):
        self.task_dim = int(task_dim)
        self._zero = np.zeros(self.task_dim)
        self._zero.setflags(write=False)

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        """Zero, (m,)."""
        return self._zero

    def reset(self) -> None:
        """No state."""
