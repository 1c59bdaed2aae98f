"""A cell's complete sensor hardware: joint paths, end-point sensor, IMU."""

from __future__ import annotations

import numpy as np

from .._validation import positive
from ..errors import ConfigurationError
from ..signals import Readings
from ..stacking import Stacked
from ._kernels import deliver_exact
from .end_point import EndPointSensor
from .imu import BaseImu
from .joints import JointPath


class SensorSuite(Stacked):
    """What a real macro-mini cell's hardware delivers, composed from its parts.

    The macro's joints reach the mini through the robot's real-time
    interface (:class:`~.joints.JointPath`: sampled, late, quantised, with
    the velocity the robot reports), the mini's joints through its own
    encoders, the end-point through the external sensor (noisy, late,
    sampled); optionally an IMU at the mini's base. What the mini's
    controller makes of these samples (holding them, estimating velocities)
    is its own work (:class:`mmnn.Controller`).

    Args:
        n_macro: number of macro joints.
        dt: control period [s].
        end_point: end-point position sensor.
        macro_joints: the macro's joint path.
        mini_joints: the mini's encoders.
        imu: the base IMU, or None.

    Attributes:
        exact: True when every part delivers the true state, every step, on
            time (an ideal suite).
    """

    shared = ("n_macro", "dt", "exact")
    parts = ("end_point", "macro_joints", "mini_joints", "imu")

    def __init__(
        self,
        n_macro: int,
        dt: float,
        end_point: EndPointSensor,
        macro_joints: JointPath,
        mini_joints: JointPath,
        imu: BaseImu | None = None,
    ):
        self.n_macro = int(n_macro)
        self.dt = positive(dt, "dt")
        self.end_point = end_point
        self.macro_joints = macro_joints
        self.mini_joints = mini_joints
        self.imu = imu
        self.exact = (
            end_point.exact
            and end_point.exact_velocity
            and macro_joints.exact
            and mini_joints.exact
            and imu is None
        )
        self.n_env = 1

    @property
    def n_mini(self) -> int:
        """Number of mini joints."""
        return self.mini_joints.n

    @property
    def task_dim(self) -> int:
        """Task dimension m."""
        return self.end_point.task_dim

    def readings(self) -> Readings:
        """Empty :class:`~mmnn.signals.Readings` of this suite's layout."""
        return Readings(
            self.n_macro, self.n_mini, self.task_dim, self.imu is not None, self.n_env
        )

    def reset(self) -> None:
        """Reset every part (noise restarts from its seed)."""
        for part in (self.end_point, self.macro_joints, self.mini_joints, self.imu):
            if part is not None:
                part.reset()

    def measure(
        self,
        step: int,
        q: np.ndarray,
        v: np.ndarray,
        x: np.ndarray,
        xd: np.ndarray,
        out: Readings,
        truth=None,
    ) -> None:
        """Sample the true state at control ``step``; deliver what arrives into ``out``.

        Args:
            step: control step since the start of the run.
            q: true joint positions, macro first, (N, nv) [rad].
            v: true joint velocities, (N, nv) [rad/s].
            x: true end-point position, (N, m) [m].
            xd: true end-point velocity, (N, m) [m/s].
            out: the readings to write.
            truth: the true plant's :class:`~mmnn.interfaces.PlantTruth`,
                for the IMU's true base motion.
        """
        nm = self.n_macro
        if self.exact:  # the true state, every step
            macro, mini, end_point = out.macro_joints, out.mini_joints, out.end_point
            deliver_exact(
                q,
                v,
                x,
                xd,
                step * self.dt,
                macro.value,
                macro.t,
                macro.fresh,
                mini.value,
                mini.t,
                mini.fresh,
                end_point.value,
                end_point.t,
                end_point.fresh,
            )
            return
        self.macro_joints.measure(step, q[:, :nm], v[:, :nm], out.macro_joints)
        self.mini_joints.measure(step, q[:, nm:], v[:, nm:], out.mini_joints)
        self.end_point.measure(step, x, xd, out.end_point)
        if self.imu is not None:
            if truth is None:
                raise ConfigurationError(
                    "the base IMU senses the true motion: the plant offers no truth "
                    "to sense it from"
                )
            self.imu.measure(step, out.imu, truth.base_motion)

    def describe(self, e: int = 0) -> dict:
        """Environment ``e``'s hardware, for the results (see ``metrics.json``)."""
        return {
            "macro_joints": self.macro_joints.describe(e),
            "mini_joints": self.mini_joints.describe(e),
            "end_point": self.end_point.describe(e),
            "imu": None if self.imu is None else self.imu.describe(e),
        }
