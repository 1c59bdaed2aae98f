"""Disturbance torques on the plant's joints, held over each control step."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np

from .._validation import as_vector, finite
from ..errors import InvalidParameter


class Disturbance(ABC):
    """External torque on some joints as a function of time.

    Args:
        nv: size of the torque vector (all joints).
        joints: state indices of the joints the disturbance acts on.

    Attributes:
        nv: torque vector size.
        joints: indices it acts on.
    """

    def __init__(self, nv: int, joints: Sequence[int]):
        self.nv = int(nv)
        self.joints = np.array(list(joints), dtype=int)
        if (
            self.joints.size == 0
            or np.any(self.joints < 0)
            or np.any(self.joints >= self.nv)
        ):
            raise InvalidParameter(
                "disturbance joints", list(joints), f"indices in 0..{self.nv - 1}"
            )

    def torque(self, t: float) -> np.ndarray:
        """Disturbance torque at time ``t`` [s], (nv,) [N m]."""
        out = np.zeros(self.nv)
        out[self.joints] = self.signal(t)
        return out

    @abstractmethod
    def signal(self, t: float) -> np.ndarray:
        """Torque on the selected joints at ``t``, (len(joints),) [N m]."""

    def signals(self, times: np.ndarray) -> np.ndarray:
        """:meth:`signal` at many times, (len(times), len(joints)) [N m].

        Subclasses override this with a vectorised form.
        """
        return np.array([self.signal(float(t)) for t in times]).reshape(
            len(times), self.joints.size
        )

    def sample(self, times) -> np.ndarray:
        """Full torque vectors at many times, (len(times), nv) [N m].

        The simulator samples the disturbance once per control step, before
        the run (the torque is held over each step).
        """
        times = np.asarray(times, dtype=float)
        out = np.zeros((times.size, self.nv))
        out[:, self.joints] = self.signals(times)
        return out

    def reset(self) -> None:  # noqa: B027 - optional hook, stateless by default
        """Return to the initial state (stateless disturbances do nothing)."""

    def __add__(self, other: Disturbance) -> SumDisturbance:
        return SumDisturbance([self, other])

    def _per_joint(self, value, name: str) -> np.ndarray:
        if np.ndim(value) == 0:
            return np.full(self.joints.size, finite(value, name))
        return as_vector(value, self.joints.size, name)


class NoDisturbance(Disturbance):
    """Zero torque."""

    def __init__(self, nv: int):
        self.nv = int(nv)
        self.joints = np.zeros(0, dtype=int)

    def torque(self, t: float) -> np.ndarray:
        """Zeros, (nv,)."""
        return np.zeros(self.nv)

    def signal(self, t: float) -> np.ndarray:
        """Empty."""
        return np.zeros(0)

    def sample(self, times) -> np.ndarray:
        """Zeros, (len(times), nv)."""
        return np.zeros((np.asarray(times).size, self.nv))


class SumDisturbance(Disturbance):
    """Sum of several disturbances.

    Args:
        parts: the disturbances to add (same ``nv``).
    """

    def __init__(self, parts: Sequence[Disturbance]):
        parts = list(parts)
        if not parts:
            raise InvalidParameter("disturbance parts", parts, "need at least one")
        nv = parts[0].nv
        if any(p.nv != nv for p in parts):
            raise InvalidParameter(
                "disturbance parts", [p.nv for p in parts], "same nv"
            )
        self.nv = nv
        self.parts = parts
        self.joints = np.unique(np.concatenate([p.joints for p in parts]))

    def torque(self, t: float) -> np.ndarray:
        """Sum of the parts' torques at ``t`` [N m]."""
        total = np.zeros(self.nv)
        for part in self.parts:
            total += part.torque(t)
        return total

    def signal(self, t: float) -> np.ndarray:
        """Summed torque on :attr:`joints`."""
        return self.torque(t)[self.joints]

    def sample(self, times) -> np.ndarray:
        """Sum of the parts' samples, (len(times), nv) [N m]."""
        return sum(part.sample(times) for part in self.parts)

    def reset(self) -> None:
        """Reset every part."""
        for part in self.parts:
            part.reset()
