r"""What the mini's controller makes of its readings, before its law reads them.

The hardware delivers samples when they arrive (:class:`mmnn.signals.Readings`);
the controller

- holds the latest received value of every data path;
- estimates the velocities the hardware does not send: the joints' of a
  path that sends positions only (:class:`JointVelocityEstimator`: the
  backward difference between deliveries, low-passed by a 2nd-order
  Butterworth filter), the end-point's (:class:`LowPassDifferentiator`);

and writes the result into its :class:`mmnn.signals.Measurement`. Its
velocity estimates start from rest: the controller cannot know the true
initial velocity (every shipped scenario starts at rest).

The low-pass differentiator is a second-order low-pass differentiator,

.. math::

    H(s) = \frac{\omega_c^2\, s}{s^2 + 2\zeta\omega_c s + \omega_c^2},

run as a state-variable filter on the held position readings and
discretised exactly for inputs held over each control step. Below the
cut-off it is a differentiator with a phase lag of

.. math::

    \varphi(\omega) = \operatorname{atan2}(2\zeta\omega_c\omega,\
        \omega_c^2 - \omega^2) + \omega\,dt/2,

the second term being the zero-order hold of the input; above it, it
attenuates the differentiated noise with :math:`\omega_c^2/\omega`.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from .._validation import below_nyquist, one_of, positive
from ..filters import StreamingSOS, butterworth_delay, butterworth_sections
from ..signals import Channel, Measurement, Readings
from ..stacking import Stacked
from ._kernels import difference_new, hold_readings, low_pass_differentiator

#: What a joint path sends as velocity (the hardware's ``velocity``):
#: ``"exact"`` and ``"reported"`` send one, ``"differenced"`` does not.
SENT = ("exact", "reported")


class JointVelocityEstimator(Stacked):
    """Joint velocities from positions delivered every ``period`` steps.

    The backward difference between deliveries (held in between), over the
    whole number of intervals between the samples' times (a lost sample
    does not double the estimate), through a 2nd-order Butterworth low-pass
    at the control rate.

    Args:
        n: number of joints.
        dt: control period [s].
        period: control steps between the path's samples.
        cutoff: the low-pass cut-off [Hz], below the Nyquist frequency.
    """

    shared = ("n", "dt", "interval")
    env_fields = ("cutoff", "_q_prev", "_t_prev", "_raw")
    parts = ("_filter",)

    def __init__(self, n: int, dt: float, period: int, cutoff: float):
        self.n = int(n)
        self.dt = positive(dt, "dt")
        self.interval = int(period) * self.dt
        cutoff = positive(cutoff, "velocity_cutoff")
        below_nyquist(cutoff, self.dt, "velocity_cutoff")
        self.cutoff = np.array([cutoff])
        self._filter = StreamingSOS(butterworth_sections(cutoff, self.dt), self.n)
        self._raw = np.zeros((1, self.n))
        self.n_env = 1
        self.reset()

    @property
    def delay(self) -> float:
        """How far the estimate lags the positions [s] (first environment).

        The filter's group delay and half the difference's interval.
        """
        return butterworth_delay(float(self.cutoff[0]), self.dt) + 0.5 * self.interval

    def reset(self) -> None:
        """Forget the positions and the filter (the estimate restarts at rest)."""
        self._q_prev = None
        self._t_prev = None

    def update(
        self, q: np.ndarray, fresh: np.ndarray, t: np.ndarray, out: np.ndarray
    ) -> None:
        """One control step; into ``out`` (N, n) [rad/s].

        Args:
            q: the held positions (N, n) [rad].
            fresh: whether each environment received a sample this tick (N,).
            t: when each held sample was taken (N,) [s]: a difference spans
                the whole number of the path's intervals between samples.
            out: the velocity estimates, written.
        """
        if self._q_prev is None:
            self._raw[:] = 0.0
            self._filter.reset()
            self._q_prev = np.array(q, dtype=float)
            self._t_prev = np.array(t, dtype=float)
        else:
            difference_new(
                q, self._q_prev, fresh, t, self._t_prev, self.interval, self._raw
            )
        out[:] = self._filter.step(self._raw)


def discretise_differentiator(
    cutoff: float, damping: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    r""":math:`\Phi` (2, 2) and :math:`\Gamma` (2,) of the low-pass differentiator.

    The exact discretisation, for an input held over the step, of the
    state filter :math:`\dot s = A s + b\,x` with
    :math:`A = [[0, 1], [-\omega_c^2, -2\zeta\omega_c]]`,
    :math:`b = (0, \omega_c^2)`.
    """
    w = 2.0 * math.pi * cutoff
    a = np.array([[0.0, 1.0], [-w * w, -2.0 * damping * w]])
    b = np.array([0.0, w * w])
    phi = scipy.linalg.expm(a * dt)
    gamma = np.linalg.solve(a, (phi - np.eye(2)) @ b)
    return phi, gamma


class LowPassDifferentiator(Stacked):
    """Second-order low-pass differentiator, one per task axis (module docstring).

    Args:
        task_dim: number of axes.
        cutoff: cut-off frequency f_c [Hz] (omega_c = 2 pi f_c).
        dt: control period [s].
        damping: damping ratio zeta (default 1/sqrt(2): Butterworth).
    """

    shared = ("task_dim", "dt")
    env_fields = ("cutoff", "damping", "_coefficients", "_state")

    def __init__(
        self, task_dim: int, cutoff: float, dt: float, damping: float = 2**-0.5
    ):
        self.task_dim = int(task_dim)
        self.cutoff = np.array([positive(cutoff, "velocity cutoff")])
        self.dt = positive(dt, "dt")
        below_nyquist(float(self.cutoff[0]), self.dt, "velocity cutoff")
        self.damping = np.array([positive(damping, "velocity damping")])
        phi, gamma = discretise_differentiator(
            float(self.cutoff[0]), float(self.damping[0]), self.dt
        )
        self._coefficients = np.concatenate((phi.ravel(), gamma))[None]
        self.n_env = 1
        self.reset()

    def phase_lag(self, frequency: float) -> float:
        """Design phase lag behind the true derivative at ``frequency`` [rad]."""
        w = 2.0 * math.pi * frequency
        wc = 2.0 * math.pi * float(self.cutoff[0])
        zeta = float(self.damping[0])
        return math.atan2(2.0 * zeta * wc * w, wc * wc - w * w) + w * self.dt / 2

    def reset(self) -> None:
        """Forget the filter state (it restarts at the next reading, at rest)."""
        self._state = None

    def update(self, x: np.ndarray, out: np.ndarray) -> None:
        """One step with the positions ``x`` (N, m); the velocity into ``out``."""
        if self._state is None:
            self._state = np.zeros((x.shape[0], self.task_dim, 2))
            self._state[:, :, 0] = x
        low_pass_differentiator(self._coefficients, self._state, x, out)


class ReadingProcessing(Stacked):
    """From the delivered samples to the :class:`~mmnn.signals.Measurement`.

    Args:
        n_macro: number of macro joints.
        n_mini: number of mini joints.
        task_dim: task dimension m.
        dt: control period [s].
        macro_velocity: what the macro's path sends as velocity
            (``"exact"``, ``"reported"`` or ``"differenced"``).
        mini_velocity: the same for the mini's encoders.
        macro_estimator: the estimate of a ``"differenced"`` macro path.
        mini_estimator: the estimate of a ``"differenced"`` mini path.
        end_point_velocity: the end-point velocity estimate, or None when
            the sensor sends the exact velocity (an ideal sensor only).
        imu: whether the cell has a base IMU.
    """

    shared = (
        "n_macro",
        "n_mini",
        "task_dim",
        "dt",
        "macro_velocity",
        "mini_velocity",
        "imu",
    )
    parts = ("macro_estimator", "mini_estimator", "end_point_velocity")

    def __init__(
        self,
        n_macro: int,
        n_mini: int,
        task_dim: int,
        dt: float,
        macro_velocity: str = "exact",
        mini_velocity: str = "exact",
        macro_estimator: JointVelocityEstimator | None = None,
        mini_estimator: JointVelocityEstimator | None = None,
        end_point_velocity: LowPassDifferentiator | None = None,
        imu: bool = False,
    ):
        self.n_macro, self.n_mini, self.task_dim = int(n_macro), int(n_mini), task_dim
        self.dt = positive(dt, "dt")
        self.macro_velocity = one_of(
            macro_velocity, ("exact", "reported", "differenced"), "macro velocity"
        )
        self.mini_velocity = one_of(
            mini_velocity, ("exact", "reported", "differenced"), "mini velocity"
        )
        for source, estimator, name in (
            (self.macro_velocity, macro_estimator, "macro"),
            (self.mini_velocity, mini_estimator, "mini"),
        ):
            if (source == "differenced") != (estimator is not None):
                raise ValueError(
                    f"the {name} joints' velocity is {source!r}: an estimator is "
                    "needed exactly for 'differenced'"
                )
        self.macro_estimator = macro_estimator
        self.mini_estimator = mini_estimator
        self.end_point_velocity = end_point_velocity
        self.imu = bool(imu)
        self.n_env = 1
        self._allocate()

    def _allocate(self) -> None:
        n = self.n_env
        self._no_imu = Channel((("accel", 3), ("gyro", 3)), n)
        self._no_imu_out = np.empty((n, 0))
        self._sends = np.array(
            [
                self.macro_velocity in SENT,
                self.mini_velocity in SENT,
                self.end_point_velocity is None,
            ]
        )

    def measurement(self) -> Measurement:
        """An empty :class:`~mmnn.signals.Measurement` of this layout."""
        return Measurement(
            self.n_macro, self.n_mini, self.task_dim, self.imu, self.n_env
        )

    def readings(self) -> Readings:
        """Empty :class:`~mmnn.signals.Readings` of this layout."""
        return Readings(self.n_macro, self.n_mini, self.task_dim, self.imu, self.n_env)

    def reset(self) -> None:
        """Forget every estimate."""
        for part in (
            self.macro_estimator,
            self.mini_estimator,
            self.end_point_velocity,
        ):
            if part is not None:
                part.reset()

    def process(self, t: float, readings: Readings, out: Measurement) -> None:
        """Hold what arrived, estimate the velocities; write ``out`` for this tick.

        The readings are marked read (their ``fresh`` flags cleared).
        """
        macro, mini, end_point = (
            readings.macro_joints,
            readings.mini_joints,
            readings.end_point,
        )
        imu = readings.imu if readings.imu is not None else self._no_imu
        hold_readings(
            macro.value,
            macro.fresh,
            macro.t,
            mini.value,
            mini.fresh,
            mini.t,
            end_point.value,
            end_point.fresh,
            end_point.t,
            imu.value,
            imu.fresh,
            imu.t,
            self._sends,
            t,
            self.dt,
            out.q,
            out.v,
            out.x,
            out.xd,
            out.imu if out.imu is not None else self._no_imu_out,
            out.fresh,
            out.sample_t,
            out.arrival_t,
            out.latency,
        )
        if self.macro_estimator is not None:
            self.macro_estimator.update(
                out.q_macro, out.fresh[:, 0], out.sample_t[:, 0], out.v_macro
            )
        if self.mini_estimator is not None:
            self.mini_estimator.update(
                out.q_mini, out.fresh[:, 1], out.sample_t[:, 1], out.v_mini
            )
        if self.end_point_velocity is not None:
            self.end_point_velocity.update(out.x, out.xd)
        out.t[:] = t

    def describe(self, e: int = 0) -> dict:
        """Environment ``e``'s velocity estimates, for the results' sensor record."""
        ep = self.end_point_velocity
        return {
            "end_point": {
                "velocity": "exact" if ep is None else "low_pass_differentiator",
                "velocity_cutoff_hz": None if ep is None else float(ep.cutoff[e]),
            },
            "macro_joints": None
            if self.macro_estimator is None
            else float(self.macro_estimator.cutoff[e]),
            "mini_joints": None
            if self.mini_estimator is None
            else float(self.mini_estimator.cutoff[e]),
        }
