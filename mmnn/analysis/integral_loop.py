r"""The linear prediction: a single wide RBF unit is pure integral action.

With one unit whose width dwarfs the normalised inputs, :math:`\phi \equiv 1`
and the paper's law (eqs. 29-30, :math:`\sigma = 0`) makes the network output
a pure integral of the measured filtered error,

.. math::

    NN(t) = k \int_0^t \hat e_v\,dt', \qquad k = \Gamma\,\phi^T\phi
    \quad [1/s^2],

so the mini's error loop (eq. 17 with :math:`\ddot e + K_d\dot e + K_p e = r -
NN`, ``docs/derivations.md``) is linear, driven by the true coupling
:math:`r(t)` (:func:`~mmnn.analysis.coupling_series`). For the full RBF layer
:math:`\Delta NN = \Gamma\,dt\,\phi^T\phi\,\hat e_v` at a fixed input, so
:math:`k = \Gamma\,\overline{\phi^T\phi}` is its *effective* integral gain.

Continuous time (one task axis, ideal sensors). With :math:`\dot e_v = -Q e_v
+ (r - NN)` and :math:`NN = (k/s + k\,dt)\,e_v` (update-then-use adds this
step's increment :math:`k\,dt\,e_v` at once):

.. math::

    e_v = \frac{s}{s^2 + (Q + k\,dt)s + k}\, r, \qquad
    e = \frac{e_v}{s + \lambda}, \qquad
    \frac{|e|_{NN=0}}{|e|} = \left|\frac{s^2 + (Q + k\,dt)s + k}{s(s+Q)}\right|
    _{s = j\omega}

(:func:`integral_attenuation`). To first order in dt the update-then-use
integrator :math:`k\,dt\,z/(z-1)` is :math:`k/s + k\,dt/2` and the
zero-order hold's half-step lag takes the :math:`k\,dt/2` back, so the term
:math:`k\,dt` slightly overstates the damping; the exact answer is the
discrete loop below. Below the resonance :math:`\sqrt{k}` the formula agrees
with it to the relative order :math:`(K_d + \omega)\,dt/2` of the neglected
hold lag of the PD terms (``tests/test_integral_loop.py``).

Discrete time: the loop the simulator runs (:class:`IntegralLoop`). At step
:math:`k` the mini controller reads :math:`\hat e_k, \hat{\dot e}_k`, holds its
torque over the step, and the end-point acceleration it produces is
:math:`\ddot e = a_k` with

.. math::

    \hat e_{v,k} &= \hat{\dot e}_k + \lambda \hat e_k, \\
    NN_k &= w_k + c\,k\,dt\,\hat e_{v,k}
        \quad (c = 1 \text{ update-then-use},\ 0 \text{ use-then-update}), \\
    a_k &= r_k - NN_k - K_p \hat e_k - K_d \hat{\dot e}_k, \\
    e_{k+1} &= e_k + dt\,\dot e_k + \tfrac12 dt^2 a_k, \qquad
    \dot e_{k+1} = \dot e_k + dt\,a_k, \qquad
    w_{k+1} = w_k + k\,dt\,\hat e_{v,k},

the exact zero-order-hold discretisation of the double integrator
:math:`\ddot e = a` (the proportional-derivative terms are held too, so this
is *not* the ZOH of the continuous closed loop :math:`\ddot e + K_d\dot e +
K_p e = u`). :math:`r_k` is the coupling at the start of the step, as
:func:`~mmnn.analysis.coupling_series` gives it; the exact law with
:math:`\sigma = 0` reduces to the update above. The sensor enters as

.. math::

    \hat e_k = e_{k-L} - n_{k-L}, \qquad
    \hat{\dot e}_k = H_d(z)\,\hat e_k \ \text{(low-pass differentiator)}
    \ \text{or}\ \dot e_k \ \text{(exact)},

with latency :math:`L` steps, white position noise :math:`n` [m] and the
differentiator of the controller's processing
(:func:`mmnn.controllers.processing.discretise_differentiator`), the same
matrices. What the prediction neglects: how :math:`r` itself changes when
the mini moves differently (through the macro's reaction, eq. 5), the
variation of the task-acceleration map within a step, and the leakage
:math:`\sigma`.

The gain limits that follow from this loop are in :mod:`.gain_limits`.
"""

from __future__ import annotations

import cmath
import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .._validation import non_negative, one_of, positive
from ..controllers.processing import discretise_differentiator
from ..errors import InvalidParameter, ShapeMismatch
from ..networks.decoupler import ORDERS
from ..sensors.sampling import latency_steps


@dataclass(frozen=True)
class IntegralLoop:
    r"""The sampled error loop of one task axis with an integral decoupler.

    See the module docstring for the equations. Every axis with the same gains
    obeys the same loop, so the methods accept one column per axis.

    Attributes:
        kp: the mini's task stiffness K_p [1/s^2].
        kd: the mini's task damping K_d [1/s].
        lam: the filtered-error bandwidth lambda [1/s].
        gain: integral gain k = Gamma phi^T phi [1/s^2]; 0 for no decoupler.
        dt: control period [s].
        order: ``"update_then_use"`` or ``"use_then_update"``.
        latency: end-point sensor latency [control steps].
        velocity_cutoff: cut-off of the low-pass differentiator [Hz]; None
            for the exact end-point velocity (then ``latency`` must be 0).
        velocity_damping: damping ratio of the differentiator.
    """

    kp: float
    kd: float
    lam: float
    gain: float
    dt: float = 1.0e-3
    order: str = "update_then_use"
    latency: int = 0
    velocity_cutoff: float | None = None
    velocity_damping: float = 2.0**-0.5

    def __post_init__(self):
        for name in ("kp", "kd", "lam", "dt"):
            positive(getattr(self, name), name)
        non_negative(self.gain, "gain")
        one_of(self.order, ORDERS, "order")
        if int(self.latency) != self.latency or self.latency < 0:
            raise InvalidParameter("latency", self.latency, "whole control steps >= 0")
        if self.velocity_cutoff is None:
            if self.latency:
                raise InvalidParameter(
                    "velocity_cutoff",
                    None,
                    "an exact velocity needs latency 0 (as the sensor suite does)",
                )
        else:
            positive(self.velocity_cutoff, "velocity_cutoff")
            positive(self.velocity_damping, "velocity_damping")

    @classmethod
    def from_scenario(cls, scenario, gain: float) -> IntegralLoop:
        """The loop of a :class:`~mmnn.experiments.Scenario`'s mini and sensor.

        Args:
            scenario: the scenario (its mini gains, dt, decoupler order and
                sensor are read; the gains must be the same on every axis).
            gain: integral gain k [1/s^2].

        The loop models the end-point sensor only; the joint readings are
        taken as exact.

        Raises:
            InvalidParameter: per-axis gains that differ, or a sensor sampled
                slower than the control rate (not modelled).
        """
        mini, sensor = scenario.mini_controller, scenario.sensor.end_point
        gains = {}
        for name in ("kp", "kd", "lam"):
            values = np.atleast_1d(np.asarray(getattr(mini, name), dtype=float))
            if not np.all(values == values[0]):
                raise InvalidParameter(
                    f"mini {name}", values.tolist(), "needs one value for every axis"
                )
            gains[name] = float(values[0])
        if sensor.rate_hz is not None and not math.isclose(
            sensor.rate_hz * scenario.dt, 1.0
        ):
            raise InvalidParameter(
                "[sensor.end_point] rate_hz",
                sensor.rate_hz,
                "the linear loop models a sensor sampled at the control rate",
            )
        estimated = sensor.velocity != "exact"
        return cls(
            **gains,
            gain=gain,
            dt=scenario.dt,
            order=scenario.decoupler.settings_of("rbf").order,
            latency=latency_steps(sensor.latency_s, scenario.dt, "latency_s"),
            velocity_cutoff=sensor.velocity_cutoff_hz if estimated else None,
            velocity_damping=sensor.velocity_damping,
        )

    def with_gain(self, gain: float) -> IntegralLoop:
        """The same loop with another integral gain [1/s^2]."""
        return dataclasses.replace(self, gain=gain)

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""Matrices of :math:`x_{k+1} = A x_k + B u_k`, :math:`e_k = C x_k`.

        The input is :math:`u = (r, n)`: the coupling [m/s^2] and the position
        noise of the reading [m]. The state is :math:`(e, \dot e)`, then the
        integral :math:`w` (absent when ``gain == 0``), the latency line
        (``latency`` entries), then the differentiator's two states.

        Returns:
            ``A`` (nx, nx), ``B`` (nx, 2), ``C`` (nx,).
        """
        dt, k = self.dt, float(self.gain)
        has_w = k > 0.0
        n_w = 1 if has_w else 0
        i_w = 2
        i_line = 2 + n_w
        i_est = i_line + self.latency
        nx = i_est + (2 if self.velocity_cutoff is not None else 0)

        def unit(i: int) -> np.ndarray:
            row = np.zeros(nx + 2)  # [state..., r, n]
            row[i] = 1.0
            return row

        r_in, n_in = unit(nx), unit(nx + 1)
        reading = unit(i_line + self.latency - 1) if self.latency else unit(0) - n_in
        if self.velocity_cutoff is None:
            rate = unit(1)
        else:
            rate = unit(i_est + 1)
        filtered = rate + self.lam * reading  # \hat e_v
        direct = 1.0 if self.order == "update_then_use" else 0.0
        output = (unit(i_w) + direct * k * dt * filtered) if has_w else 0.0 * r_in
        accel = r_in - output - self.kp * reading - self.kd * rate
        rows = np.zeros((nx, nx + 2))
        rows[0] = unit(0) + dt * unit(1) + 0.5 * dt * dt * accel
        rows[1] = unit(1) + dt * accel
        if has_w:
            rows[i_w] = unit(i_w) + k * dt * filtered
        if self.latency:
            rows[i_line] = unit(0) - n_in
            for j in range(1, self.latency):
                rows[i_line + j] = unit(i_line + j - 1)
        if self.velocity_cutoff is not None:
            phi, gamma = discretise_differentiator(
                self.velocity_cutoff, self.velocity_damping, dt
            )
            state = (unit(i_est), unit(i_est + 1))
            for i in range(2):
                rows[i_est + i] = (
                    phi[i, 0] * state[0] + phi[i, 1] * state[1] + gamma[i] * reading
                )
        c = np.zeros(nx)
        c[0] = 1.0
        return rows[:, :nx], rows[:, nx:], c

    def simulate(self, coupling, noise=None) -> np.ndarray:
        r"""Predicted true error :math:`e_k` from rest, driven by :math:`r_k`.

        Args:
            coupling: true coupling per step, (steps,) or (steps, m) [m/s^2],
                e.g. the no-decoupler run's :func:`coupling_series`.
            noise: position noise of the readings, same shape [m]; zero by
                default.

        Returns:
            The true error, same shape as ``coupling`` [m]; row k is the error
            at the start of step k (as ``SimulationLog.error``).
        """
        r = np.asarray(coupling, dtype=float)
        column = r.ndim == 1
        r2 = r[:, None] if column else r
        if r2.ndim != 2:
            raise ShapeMismatch("coupling", (r.shape[0], 1), r.shape)
        n2 = np.zeros_like(r2) if noise is None else np.asarray(noise, dtype=float)
        if n2.ndim == 1:
            n2 = n2[:, None]
        if n2.shape != r2.shape:
            raise ShapeMismatch("noise", r2.shape, n2.shape)
        a, b, c = self.state_space()
        x = np.zeros((a.shape[0], r2.shape[1]))
        out = np.empty_like(r2)
        b_r, b_n = b[:, :1], b[:, 1:]
        for step in range(r2.shape[0]):
            out[step] = c @ x
            x = a @ x + b_r * r2[step] + b_n * n2[step]
        return out[:, 0] if column else out

    def frequency_response(self, omega) -> np.ndarray:
        r"""Response from :math:`r` to :math:`e` at :math:`z = e^{j\omega dt}`.

        Args:
            omega: angular frequencies [rad/s], scalar or array.

        Returns:
            Complex gains [m per m/s^2], the shape of ``omega``.
        """
        a, b, c = self.state_space()
        eye = np.eye(a.shape[0])
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        b_r = b[:, 0]
        out = np.array(
            [c @ np.linalg.solve(cmath.exp(1j * x * self.dt) * eye - a, b_r) for x in w]
        )
        return out.reshape(np.shape(omega))

    def attenuation(self, omega) -> np.ndarray:
        r"""Discrete attenuation :math:`|e|_{k=0} / |e|` of a sinusoid in r."""
        none = self.with_gain(0.0).frequency_response(omega)
        return np.abs(none) / np.abs(self.frequency_response(omega))

    def spectral_radius(self) -> float:
        """Largest eigenvalue modulus of A; the loop is stable below 1."""
        return float(np.max(np.abs(np.linalg.eigvals(self.state_space()[0]))))

    def noise_gain(self) -> float:
        r"""Stationary RMS of the true error per unit white reading noise.

        With i.i.d. noise of standard deviation :math:`\sigma_n` [m] on the
        position reading of one axis, that axis' true error has RMS
        ``noise_gain() * sigma_n``: :math:`\sqrt{C P C^T}` with
        :math:`P = A P A^T + B_n B_n^T` (discrete Lyapunov equation, solved
        by vectorisation).

        Raises:
            InvalidParameter: the loop is unstable (no stationary RMS).
        """
        a, b, c = self.state_space()
        rho = float(np.max(np.abs(np.linalg.eigvals(a))))
        if not rho < 1.0:
            raise InvalidParameter(
                "gain", self.gain, f"the loop is unstable (spectral radius {rho:.6f})"
            )
        nx = a.shape[0]
        q = np.outer(b[:, 1], b[:, 1])
        p = np.linalg.solve(np.eye(nx * nx) - np.kron(a, a), q.ravel())
        return float(math.sqrt(max(c @ p.reshape(nx, nx) @ c, 0.0)))


def effective_gain(adaptation_gain: float, activations) -> float:
    r"""Effective integral gain :math:`k = \Gamma\,\overline{\phi^T\phi}`.

    Args:
        adaptation_gain: Gamma [1/s^2 per unit activation^2].
        activations: activations per step over the window of interest,
            (steps, n_units) (``RunResult.activations[mask]``).

    Returns:
        k [1/s^2].
    """
    phi = np.asarray(activations, dtype=float)
    if phi.ndim != 2 or phi.shape[0] == 0:
        raise ShapeMismatch("activations", (1, 1), phi.shape)
    return float(positive(adaptation_gain, "adaptation_gain")) * float(
        np.mean(np.sum(phi * phi, axis=1))
    )


def integral_attenuation(omega, gain: float, q_rate: float, dt: float):
    r"""Continuous-time attenuation of a sinusoid by the integral loop.

    .. math::

        \left|\frac{s^2 + (Q + k\,dt)s + k}{s(s+Q)}\right|_{s = j\omega}

    (module docstring). Below the resonance :math:`\sqrt k` it agrees with
    :meth:`IntegralLoop.attenuation` to the relative order
    :math:`(K_d + \omega)\,dt/2` of the neglected zero-order-hold lag of the
    proportional-derivative terms (1.4 % at 10 Hz for k = 2.9e4 at 1 kHz).

    Args:
        omega: angular frequency [rad/s], scalar or array (> 0).
        gain: integral gain k [1/s^2].
        q_rate: Q of Assumption 3 [1/s].
        dt: control period [s].

    Returns:
        RMS(no decoupler) / RMS(integral), the shape of ``omega``.
    """
    s = 1j * np.asarray(omega, dtype=float)
    k = float(gain)
    return np.abs((s * s + (q_rate + k * dt) * s + k) / (s * (s + q_rate)))
