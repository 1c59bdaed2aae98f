r"""Weight adaptation with sigma-modification (eqs. 29-30).

.. math::

    \dot w_k = \Gamma_k \phi\, e_{v,k} - \sigma\,\Gamma_k\, |e_{v,k}|\, w_k,
    \qquad e = x_r - x,\quad e_v = \dot e + \lambda e.

With :math:`e = x_r - x` the ``+`` sign on :math:`\Gamma\phi e_v` is the
stabilising one (eq. 34 cancels the cross term :math:`e_v\bar w^T\phi`).

Over one control step the inputs are held (zero-order hold), so the law is a
linear ODE :math:`\dot w = a - b w` with :math:`a = \Gamma\phi e_v` and
:math:`b = \sigma\Gamma|e_v| \ge 0`. Two integrators are offered:

- ``"exact"`` (default): the exact solution over the step,
  :math:`w^+ = e^{-b\,dt} w + \frac{1 - e^{-b\,dt}}{b} a`. The leakage can
  never overshoot, whatever :math:`b\,dt`.
- ``"euler"``: explicit Euler, :math:`w^+ = w + dt(a - b w)`, the textbook
  discretisation. Its leakage factor :math:`1 - b\,dt` flips sign past
  :math:`b\,dt = 1` and diverges past :math:`b\,dt = 2`.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from .._validation import non_negative, one_of, positive, positive_vector

INTEGRATIONS = ("exact", "euler")


class SigmaModificationLaw:
    """Discrete-time form of eqs. (29)-(30), one column of weights per axis.

    Args:
        gain: adaptation gain Gamma, scalar or one per task axis
            [(m/s^2) / (m/s) / s = 1/s^2 per unit activation^2].
        sigma: leakage sigma [s/m] (sigma * |e_v| is dimensionless).
        dt: control period [s].
        n_outputs: number of task axes m.
        integration: ``"exact"`` or ``"euler"`` (see the module docstring).
    """

    def __init__(
        self,
        gain,
        sigma: float,
        dt: float,
        n_outputs: int,
        integration: str = "exact",
    ):
        self.gain = positive_vector(gain, n_outputs, "adaptation_gain")
        self.sigma = non_negative(sigma, "sigma")
        self.dt = positive(dt, "dt")
        self.integration = one_of(integration, INTEGRATIONS, "integration")
        self._exact = integration == "exact"
        #: ``(gain, sigma, dt, exact)`` for :func:`sigma_modification_step`.
        self.kernel_args = (self.gain, self.sigma, self.dt, self._exact)

    def update(
        self, weights: np.ndarray, activations: np.ndarray, filtered_error: np.ndarray
    ) -> None:
        """Advance ``weights`` (n_units, m) by one step, in place (eqs. 29-30)."""
        sigma_modification_step(weights, activations, filtered_error, *self.kernel_args)


@kernel
def sigma_modification_step(
    weights, phi, e_v, gain, sigma, dt, exact
):  # pragma: no cover - compiled
    """One step of eqs. (29)-(30) on ``weights`` (n, m), in place.

    Args:
        weights: (n, m) weights, column k for task axis k.
        phi: (n,) activations, held over the step.
        e_v: (m,) filtered error, held over the step [m/s].
        gain: (m,) adaptation gain per axis.
        sigma: leakage [s/m].
        dt: step [s].
        exact: exact solution of the held linear ODE if True, explicit Euler
            otherwise (see the module docstring).
    """
    n, m = weights.shape
    for k in range(m):
        leak = sigma * gain[k] * abs(e_v[k])  # b = sigma Gamma |e_v|  [1/s]
        x = leak * dt
        if exact:
            if x > 1e-12:
                # w+ = e^{-b dt} w + (1 - e^{-b dt}) / b * Gamma phi e_v
                decay = math.exp(-x)
                drive = -math.expm1(-x) / leak * gain[k] * e_v[k]
            else:
                decay = 1.0
                drive = dt * gain[k] * e_v[k]
        else:
            # w+ = (1 - b dt) w + dt Gamma phi e_v
            decay = 1.0 - x
            drive = dt * gain[k] * e_v[k]
        for j in range(n):
            w = weights[j, k]
            if sigma > 0.0:
                w = w * decay
            weights[j, k] = w + phi[j] * drive
