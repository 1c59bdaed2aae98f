"""Reference trajectories: position, velocity and acceleration at time t."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .._validation import as_vector, finite, positive
from ..errors import InvalidParameter, ShapeMismatch


class Reference(Protocol):
    """A reference signal of fixed size."""

    size: int

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at time ``t`` [s]."""


def check_reference(reference: Reference, size: int, name: str) -> Reference:
    """Check that ``reference`` has ``size`` coordinates and returns (size,) arrays.

    The control loop's compiled kernels read exactly ``size`` entries, so a
    custom reference is checked once, at ``t = 0``, when a controller takes it.

    Raises:
        InvalidParameter: ``reference.size`` differs from ``size``.
        ShapeMismatch: ``evaluate(0.0)`` returns arrays of another shape.
    """
    if reference.size != size:
        raise InvalidParameter(name, reference.size, f"needs {size} coordinate(s)")
    for label, value in zip(
        ("position", "velocity", "acceleration"), reference.evaluate(0.0), strict=True
    ):
        shape = np.shape(value)
        if shape != (size,):
            raise ShapeMismatch(f"{name} {label}", (size,), shape)
    return reference


class ConstantReference:
    """A constant set-point: zero velocity and acceleration.

    Args:
        value: the set-point, (n,).
    """

    def __init__(self, value):
        value = np.asarray(value, dtype=float)
        self.size = value.size
        self._p = as_vector(value, self.size, "reference").copy()
        self._p.setflags(write=False)
        self._zero = np.zeros(self.size)
        self._zero.setflags(write=False)

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The constant set-point and zero derivatives (read-only arrays)."""
        return self._p, self._zero, self._zero


class ExternalReference:
    """A reference set from outside the loop, step by step.

    For a simulation driven by :meth:`mmnn.simulation.Simulator.step` from
    the caller's own code (a planner, a teleoperation device, a real-time
    process): the last values given to :meth:`set` hold until the next call.

    Args:
        position: the initial set-point, (n,).

    Attributes:
        size: number of coordinates n.
    """

    def __init__(self, position):
        position = np.asarray(position, dtype=float)
        self.size = position.size
        self._p = np.zeros(self.size)
        self._v = np.zeros(self.size)
        self._a = np.zeros(self.size)
        self.set(position)

    def set(self, position, velocity=None, acceleration=None) -> None:
        """Hold a new set-point [m] (and its velocity [m/s], acceleration [m/s^2]).

        Velocity and acceleration are zero unless given.

        Raises:
            ShapeMismatch: a vector of another size.
            NonFiniteValue: NaN or infinity.
        """
        self._p[:] = as_vector(position, self.size, "reference position")
        self._v[:] = (
            0.0
            if velocity is None
            else as_vector(velocity, self.size, "reference velocity")
        )
        self._a[:] = (
            0.0
            if acceleration is None
            else as_vector(acceleration, self.size, "reference acceleration")
        )

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The values last set (at any ``t``)."""
        return self._p, self._v, self._a


class CosineBlendReference:
    r"""Smooth move from ``start`` to ``goal`` in ``duration`` seconds.

    .. math:: p(t) = p_0 + (p_1 - p_0)\,\tfrac{1}{2}(1 - \cos(\pi s)),\quad
              s = \mathrm{clip}((t - t_0)/T, 0, 1)

    Velocity and acceleration are the exact derivatives (the acceleration
    jumps at the ends, a slow macro move of the kind an operator commands).

    Args:
        start: initial position, (n,).
        goal: final position, (n,).
        duration: move time T [s].
        t_start: time the move begins t_0 [s].
    """

    def __init__(self, start, goal, duration: float, t_start: float = 0.0):
        start = np.asarray(start, dtype=float)
        self.size = start.size
        self._p0 = as_vector(start, self.size, "start")
        self._dp = as_vector(goal, self.size, "goal") - self._p0
        self._T = positive(duration, "duration")
        self._t0 = finite(t_start, "t_start")

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration of the blend at time ``t`` [s]."""
        s = (t - self._t0) / self._T
        if s <= 0.0:
            return self._p0.copy(), np.zeros(self.size), np.zeros(self.size)
        if s >= 1.0:
            return self._p0 + self._dp, np.zeros(self.size), np.zeros(self.size)
        w = np.pi / self._T
        p = self._p0 + self._dp * 0.5 * (1.0 - np.cos(np.pi * s))
        v = self._dp * 0.5 * w * np.sin(np.pi * s)
        a = self._dp * 0.5 * w * w * np.cos(np.pi * s)
        return p, v, a
