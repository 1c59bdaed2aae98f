"""Exceptions raised by mmnn.

Every error mmnn raises on purpose derives from :class:`MmnnError`. The
subclasses keep the offending data as attributes and build a message that
names the problem, so that a user never has to read a traceback from deep
inside Pinocchio or numpy.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np


class MmnnError(Exception):
    """Base class of every error raised by mmnn."""


class InvalidParameter(MmnnError, ValueError):
    """A parameter has a wrong value (sign, range, type).

    Attributes:
        name: parameter name.
        value: offending value.
    """

    def __init__(self, name: str, value: object, requirement: str):
        self.name = name
        self.value = value
        self.requirement = requirement
        super().__init__(f"{name} = {value!r} is invalid: {requirement}")


class ShapeMismatch(MmnnError, ValueError):
    """An array has a wrong shape.

    Attributes:
        name: array name.
        expected: expected shape.
        actual: shape received.
    """

    def __init__(self, name: str, expected: tuple[int, ...], actual: tuple[int, ...]):
        self.name = name
        self.expected = tuple(expected)
        self.actual = tuple(actual)
        super().__init__(f"{name} has shape {self.actual}, expected {self.expected}")


class NonFiniteValue(MmnnError, ValueError):
    """An input array holds NaN or infinity."""

    def __init__(self, name: str, value: np.ndarray):
        self.name = name
        self.value = np.array(value, copy=True)
        super().__init__(f"{name} holds non-finite values: {self.value}")


class NotWithinConfigurationLimits(MmnnError, ValueError):
    """A joint position outside the joint's limits (as pink's of the same name).

    Attributes:
        joint: the joint's name.
        value: its position [rad or m].
        lower: its lower limit.
        upper: its upper limit.
        where: what gave the position (``[initial] q``).
    """

    def __init__(self, joint: str, value: float, lower: float, upper: float, where):
        self.joint, self.value, self.lower, self.upper = joint, value, lower, upper
        self.where = where
        super().__init__(
            f"{where}: joint {joint!r} at {value:g} is outside its limits "
            f"[{lower:g}, {upper:g}] (the URDF's <limit>)"
        )


class ModelLoadError(MmnnError):
    """A robot description could not be found or parsed.

    Attributes:
        source: path or name that was asked for.
    """

    def __init__(self, source: object, reason: str):
        self.source = source
        self.reason = reason
        super().__init__(f"cannot load robot description {source!s}: {reason}")


class _NotFound(MmnnError, KeyError):
    """A name is not among those that exist; lists them."""

    kind = "name"

    def __init__(self, name: str, available: Iterable[str], context: str = ""):
        self.name = name
        self.available = sorted(set(available))
        where = f" in {context}" if context else ""
        listing = ", ".join(self.available) if self.available else "(none)"
        super().__init__(f"unknown {self.kind} {name!r}{where}; available: {listing}")

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0])


class JointNotFound(_NotFound):
    """A joint name is not in the model."""

    kind = "joint"


class FrameNotFound(_NotFound):
    """A frame name is not in the model."""

    kind = "frame"


class RobotNotFound(_NotFound):
    """A robot name is not known to the robot library."""

    kind = "robot"


class ConfigurationError(MmnnError):
    """Pieces of a simulation that do not fit together.

    A missing controller, a privileged reference without its plant,
    mismatched sizes.
    """


class ScenarioError(MmnnError):
    """A scenario file is missing, malformed, or holds invalid settings."""


class SingularJacobian(MmnnError):
    """The mini's task Jacobian is (numerically) singular.

    Attributes:
        condition_number: 2-norm condition number of the Jacobian.
        q: joint configuration where it happened [rad].
    """

    def __init__(self, condition_number: float, q: Sequence[float], limit: float):
        self.condition_number = float(condition_number)
        self.q = np.array(q, dtype=float)
        self.limit = float(limit)
        super().__init__(
            f"mini task Jacobian is singular: condition number "
            f"{self.condition_number:.3g} exceeds {self.limit:.3g} at q = "
            f"{np.array2string(self.q, precision=4)}"
        )


class SimulationDiverged(MmnnError):
    """A simulation left its valid region; the partial log is kept.

    Attributes:
        t: simulated time where the run stopped [s].
        q: the last finite joint positions [rad].
        v: the last finite joint velocities [rad/s].
        state_t: time of that state [s] (``t``, or one step before it when
            the state at ``t`` is no longer finite).
        reason: what was detected.
        log: the run's log up to (and including) the last valid step, or
            None when not available.
    """

    def __init__(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        reason: str,
        log=None,
        state_t: float | None = None,
    ):
        self.t = float(t)
        self.q = np.array(q, dtype=float)
        self.v = np.array(v, dtype=float)
        self.state_t = self.t if state_t is None else float(state_t)
        self.reason = reason
        self.log = log
        where = "" if self.state_t == self.t else f" (at t = {self.state_t:.4f} s)"
        super().__init__(
            f"simulation diverged at t = {self.t:.4f} s: {reason}; last finite "
            f"state{where}: q = {np.array2string(self.q, precision=4)}, "
            f"v = {np.array2string(self.v, precision=4)}"
        )


class UnsupportedMacro(InvalidParameter):
    """A macro ``mmnn cell`` cannot carry a mini on: not a serial arm.

    The message says which rule of
    :func:`mmnn.experiments.cell.check_serial_macro` refused it.

    Attributes:
        macro: the macro as given (an example-robot-data name or a URDF).
        reason: the rule that refused it.
    """

    def __init__(self, macro: str, reason: str):
        self.macro = macro
        self.reason = reason
        super().__init__("--macro", macro, f"not a serial arm: {reason}")


class CellError(MmnnError):
    """A cell that cannot be designed (its sizing runs diverged, no posture)."""


class MacroLoopUnstable(ScenarioError):
    """The macro's own controller cannot hold it: its sampled loop is unstable.

    Found before the run, with the mini's torque zero (see
    :func:`mmnn.experiments.macro_check.check_macro_loop`).

    Attributes:
        joint: the macro joint that leads the fastest-growing mode (the
            first to blow up).
        growth_per_step: that mode's amplification per control step (> 1).
        dt: the control step [s].
        kp: that joint's stiffness [N m/rad].
        kd: that joint's damping [N m s/rad].
        inertia: that joint's effective inertia with the mini free
            [kg m^2].
    """

    def __init__(
        self,
        joint: str,
        growth_per_step: float,
        dt: float,
        kp: float,
        kd: float,
        inertia: float,
    ):
        self.joint = joint
        self.growth_per_step = float(growth_per_step)
        self.dt = float(dt)
        self.kp, self.kd, self.inertia = float(kp), float(kd), float(inertia)
        tenfold = math.log(10.0) / math.log(self.growth_per_step) * self.dt
        super().__init__(
            f"[macro_controller] does not hold the macro: with no torque from the "
            f"mini, its loop sampled every {self.dt * 1e3:g} ms is unstable and "
            f"joint {joint!r} blows up first (its motion grows "
            f"{self.growth_per_step:.4g}x per step, tenfold every "
            f"{tenfold * 1e3:.3g} ms). That joint: kp = {self.kp:.4g} N m/rad, "
            f"kd = {self.kd:.4g} N m s/rad on an effective inertia of "
            f"{self.inertia:.4g} kg m^2 (kd dt / m = "
            f"{self.kd * self.dt / self.inertia:.3g}, kp dt^2 / m = "
            f"{self.kp * self.dt**2 / self.inertia:.3g}; a sampled PD needs both "
            "well below 2 and 4). Lower [macro_controller] kp / kd for it, or dt"
        )


class TuningError(MmnnError):
    """A tuning request that cannot be carried out (``mmnn tune``).

    An unknown or untunable decoupler, a budget too small for a grid and
    its margin check, a tuning seed equal to the reporting seed.
    """


class RealtimeError(MmnnError):
    """The real loop (``mmnn serve``, ``mmnn control``) cannot go on."""


class RtdeError(RealtimeError):
    """A macro that RTDE cannot carry, or a packet that breaks the RTDE protocol."""


class ProtocolError(RealtimeError):
    """A datagram that is not a message of mmnn's UDP protocol (or its version)."""


class ConnectionTimeout(RealtimeError):
    """The other side of the real loop did not answer in time.

    Attributes:
        what: what was awaited.
        timeout_s: how long it was awaited [s].
    """

    def __init__(self, what: str, timeout_s: float, hint: str = ""):
        self.what, self.timeout_s = what, float(timeout_s)
        super().__init__(
            f"no {what} within {self.timeout_s:g} s" + (f"; {hint}" if hint else "")
        )
