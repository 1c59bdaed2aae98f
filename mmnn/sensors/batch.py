r"""Several runs' sensor suites read together: the batched loop's form.

:class:`BatchedSensors` reads ``N`` :class:`~.suite.SensorSuite` s of runs
stepped together (:mod:`mmnn.simulation.batch`), each environment's
readings computed with the operations its own suite uses, in the same
order, so the readings are the same bit for bit
(``tests/test_batch_realistic.py``):

- joint paths (:class:`~.joints.JointReadings`): quantisation, the
  reported or differenced velocity through the same compiled
  second-order-section step (:func:`mmnn.filters.batch_sos_step`), sampling,
  latency and hold;
- the end-point sensor (:class:`~.end_point.EndPointSensor`): each run's own
  noise generator, restarted from its seed (its draws taken a block at a
  time; numpy's generators give the same numbers in blocks as one sample at a
  time), latency and hold;
- the low-pass differentiator (:class:`~.velocity.LowPassDifferentiator`).

What it supports: suites without an IMU whose data paths share their
timing across the batch (rate, latency, velocity source: one delivery
schedule for all); :func:`sensor_signature` says what must be shared,
:func:`sensor_obstacle` what keeps a suite out. Parameters (noise,
resolution, filter cut-offs, seeds) may differ between environments.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import scipy  # scipy.signal loads on first use (tests/test_public_api.py)

from ..filters import batch_sos_step
from .ideal import IdealSensor
from .sampling import SampledChannel
from .suite import SensorSuite

#: Noise samples drawn ahead per environment.
NOISE_BLOCK = 1024


def sensor_obstacle(sensor) -> str | None:
    """Why a run's sensors cannot be read in a batch; None if they can."""
    if isinstance(sensor, IdealSensor):
        return None
    if not isinstance(sensor, SensorSuite):
        return f"the sensor {type(sensor).__name__}"
    if sensor.imu is not None:
        return "a base IMU"
    return None


def _path_signature(path) -> tuple | None:
    if path is None:
        return None
    return (path.n, path.period, path.latency, path.velocity, path.resolution == 0.0)


def sensor_signature(sensor) -> tuple:
    """What runs reading their sensors in one batch must share (their timing)."""
    if isinstance(sensor, IdealSensor):
        return ("ideal",)
    ep = sensor.end_point
    return (
        "suite",
        ep.task_dim,
        ep.latency,
        ep.sample_period,
        sensor.velocity_estimator is None,
        _path_signature(sensor.macro_joints),
        _path_signature(sensor.mini_joints),
    )


class _Channel(SampledChannel):
    """A :class:`~.sampling.SampledChannel` of (N, w) samples: one schedule for all."""

    def keep(self, mask: np.ndarray) -> None:
        self._queue = deque((due, taken, v[mask]) for due, taken, v in self._queue)
        if self._held is not None:
            self._held = self._held[mask]


class _Joints:
    """The :class:`~.joints.JointReadings` of one data path, for every environment."""

    def __init__(self, paths):
        first = paths[0]
        self.n, self.dt = first.n, first.dt
        self.period, self.velocity = first.period, first.velocity
        self.resolution = np.array([p.resolution for p in paths])
        self._quantised = bool(self.resolution[0] != 0.0)
        self._channel = _Channel(first.period, first.latency)
        self._q_prev = None
        self._raw = None
        if self.velocity != "exact":
            sos = [
                scipy.signal.butter(2, p.velocity_cutoff, fs=1.0 / p.dt, output="sos")
                for p in paths
            ]
            # the same arrays StreamingSOS derives from its sections
            self._sos = np.stack(
                [np.ascontiguousarray(s[:, [0, 1, 2, 4, 5]]) for s in sos]
            )
            self._zi = np.stack([scipy.signal.sosfilt_zi(s) for s in sos])
            self._states = np.zeros((len(paths), sos[0].shape[0], 2, self.n))

    def quantise(self, q: np.ndarray) -> np.ndarray:
        if not self._quantised:
            return q
        res = self.resolution[:, None]
        return np.round(q / res) * res

    def read(self, step: int, q: np.ndarray, v: np.ndarray):
        q_count = self.quantise(q)
        if self.velocity == "reported":
            v_sent = self._differenced(q_count, v, self.dt)
        else:
            v_sent = v
        held = self._channel.read(
            step, lambda: np.concatenate((q_count, v_sent), axis=1)
        )
        q_read, v_read = held[:, : self.n], held[:, self.n :]
        if self.velocity == "differenced":
            interval = self.period * self.dt
            v_read = self._differenced(q_read, v_read, interval, self._channel.fresh)
        return q_read, v_read

    def _differenced(self, q, v_start, interval, new: bool = True):
        if self._q_prev is None:
            self._raw = np.array(v_start, dtype=float)
            self._states[:] = self._zi[:, :, :, None] * self._raw[:, None, None, :]
        elif new:
            self._raw = (q - self._q_prev) / interval
        if new:
            self._q_prev = q
        y = np.empty_like(self._raw)
        batch_sos_step(self._sos, self._states, self._raw, y)
        return y

    def keep(self, mask: np.ndarray) -> None:
        self.resolution = self.resolution[mask]
        self._channel.keep(mask)
        for name in ("_q_prev", "_raw", "_sos", "_zi", "_states"):
            value = getattr(self, name, None)
            if value is not None:
                setattr(self, name, value[mask])


class _EndPoint:
    """The :class:`~.end_point.EndPointSensor` s and velocity estimators of a batch."""

    def __init__(self, suites):
        sensors = [s.end_point for s in suites]
        self.m = sensors[0].task_dim
        self.noise_std = np.array([s.noise_std for s in sensors])[:, None]
        self._rngs = [np.random.default_rng(s.seed) for s in sensors]
        self._noise = np.empty((len(sensors), 0, self.m))
        self._used = 0
        self._channel = _Channel(sensors[0].sample_period, sensors[0].latency)
        estimators = [s.velocity_estimator for s in suites]
        self.estimated = estimators[0] is not None
        if self.estimated:
            coefficients = np.array([e._phi + e._gamma for e in estimators])
            self._c = [coefficients[:, i : i + 1] for i in range(6)]
            self._pos = self._vel = None

    def _draw(self) -> np.ndarray:
        if self._used == self._noise.shape[1]:
            self._noise = np.stack(
                [rng.standard_normal((NOISE_BLOCK, self.m)) for rng in self._rngs]
            )
            self._used = 0
        noise = self._noise[:, self._used]
        self._used += 1
        return noise

    def read(self, step: int, x: np.ndarray, xd: np.ndarray):
        x_read = self._channel.read(step, lambda: x + self.noise_std * self._draw())
        if not self.estimated:
            return x_read, xd
        if self._pos is None:
            self._pos, self._vel = x_read.copy(), np.zeros_like(x_read)
        p00, p01, p10, p11, g0, g1 = self._c
        pos, vel = self._pos, self._vel
        self._pos = p00 * pos + p01 * vel + g0 * x_read
        self._vel = p10 * pos + p11 * vel + g1 * x_read
        return x_read, vel

    def keep(self, mask: np.ndarray) -> None:
        self.noise_std = self.noise_std[mask]
        self._rngs = [r for r, k in zip(self._rngs, mask, strict=True) if k]
        self._noise = self._noise[mask]
        self._channel.keep(mask)
        if self.estimated:
            self._c = [c[mask] for c in self._c]
            if self._pos is not None:
                self._pos, self._vel = self._pos[mask], self._vel[mask]


class BatchedSensors:
    """The sensors of ``N`` runs of one batch (see the module docstring).

    Args:
        sensors: each run's sensor (an :class:`~.ideal.IdealSensor` or a
            :class:`~.suite.SensorSuite`), with equal :func:`sensor_signature`.
        n_macro: number of macro joints.

    Attributes:
        exact: the readings are the true state (ideal sensors).
    """

    def __init__(self, sensors, n_macro: int):
        sensors = list(sensors)
        signatures = {sensor_signature(s) for s in sensors}
        if len(signatures) != 1 or any(sensor_obstacle(s) for s in sensors):
            raise ValueError("these sensors cannot be read in one batch")
        self.nm = int(n_macro)
        self.exact = isinstance(sensors[0], IdealSensor)
        if self.exact:
            return
        self.end_point = _EndPoint(sensors)  # each run's noise from its seed
        self.macro = None
        self.mini = None
        if sensors[0].macro_joints is not None:
            self.macro = _Joints([s.macro_joints for s in sensors])
        if sensors[0].mini_joints is not None:
            self.mini = _Joints([s.mini_joints for s in sensors])

    def measure(self, step: int, q, v, x, xd):
        """Readings at control step ``step`` of the true states, (N, ...) each.

        Returns:
            ``(q, v, x, xd)`` as read: joint positions [rad] and velocities
            [rad/s] (macro first), end-point position [m] and velocity [m/s].
        """
        if self.exact:
            return q, v, x, xd
        nm = self.nm
        q_read, v_read = q, v
        if self.macro is not None or self.mini is not None:
            qm, vm = self._path(self.macro, step, q[:, :nm], v[:, :nm])
            qn, vn = self._path(self.mini, step, q[:, nm:], v[:, nm:])
            q_read = np.concatenate((qm, qn), axis=1)
            v_read = np.concatenate((vm, vn), axis=1)
        x_read, xd_read = self.end_point.read(step, x, xd)
        return q_read, v_read, x_read, xd_read

    @staticmethod
    def _path(path, step, q, v):
        return (q, v) if path is None else path.read(step, q, v)

    def keep(self, mask: np.ndarray) -> None:
        """Drop the environments ``mask`` leaves out."""
        if self.exact:
            return
        for part in (self.end_point, self.macro, self.mini):
            if part is not None:
                part.keep(mask)
