"""What the estimators read: the end-point, from the sensor or from the joints.

An estimator of the lumped disturbance sees the end-point through one of two
sources, both within what the mini may know:

- ``"end_point"``: the external sensor's position and velocity estimate
  (noisy, late by the sensor's latency);
- ``"joints"``: the end-point computed from every joint reading through the
  mini's own model, which includes the macro's kinematics
  (:meth:`mmnn.MiniModel.end_point_state`): as precise and as late as the
  joint readings, exact for a rigid arm with right kinematics.

And it needs what the mini's law commanded, delayed like the measurement it
is compared with (:class:`CommandHistory`).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from .._validation import one_of
from ..interfaces import DecouplerContext
from ..sensors import Measurement

#: Where an estimator reads the end-point.
SOURCES = ("end_point", "joints")


class EndPointSignals:
    """The end-point position and velocity an estimator reads.

    Args:
        source: ``"end_point"`` or ``"joints"``.
        context: the decoupler's context (the mini's model, the latencies).

    Attributes:
        latency: delay of the source behind the true end-point [control
            steps].
    """

    def __init__(self, source: str, context: DecouplerContext):
        self.source = one_of(source, SOURCES, "source")
        self._model = context.mini_model
        self.latency = (
            context.end_point_latency
            if self.source == "end_point"
            else context.joint_latency
        )

    def read(self, measurement: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """Position (m,) [m] and velocity (m,) [m/s] of the end-point."""
        if self.source == "end_point":
            return measurement.x, measurement.xd
        return self._model.end_point_state(measurement.q, measurement.v)


class CommandHistory:
    """The task accelerations the mini commanded, :math:`u_k = a_{des,k} + NN_k`.

    Args:
        task_dim: task dimension m.
        depth: how many past steps to keep.
    """

    def __init__(self, task_dim: int, depth: int):
        self.task_dim = int(task_dim)
        self.depth = max(int(depth), 1)
        self.reset()

    def reset(self) -> None:
        """Forget every command (the past counts as zero)."""
        zero = np.zeros(self.task_dim)
        self._past: deque[np.ndarray] = deque([zero] * self.depth, maxlen=self.depth)

    def push(self, u: np.ndarray) -> None:
        """Record this step's command."""
        self._past.append(u)

    def ago(self, steps: int) -> np.ndarray:
        """The command of ``steps`` steps ago (1: the previous step's)."""
        return self._past[-steps]
