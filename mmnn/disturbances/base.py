"""Disturbance torques on the plant's joints, held over each control step."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np

from .._validation import as_vector, finite
from ..errors import InvalidParameter, JointNotFound


class Disturbance(ABC):
    """External torque on some joints as a function of time.

    Joints are named as in a scenario file (``joints = ["macro_joint"]``)
    when the arm is given, or by state index with the torque vector's size:
    ``SinusoidalDisturbance(model, ["macro_joint"], 20.0, 1.0)`` and
    ``SinusoidalDisturbance(model.nv, [0], 20.0, 1.0)`` are the same.

    Args:
        arm: the arm (anything with ``nv``, ``joint_names`` and
            ``macro_joints``, such as a :class:`~mmnn.MacroMiniModel`) or
            the size of the torque vector (all joints).
        joints: joint names (with an arm) or state indices; with an arm,
            None means every macro joint (as in a scenario file).

    Attributes:
        nv: torque vector size.
        joints: state indices it acts on.
        bandwidth_hz: highest frequency in the torque [Hz] (None for a
            broadband one such as a step); a simulator refuses one at or
            above its Nyquist frequency.
    """

    bandwidth_hz: float | None = None

    def __init__(self, arm, joints: Sequence[int | str] | None):
        self.nv, self.joints = _joint_indices(arm, joints)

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


def _arm(arm) -> tuple[int, list[str] | None]:
    """The torque size and the joint names (None if only the size is given)."""
    if isinstance(arm, (int, np.integer)) and not isinstance(arm, bool):
        if arm < 1:
            raise InvalidParameter("disturbance nv", arm, "must be >= 1")
        return int(arm), None
    if hasattr(arm, "nv") and hasattr(arm, "joint_names"):
        return int(arm.nv), list(arm.joint_names)
    raise InvalidParameter(
        "disturbance arm", arm, "give the arm (a model) or the torque size nv"
    )


def _joint_indices(arm, joints) -> tuple[int, np.ndarray]:
    """The torque size and the state indices of ``joints`` on ``arm``."""
    nv, names = _arm(arm)
    if joints is None:
        if names is None:
            raise InvalidParameter(
                "disturbance joints", None, "name the joints, or give the arm"
            )
        joints = list(arm.macro_joints)
    joints = list(joints)
    indices = []
    for joint in joints:
        if isinstance(joint, str):
            if names is None:
                raise InvalidParameter(
                    "disturbance joints",
                    joints,
                    "joint names need the arm (a model), not only its size nv",
                )
            if joint not in names:
                raise JointNotFound(joint, names, "the arm")
            indices.append(names.index(joint))
        elif isinstance(joint, (int, np.integer)) and not isinstance(joint, bool):
            indices.append(int(joint))
        else:
            raise InvalidParameter(
                "disturbance joints", joints, "joint names or state indices"
            )
    indices = np.array(indices, dtype=int)
    if indices.size == 0 or np.any(indices < 0) or np.any(indices >= nv):
        raise InvalidParameter(
            "disturbance joints", joints, f"indices in 0..{nv - 1}, at least one"
        )
    if np.unique(indices).size != indices.size:
        raise InvalidParameter("disturbance joints", joints, "each joint once")
    return nv, indices


class NoDisturbance(Disturbance):
    """Zero torque."""

    def __init__(self, arm):
        """Zero torque on an arm (a model, or the torque size nv)."""
        self.nv, _ = _arm(arm)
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
        bands = [p.bandwidth_hz for p in parts if p.bandwidth_hz is not None]
        self.bandwidth_hz = max(bands) if bands else None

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
