"""Reference trajectories: position, velocity and acceleration at time t.

Every reference gives one row per environment: ``evaluate(t)`` returns
three (N, size) arrays.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .._validation import as_vector, finite, positive
from ..errors import InvalidParameter, ShapeMismatch
from ..stacking import Stacked


class Reference(Protocol):
    """A reference signal of fixed size, one row per environment."""

    size: int

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at time ``t`` [s], (N, size) each."""


def check_reference(
    reference: Reference, size: int, name: str, n_env: int = 1
) -> Reference:
    """Check that ``reference`` has ``size`` coordinates and returns (N, size) arrays.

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
        if shape != (n_env, size):
            raise ShapeMismatch(f"{name} {label}", (n_env, size), shape)
    return reference


class ConstantReference(Stacked):
    """A constant set-point: zero velocity and acceleration.

    Args:
        value: the set-point, (n,).
    """

    shared = ("size",)
    env_fields = ("_p", "_zero")

    def __init__(self, value):
        value = np.asarray(value, dtype=float)
        self.size = value.size
        self._p = as_vector(value, self.size, "reference")[None].copy()
        self._zero = np.zeros((1, self.size))
        self.n_env = 1

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The set-points and zero derivatives, (N, n) each (do not modify)."""
        return self._p, self._zero, self._zero


class ExternalReference(Stacked):
    """A reference set from outside the loop, step by step.

    For a simulation driven by :meth:`mmnn.simulation.Simulator.step` from
    the caller's own code (a planner, a teleoperation device, a real-time
    process): the last values given to :meth:`set` hold until the next call.

    Args:
        position: the initial set-point, (n,).

    Attributes:
        size: number of coordinates n.
    """

    shared = ("size",)
    env_fields = ("_p", "_v", "_a")

    def __init__(self, position):
        position = np.asarray(position, dtype=float)
        self.size = position.size
        self._p = np.zeros((1, self.size))
        self._v = np.zeros((1, self.size))
        self._a = np.zeros((1, self.size))
        self.n_env = 1
        self.set(position)

    def set(self, position, velocity=None, acceleration=None) -> None:
        """Hold a new set-point [m] (and its velocity [m/s], acceleration [m/s^2]).

        Velocity and acceleration are zero unless given; every environment
        gets the same values.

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
        """The values last set (at any ``t``), (N, n) each."""
        return self._p, self._v, self._a


class CosineBlendReference(Stacked):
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

    shared = ("size",)
    env_fields = ("_p0", "_dp", "_T", "_t0")

    def __init__(self, start, goal, duration: float, t_start: float = 0.0):
        start = np.asarray(start, dtype=float)
        self.size = start.size
        self._p0 = as_vector(start, self.size, "start")[None]
        self._dp = as_vector(goal, self.size, "goal")[None] - self._p0
        self._T = np.array([[positive(duration, "duration")]])
        self._t0 = np.array([[finite(t_start, "t_start")]])
        self.n_env = 1

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration of the blend at ``t`` [s], (N, n)."""
        s = (t - self._t0) / self._T  # (N, 1)
        inside = (s > 0.0) & (s < 1.0)
        phase = np.pi * np.clip(s, 0.0, 1.0)
        w = np.pi / self._T
        p = np.where(
            s >= 1.0,
            self._p0 + self._dp,
            self._p0 + self._dp * 0.5 * (1.0 - np.cos(phase)),
        )
        p = np.where(s <= 0.0, self._p0, p)
        v = np.where(inside, self._dp * 0.5 * w * np.sin(phase), 0.0)
        a = np.where(inside, self._dp * 0.5 * w * w * np.cos(phase), 0.0)
        return p, v, a
