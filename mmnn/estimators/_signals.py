"""What the estimators read: the end-point, from the sensor or from the joints.

An estimator of the lumped disturbance sees the end-point through one of two
sources, both within what the mini may know:

- ``"end_point"``: the external sensor's position and velocity estimate
  (noisy, late by the sensor's latency);
- ``"joints"``: the end-point computed from every joint reading through the
  mini's own model, which includes the macro's kinematics
  (:meth:`mmnn.MiniModel.end_point_state`): as precise and as late as the
  macro's joint readings, exact for a rigid arm with right kinematics.

And it needs what the mini's law commanded, delayed like the measurement it
is compared with (:class:`History`); how late the source is, it reads from
the samples' time stamps.
"""

from __future__ import annotations

import numpy as np

from .._validation import one_of
from ..filters import StreamingFilter, batch_biquad_into
from ..interfaces import DecouplerContext
from ..model import MiniModels
from ..signals import Measurement
from ..stacking import Stacked

#: Where an estimator reads the end-point.
SOURCES = ("end_point", "joints")


class EndPointSignals(Stacked):
    """The end-point position and velocity an estimator reads.

    Args:
        source: ``"end_point"`` or ``"joints"``.
        context: the decoupler's context (the mini's model).
    """

    shared = ("source",)
    parts = ("_models",)

    def __init__(self, source: str, context: DecouplerContext):
        self.source = one_of(source, SOURCES, "source")
        self._models = (
            MiniModels([context.mini_model]) if self.source == "joints" else None
        )
        self.n_env = 1
        self._allocate()

    def _allocate(self) -> None:
        if self._models is not None:
            m = self._models.task_dim
            self._x = np.empty((self.n_env, m))
            self._xd = np.empty((self.n_env, m))

    @property
    def path(self) -> str:
        """The data path the source is as late as."""
        return "end_point" if self.source == "end_point" else "macro_joints"

    def latency(self, measurement: Measurement, dt: float) -> int:
        """How late the source is behind the true end-point [control steps]."""
        return measurement.latency_steps(self.path)

    def read(self, measurement: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """Position (N, m) [m] and velocity (N, m) [m/s] of the end-point."""
        if self._models is None:
            return measurement.x, measurement.xd
        self._models.end_point_states(measurement.q, measurement.v, self._x, self._xd)
        return self._x, self._xd


class History(Stacked):
    """The last values of a signal (the past counts as zero before the first).

    A ring buffer that grows when asked for a deeper past
    (:meth:`ensure`), so that a delay measured at run time fits.

    Args:
        width: entries per value.
        depth: values kept at first.
    """

    shared = ("width",)
    env_fields = ("_ring",)

    def __init__(self, width: int, depth: int = 1):
        self.width = int(width)
        self._ring = np.zeros((1, max(int(depth), 1), self.width))
        self.n_env = 1
        self.reset()

    @property
    def depth(self) -> int:
        """How many values it keeps."""
        return self._ring.shape[1]

    def reset(self) -> None:
        """Forget every value."""
        self._ring[:] = 0.0
        self._head = 0  # where the newest value is
        self.count = 0

    def ensure(self, depth: int) -> None:
        """Keep at least ``depth`` values from now on (the past kept, in order)."""
        if depth <= self._ring.shape[1]:
            return
        ordered = np.concatenate(
            (self._ring[:, self._head + 1 :], self._ring[:, : self._head + 1]), axis=1
        )  # oldest first
        ring = np.zeros((self._ring.shape[0], depth, self.width))
        ring[:, depth - ordered.shape[1] :] = ordered
        self._ring, self._head = ring, depth - 1

    def advance(self) -> int:
        """Make room for this tick's value: the slot it goes in.

        For a kernel that writes the value itself (``ring[:, slot]``, with
        :attr:`ring` read after any :meth:`ensure`); :meth:`push` is
        ``ring[:, advance()] = value``.
        """
        self._head = (self._head + 1) % self._ring.shape[1]
        self.count += 1
        return self._head

    def push(self, value: np.ndarray) -> None:
        """Record this tick's value, (N, width)."""
        self._ring[:, self.advance()] = value

    def push_filtered(self, signal: StreamingFilter, x: np.ndarray) -> None:
        """Record this tick's value of ``x`` (N, width) through ``signal``.

        ``push(signal.step(x))`` in one compiled call.
        """
        slot = self.advance()
        batch_biquad_into(*signal.step_arrays, x, signal.out, self._ring, slot)

    def slot(self, steps: int) -> int:
        """Where the value of ``steps`` pushes ago is in :attr:`ring` (1: the last)."""
        return (self._head - steps + 1) % self._ring.shape[1]

    @property
    def ring(self) -> np.ndarray:
        """The values kept, (N, depth, width), by slot (:meth:`slot`)."""
        return self._ring

    def ago(self, steps: int) -> np.ndarray:
        """The value of ``steps`` pushes ago (1: the last one), (N, width)."""
        return self._ring[:, self.slot(steps)]
