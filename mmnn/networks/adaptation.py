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

import numpy as np

from .._validation import non_negative, one_of, positive, positive_vector
from ..stacking import Stacked
from ._kernels import sigma_modification_step

INTEGRATIONS = ("exact", "euler")


class SigmaModificationLaw(Stacked):
    """Discrete-time form of eqs. (29)-(30), one column of weights per axis.

    Args:
        gain: adaptation gain Gamma, scalar or one per task axis
            [(m/s^2) / (m/s) / s = 1/s^2 per unit activation^2].
        sigma: leakage sigma [s/m] (sigma * |e_v| is dimensionless).
        dt: control period [s].
        n_outputs: number of task axes m.
        integration: ``"exact"`` or ``"euler"`` (see the module docstring).

    Attributes:
        gain: (N, m) per environment.
        sigma: (N,) per environment.
        exact: True for the exact zero-order-hold solution.
    """

    shared = ("dt", "integration")
    env_fields = ("gain", "sigma")

    def __init__(
        self,
        gain,
        sigma: float,
        dt: float,
        n_outputs: int,
        integration: str = "exact",
    ):
        self.gain = positive_vector(gain, n_outputs, "adaptation_gain")[None]
        self.sigma = np.array([non_negative(sigma, "sigma")])
        self.dt = positive(dt, "dt")
        self.integration = one_of(integration, INTEGRATIONS, "integration")
        self.exact = self.integration == "exact"
        self.n_env = 1

    def update(
        self, weights: np.ndarray, activations: np.ndarray, filtered_error: np.ndarray
    ) -> None:
        """Advance environment 0's ``weights`` (n_units, m) one step (eqs. 29-30)."""
        sigma_modification_step(
            weights,
            activations,
            filtered_error,
            self.gain[0],
            float(self.sigma[0]),
            self.dt,
            self.exact,
        )
