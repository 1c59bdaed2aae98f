"""The decoupler interface: the NN term of eq. (17)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..sensors import Measurement


class Decoupler(Protocol):
    """Something that adds a task-space acceleration to the mini's law."""

    task_dim: int

    def compute_correction(
        self, measurement: Measurement, x_r: np.ndarray, filtered_error: np.ndarray
    ) -> np.ndarray:
        """Correction NN of eq. (17), (m,) [m/s^2], for one control step.

        Called exactly once per control step; adaptive decouplers update
        their state here.
        """

    def reset(self) -> None:
        """Return to the initial state."""


class NoDecoupler:
    """No correction: the mini's controller is eq. (7).

    Args:
        task_dim: task dimension m.
    """

    def __init__(self, task_dim: int):
        self.task_dim = int(task_dim)
        self._zero = np.zeros(self.task_dim)
        self._zero.setflags(write=False)

    def compute_correction(
        self, measurement: Measurement, x_r: np.ndarray, filtered_error: np.ndarray
    ) -> np.ndarray:
        """Zero, (m,)."""
        return self._zero

    def reset(self) -> None:
        """No state."""
