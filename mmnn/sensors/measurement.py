"""What the sensors report to the controllers at one control step."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .imu import ImuReading


@dataclass(slots=True)
class Measurement:
    """One control step's sensor readings; controllers see nothing else.

    The mini's controller reads everything here: the macro's joint readings
    through the robot's real-time interface, its own encoders, the external
    end-point sensor (vision, laser tracker) and, if it has one, an IMU at
    its base. (The macro's closed controller reads its internal encoders,
    not these.)

    The arrays are owned by the measurement; consumers must not modify them
    (``q_macro`` and ``q_mini`` are views of ``q``, likewise for ``v``).

    Attributes:
        t: time of the readings [s].
        q: all joint readings, macro first, (nv,) [rad].
        v: all joint velocity readings, (nv,) [rad/s].
        q_macro: macro joint positions, (n_macro,) [rad].
        v_macro: macro joint velocities, (n_macro,) [rad/s].
        q_mini: mini joint positions, (n_mini,) [rad].
        v_mini: mini joint velocities, (n_mini,) [rad/s].
        x: end-point position on the task axes, (m,) [m].
        xd: end-point velocity on the task axes, (m,) [m/s].
        imu: the base IMU's reading, or None without an IMU.
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    q_macro: np.ndarray
    v_macro: np.ndarray
    q_mini: np.ndarray
    v_mini: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    imu: ImuReading | None = None

    @classmethod
    def from_arrays(
        cls,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        x: np.ndarray,
        xd: np.ndarray,
        n_macro: int,
        imu: ImuReading | None = None,
    ) -> Measurement:
        """Build from full joint vectors, splitting them at ``n_macro``."""
        return cls(
            t, q, v, q[:n_macro], v[:n_macro], q[n_macro:], v[n_macro:], x, xd, imu
        )
