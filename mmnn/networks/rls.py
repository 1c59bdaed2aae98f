r"""Recursive least squares with exponential forgetting and a bounded covariance.

For a linear-in-weights model :math:`y_k \approx W^T\psi_k` (one column of
:math:`W` per output, all sharing the regressor :math:`\psi`):

.. math::

    g = \frac{P\psi}{\mu + \psi^T P\psi},\qquad
    W \leftarrow W + g\,(y - W^T\psi)^T,\qquad
    P \leftarrow (P - g\,\psi^T P)/\mu,

with the forgetting factor :math:`\mu = 1 - dt/T` (memory of about T
seconds). Where the regressor is not exciting, forgetting inflates
:math:`P`; its trace is therefore capped at ``trace_max``.
"""

from __future__ import annotations

import numpy as np

from .._validation import positive


class RecursiveLeastSquares:
    """Shared-covariance RLS for several outputs.

    Args:
        n_features: regressor size n.
        n_outputs: number of outputs m.
        dt: sample period [s].
        memory: forgetting time T [s].
        initial_covariance: :math:`P_0 = p_0 I` (in units of weight^2 per
            output^2; sets how fast the first samples move the weights).
        trace_max: cap on trace(P); ``n * p0`` by default.

    Attributes:
        weights: W, (n, m).
        covariance: P, (n, n).
    """

    def __init__(
        self,
        n_features: int,
        n_outputs: int,
        dt: float,
        memory: float = 5.0,
        initial_covariance: float = 10.0,
        trace_max: float | None = None,
    ):
        self.n_features = int(n_features)
        self.n_outputs = int(n_outputs)
        self.forgetting = 1.0 - positive(dt, "dt") / positive(memory, "memory")
        self.initial_covariance = positive(initial_covariance, "initial_covariance")
        self.trace_max = (
            self.n_features * self.initial_covariance
            if trace_max is None
            else positive(trace_max, "trace_max")
        )
        self.weights = np.zeros((self.n_features, self.n_outputs))
        self.reset()

    def reset(self) -> None:
        """Zero the weights, restart the covariance at p0 I."""
        self.weights[:] = 0.0
        self.covariance = np.eye(self.n_features) * self.initial_covariance
        self._trace = self.initial_covariance * self.n_features

    def update(self, regressor: np.ndarray, target: np.ndarray) -> None:
        """One RLS step with the pair (psi (n,), y (m,))."""
        p_psi = self.covariance @ regressor
        gain = p_psi / (self.forgetting + regressor @ p_psi)
        self.weights += np.outer(gain, target - regressor @ self.weights)
        self.covariance -= np.outer(gain, p_psi)
        self.covariance /= self.forgetting
        # trace(P) without a pass over P: the update changes it by -g.Ppsi
        self._trace = (self._trace - gain @ p_psi) / self.forgetting
        if self._trace > self.trace_max:
            self.covariance *= self.trace_max / self._trace
            self._trace = self.trace_max
