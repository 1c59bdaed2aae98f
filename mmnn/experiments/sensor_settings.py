"""``[sensor]``: every data path the mini reads, as a scenario file gives it.

Units are the same everywhere: latencies in seconds (a whole multiple of
the control step), rates in hertz (the control rate divided by a whole
number), encoder resolution in counts per revolution. The defaults are a
hardware-faithful cell; a scenario that wants ideal sensors says so for
each path.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from ..config import from_table
from ..errors import ScenarioError
from ..sensors.imu import STANDARD_GRAVITY

#: Keys of the former flat ``[sensor]`` table and where they went.
MIGRATED = {
    "noise_std": "[sensor.end_point] noise_m",
    "latency_steps": "[sensor.end_point] latency_s (in seconds)",
    "sample_rate": "[sensor.end_point] rate_hz",
    "velocity": "[sensor.end_point] velocity",
    "velocity_cutoff": "[sensor.end_point] velocity_cutoff_hz",
    "velocity_damping": "[sensor.end_point] velocity_damping",
    "encoder_resolution": "[sensor.macro_joints] / [sensor.mini_joints] "
    "counts_per_rev (counts per revolution)",
    "encoder_velocity_cutoff": "[sensor.macro_joints] / [sensor.mini_joints] "
    "velocity and velocity_cutoff_hz",
    "seed_offset": "[sensor.end_point] seed_offset",
}


#: Fewest encoder counts per revolution (0 aside): a coarser encoder reads
#: angles 22.5 degrees or more apart, and the mini's Jacobian at its
#: quantised angles is no longer the arm's.
MIN_COUNTS_PER_REV = 16


def _check_counts(counts, path: str) -> None:
    """``counts_per_rev``: 0 (no quantisation) or at least 16."""
    if isinstance(counts, bool) or not isinstance(counts, int):
        return  # the table reader names a wrong type
    if counts < 0 or 0 < counts < MIN_COUNTS_PER_REV:
        raise ScenarioError(
            f"[sensor.{path}] counts_per_rev = {counts}: must be 0 (no "
            f"quantisation) or at least {MIN_COUNTS_PER_REV} counts per revolution"
        )


@dataclass(frozen=True)
class EndPointSettings:
    """``[sensor.end_point]``: the external end-point sensor.

    Attributes:
        noise_m: white noise standard deviation per axis [m].
        latency_s: delivery delay [s].
        rate_hz: sample rate [Hz]; None for the control rate.
        velocity: ``"low_pass_differentiator"`` (estimated from the readings
            by the controller's
            :class:`~mmnn.controllers.processing.LowPassDifferentiator`) or
            ``"exact"`` (ideal sensor only).
        velocity_cutoff_hz: the estimator's cut-off [Hz].
        velocity_damping: the estimator's damping ratio.
        seed_offset: the noise seed is the scenario seed plus this.
    """

    noise_m: float = 10.0e-6
    latency_s: float = 0.002
    rate_hz: float | None = None
    velocity: str = "low_pass_differentiator"
    velocity_cutoff_hz: float = 30.0
    velocity_damping: float = 0.7071067811865476
    seed_offset: int = 1000

    def __post_init__(self):
        noise = self.noise_m
        if isinstance(noise, bool) or not isinstance(noise, int | float):
            return  # the table reader names a wrong type
        if not (math.isfinite(noise) and noise >= 0.0):
            raise ScenarioError(
                f"[sensor.end_point] noise_m = {noise!r}: must be a finite number "
                ">= 0 [m] (the noise's standard deviation per axis)"
            )


@dataclass(frozen=True)
class MacroJointSettings:
    """``[sensor.macro_joints]``: the macro's joints as the mini receives them.

    Attributes:
        rate_hz: the real-time interface's rate [Hz] (125 or 500 for UR RTDE,
            1000 for Franka FCI); None for the control rate.
        latency_s: delivery delay [s].
        counts_per_rev: encoder counts per revolution (0: no quantisation).
        velocity: ``"reported"`` (differenced and low-passed by the macro's
            controller, then sent), ``"differenced"`` (by the mini, from the
            delivered positions) or ``"exact"`` (ideal scenarios only).
        velocity_cutoff_hz: cut-off of that 2nd-order low-pass [Hz].
    """

    rate_hz: float | None = 1000.0
    latency_s: float = 0.001
    counts_per_rev: int = 2**20
    velocity: str = "reported"
    velocity_cutoff_hz: float = 200.0

    def __post_init__(self):
        _check_counts(self.counts_per_rev, "macro_joints")


@dataclass(frozen=True)
class MiniJointSettings:
    """``[sensor.mini_joints]``: the mini's own encoders.

    Attributes:
        rate_hz: sample rate [Hz]; None for the control rate.
        latency_s: delivery delay [s].
        counts_per_rev: encoder counts per revolution (0: no quantisation).
        velocity: ``"differenced"`` (backward difference, low-passed) or
            ``"exact"``.
        velocity_cutoff_hz: cut-off of the 2nd-order low-pass [Hz].
    """

    rate_hz: float | None = 1000.0
    latency_s: float = 0.0
    counts_per_rev: int = 2**20
    velocity: str = "differenced"
    velocity_cutoff_hz: float = 200.0

    def __post_init__(self):
        _check_counts(self.counts_per_rev, "mini_joints")


@dataclass(frozen=True)
class ImuSettings:
    """``[sensor.imu]``: an IMU at the mini's base (a good MEMS unit by default).

    Attributes:
        accel_noise_density: [m/s^2/sqrt(Hz)]; 150 ug/sqrt(Hz).
        gyro_noise_density: [rad/s/sqrt(Hz)]; 0.005 deg/s/sqrt(Hz).
        accel_bias_std: constant bias, standard deviation [m/s^2]; 1 mg.
        accel_bias_walk: bias random walk [m/s^2/sqrt(s)]; 20 ug/sqrt(s).
        gyro_bias_std: constant bias [rad/s]; 0.05 deg/s.
        gyro_bias_walk: bias random walk [rad/s/sqrt(s)]; 5e-4 deg/s/sqrt(s).
        bandwidth_hz: 2nd-order anti-alias cut-off [Hz].
        rate_hz: sample rate [Hz].
        latency_s: delivery delay [s].
        seed_offset: the noise seed is the scenario seed plus this.
    """

    accel_noise_density: float = 150.0e-6 * STANDARD_GRAVITY
    gyro_noise_density: float = math.radians(0.005)
    accel_bias_std: float = 1.0e-3 * STANDARD_GRAVITY
    accel_bias_walk: float = 20.0e-6 * STANDARD_GRAVITY
    gyro_bias_std: float = math.radians(0.05)
    gyro_bias_walk: float = math.radians(5.0e-4)
    bandwidth_hz: float = 250.0
    rate_hz: float = 1000.0
    latency_s: float = 0.001
    seed_offset: int = 2000


@dataclass(frozen=True)
class SensorSettings:
    """``[sensor]``: what the mini reads (hardware-faithful by default).

    Attributes:
        end_point: the external end-point sensor.
        macro_joints: the macro's joint readings (its real-time interface).
        mini_joints: the mini's own encoders.
        imu: a base IMU (``[sensor.imu]``); none by default.
    """

    end_point: EndPointSettings = field(default_factory=EndPointSettings)
    macro_joints: MacroJointSettings = field(default_factory=MacroJointSettings)
    mini_joints: MiniJointSettings = field(default_factory=MiniJointSettings)
    imu: ImuSettings | None = None

    @classmethod
    def from_table(cls, table: Mapping | None, where: str) -> SensorSettings:
        """Read ``[sensor]``, naming the new place of a former flat key."""
        for key in dict(table or {}):
            if key in MIGRATED:
                raise ScenarioError(f"{where} {key}: this key moved to {MIGRATED[key]}")
        return from_table(cls, table, where)
