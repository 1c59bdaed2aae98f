"""A complete sensor set: joint paths, end-point sensor, velocity estimate, IMU."""

from __future__ import annotations

import numpy as np

from .._validation import positive
from .end_point import EndPointSensor
from .imu import BaseImu
from .joints import JointReadings
from .measurement import Measurement
from .velocity import LowPassDifferentiator


class SensorSuite:
    """What a real macro-mini cell measures, composed from its parts.

    The macro's joints reach the mini through the robot's real-time interface
    (:class:`~.joints.JointReadings`: sampled, late, quantised, with the
    velocity the robot reports or the mini differences); the mini's joints
    through its own encoders; the end-point through the external sensor
    (noisy, late, held between samples), its velocity from
    ``velocity_estimator`` applied to those positions (or exactly, for an
    ideal end-point sensor only); optionally an IMU at the mini's base.

    Args:
        n_macro: number of macro joints.
        dt: control period [s].
        end_point: end-point position sensor.
        macro_joints: the macro's joint path (exact by default).
        mini_joints: the mini's encoders (exact by default).
        velocity_estimator: causal velocity estimate from the position
            readings; None reports the true end-point velocity.
        imu: the base IMU, or None.

    Attributes:
        exact: True only when every part is exact (and there is no IMU).
    """

    def __init__(
        self,
        n_macro: int,
        dt: float,
        end_point: EndPointSensor,
        macro_joints: JointReadings | None = None,
        mini_joints: JointReadings | None = None,
        velocity_estimator: LowPassDifferentiator | None = None,
        imu: BaseImu | None = None,
    ):
        self.n_macro = int(n_macro)
        self.dt = positive(dt, "dt")
        self.end_point = end_point
        self.macro_joints = macro_joints
        self.mini_joints = mini_joints
        self.velocity_estimator = velocity_estimator
        self.imu = imu
        self.exact = (
            end_point.exact
            and velocity_estimator is None
            and (macro_joints is None or macro_joints.exact)
            and (mini_joints is None or mini_joints.exact)
            and imu is None
        )

    def reset(self) -> None:
        """Reset every part (noise restarts from its seed)."""
        self.end_point.reset()
        for part in (self.macro_joints, self.mini_joints, self.imu):
            if part is not None:
                part.reset()
        if self.velocity_estimator is not None:
            self.velocity_estimator.reset()

    def measure(
        self, t: float, q: np.ndarray, v: np.ndarray, x: np.ndarray, xd: np.ndarray
    ) -> Measurement:
        """Readings at time ``t`` [s] of the true joints and end-point."""
        step = round(t / self.dt)
        nm = self.n_macro
        q_read, v_read = q, v
        if self.macro_joints is not None or self.mini_joints is not None:
            qm, vm = self._path(self.macro_joints, step, q[:nm], v[:nm])
            qn, vn = self._path(self.mini_joints, step, q[nm:], v[nm:])
            q_read, v_read = np.concatenate((qm, qn)), np.concatenate((vm, vn))
        x_read = self.end_point.read(step, x)
        if self.velocity_estimator is None:
            xd_read = xd
        else:
            xd_read = self.velocity_estimator.update(x_read)
        imu = None if self.imu is None else self.imu.read(step)
        return Measurement.from_arrays(t, q_read, v_read, x_read, xd_read, nm, imu)

    @staticmethod
    def _path(path, step, q, v):
        return (q, v) if path is None else path.read(step, q, v)

    def describe(self) -> dict:
        """The suite as used, for the results (``metrics.json["sensor"]``)."""
        dt = self.dt
        exact = {
            "rate_hz": 1.0 / dt,
            "latency_s": 0.0,
            "counts_per_rev": 0,
            "velocity_source": "exact",
            "velocity_cutoff_hz": None,
        }
        ep = self.end_point
        return {
            "macro_joints": exact
            if self.macro_joints is None
            else self.macro_joints.describe(),
            "mini_joints": exact
            if self.mini_joints is None
            else self.mini_joints.describe(),
            "end_point": {
                "noise_m": ep.noise_std,
                "latency_s": ep.latency * dt,
                "rate_hz": 1.0 / (ep.sample_period * dt),
                "velocity": "exact"
                if self.velocity_estimator is None
                else "low_pass_differentiator",
                "velocity_cutoff_hz": None
                if self.velocity_estimator is None
                else self.velocity_estimator.cutoff,
            },
            "imu": None if self.imu is None else self.imu.describe(),
        }
