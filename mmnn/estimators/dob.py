r"""Disturbance observer (DOB) in task space.

Under the mini's computed torque (eq. 17) the nominal task dynamics are a
double integrator, :math:`\ddot x = u + d` with :math:`u = a_{des} + NN`
the task acceleration the law commands and :math:`d = -r` the lumped
disturbance (the coupling, and whatever else the mini's model lacks). The
observer estimates it through a low-pass Q-filter,

.. math:: \hat d = Q(s)\,\left[s^2 y - u\right],\qquad
          Q(s) = \frac{\omega_q^n}{(s + \omega_q)^n},\ n \ge 2,

and cancels it, :math:`NN = -\hat d`; the residual disturbance is
:math:`(1 - Q)\,d` (Ohnishi's DOB, in the task space of a computed-torque
loop; e.g. Sariyildiz & Ohnishi, IEEE Trans. Ind. Electron. 62(3), 2015).

Discretisation. :math:`Q` is discretised by the bilinear transform,
:math:`Q_b(z)`, and so is :math:`s^2`, :math:`D_b(z)`. The command reaches
the measurement through the sampled double integrator with the command held
over each step, :math:`P(z) = \tfrac{dt^2}{2}\,z^{-1}(1 + z^{-1})/
(1 - z^{-1})^2`, and the sensor's latency :math:`z^{-L}`; the observer
passes the command through the same chain, so that it cancels exactly:

.. math::

    \hat d = Q_b D_b\, y - Q_b D_b P z^{-L} u
           = Q_b(z)\,\frac{2 z^{-1}}{1 + z^{-1}}\,z^{-L}\,d
           \equiv Q_{eff}(z)\, d.

Both filters are polynomial in :math:`z^{-1}` over :math:`Q_b`'s
denominator (:math:`Q_b`'s numerator holds :math:`(1 + z^{-1})^n`, which
cancels :math:`D_b`'s denominator). :meth:`DisturbanceObserver.transfer`
evaluates :math:`Q_{eff}(e^{j\omega dt})`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy  # scipy.signal loads on first use (tests/test_public_api.py)

from .._validation import positive
from ..errors import InvalidParameter
from ..filters import StreamingSOS
from ..interfaces import DecouplerContext, TaskErrors
from ..signals import Measurement
from ..stacking import Stacked
from ._signals import EndPointSignals, History


@dataclass(frozen=True)
class DOBSettings:
    r"""``[decoupler.dob]``: the task-space disturbance observer.

    Attributes:
        cutoff: Q-filter cut-off :math:`\omega_q / 2\pi` [Hz].
        order: Q-filter order n (binomial, >= 2).
        source: where the end-point is read (``"end_point"``: the external
            sensor; ``"joints"``: the joint readings through the mini's own
            model).
    """

    cutoff: float = 20.0
    order: int = 2
    source: str = "end_point"


class DisturbanceObserver(Stacked):
    r"""The observer :math:`\hat d = Q_b D_b y - Q_b D_b P z^{-L} u`, per task axis.

    Args:
        task_dim: number of task axes m.
        dt: control period [s].
        cutoff: Q-filter cut-off [Hz], below the Nyquist frequency.
        order: Q-filter order n >= 2.
    """

    shared = ("task_dim", "dt", "order")
    env_fields = ("cutoff", "_q")
    parts = ("_from_y", "_from_u")

    def __init__(self, task_dim: int, dt: float, cutoff: float, order: int = 2):
        self.task_dim = int(task_dim)
        self.dt = positive(dt, "dt")
        cutoff = positive(cutoff, "dob cutoff")
        if cutoff >= 0.5 / self.dt:
            raise InvalidParameter(
                "dob cutoff", cutoff, f"must be below Nyquist ({0.5 / self.dt:g} Hz)"
            )
        self.cutoff = np.array([cutoff])
        if int(order) != order or order < 2:
            raise InvalidParameter("dob order", order, "must be an integer >= 2")
        self.order = int(order)
        n, w = self.order, 2.0 * math.pi * cutoff
        b_q, a_q = scipy.signal.bilinear([w**n], np.poly(np.full(n, -w)), 1.0 / dt)
        gain = float(np.sum(b_q)) / 2.0**n  # b_q = gain (1 + z^-1)^n
        self._q = [(b_q, a_q)]
        ones = [1.0, 1.0]
        binomial = np.ones(1)
        for _ in range(n - 2):
            binomial = np.convolve(binomial, ones)
        # Q_b D_b: gain (2/dt)^2 (1 - z^-1)^2 (1 + z^-1)^(n-2) / a_q
        b_y = gain * (2.0 / dt) ** 2 * np.convolve([1.0, -2.0, 1.0], binomial)
        # Q_b D_b P without its z^-1 (the command history supplies the delay)
        b_u = 2.0 * gain * np.convolve(binomial, ones)
        self._from_y = StreamingSOS.from_transfer(b_y, a_q, self.task_dim)
        self._from_u = StreamingSOS.from_transfer(b_u, a_q, self.task_dim)
        self.n_env = 1
        self._allocate()
        self.reset()

    def _allocate(self) -> None:
        self._estimate = np.empty((self.n_env, self.task_dim))

    def reset(self) -> None:
        """Forget the filters' state (they restart at the next reading)."""
        self._started = False

    def estimate(self, y: np.ndarray, u_delayed: np.ndarray) -> np.ndarray:
        r"""The disturbance estimate :math:`\hat d` for this tick, (N, m) [m/s^2].

        Args:
            y: the measured position, (N, m) [m].
            u_delayed: the command of ``1 + latency`` steps ago, (N, m) [m/s^2].
        """
        if not self._started:  # at rest at the first reading
            self._from_y.reset(y)
            self._from_u.reset()
            self._started = True
        np.subtract(
            self._from_y.step(y), self._from_u.step(u_delayed), out=self._estimate
        )
        return self._estimate

    def transfer(self, frequency: float, latency: int = 0) -> complex:
        r""":math:`Q_{eff}(e^{j\omega dt})`, from the disturbance to its estimate.

        For a source ``latency`` control steps late (first environment).
        """
        z_inv = np.exp(-2j * math.pi * frequency * self.dt)
        b_q, a_q = self._q[0]
        q = np.polyval(b_q[::-1], z_inv) / np.polyval(a_q[::-1], z_inv)
        return complex(q * 2.0 * z_inv / (1.0 + z_inv) * z_inv**latency)


class DisturbanceObserverDecoupler(Stacked):
    """Cancels the disturbance a :class:`DisturbanceObserver` estimates.

    Args:
        observer: the observer.
        signals: where it reads the end-point.

    Attributes:
        weights: None (it learns no weights).
    """

    weights = None
    parts = ("observer", "signals", "_history")

    def __init__(self, observer: DisturbanceObserver, signals: EndPointSignals):
        self.observer = observer
        self.signals = signals
        self.task_dim = observer.task_dim
        self._history = History(self.task_dim)
        self.n_env = 1
        self._allocate()

    def _allocate(self) -> None:
        self._correction = np.empty((self.n_env, self.task_dim))
        self._command = np.empty((self.n_env, self.task_dim))

    def reset(self) -> None:
        """Forget the observer's state and the commands."""
        self.observer.reset()
        self._history.reset()

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        r""":math:`NN = -\hat d` for this tick, (N, m) [m/s^2]."""
        y, _ = self.signals.read(measurement)
        latency = self.signals.latency(measurement, self.observer.dt)
        self._history.ensure(latency + 1)
        d_hat = self.observer.estimate(y, self._history.ago(latency + 1))
        np.negative(d_hat, out=self._correction)
        np.add(task.desired_acceleration, self._correction, out=self._command)
        self._history.push(self._command)
        return self._correction


def build(settings: DOBSettings, context: DecouplerContext):
    """The DOB decoupler of ``settings`` for the context's arm."""
    signals = EndPointSignals(settings.source, context)
    observer = DisturbanceObserver(
        context.task_dim, context.dt, settings.cutoff, settings.order
    )
    return DisturbanceObserverDecoupler(observer, signals)
