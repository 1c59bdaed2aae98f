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

from .._jit import kernel
from .._validation import positive
from ..stacking import Stacked


class RecursiveLeastSquares(Stacked):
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
        weights: W, (N, n, m).
        covariance: P, (N, n, n).
    """

    shared = ("n_features", "n_outputs")
    env_fields = (
        "forgetting",
        "initial_covariance",
        "trace_max",
        "weights",
        "covariance",
        "_trace",
    )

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
        self.forgetting = np.array(
            [1.0 - positive(dt, "dt") / positive(memory, "memory")]
        )
        p0 = positive(initial_covariance, "initial_covariance")
        self.initial_covariance = np.array([p0])
        self.trace_max = np.array(
            [
                self.n_features * p0
                if trace_max is None
                else positive(trace_max, "trace_max")
            ]
        )
        self.weights = np.zeros((1, self.n_features, self.n_outputs))
        self.covariance = np.zeros((1, self.n_features, self.n_features))
        self._trace = np.zeros((1, 1))
        self.n_env = 1
        self.reset()

    def reset(self) -> None:
        """Zero the weights, restart the covariance at p0 I."""
        self.weights[:] = 0.0
        eye = np.eye(self.n_features)
        self.covariance[:] = eye[None] * self.initial_covariance[:, None, None]
        # trace(P), kept by the update without a pass over P
        self._trace[:, 0] = self.initial_covariance * self.n_features

    def update(self, regressor: np.ndarray, target: np.ndarray) -> None:
        """One RLS step of every environment with the pairs (psi (N, n), y (N, m))."""
        batch_rls_step(
            self.covariance,
            self.weights,
            self._trace,
            regressor,
            target,
            self.forgetting,
            self.trace_max,
        )


@kernel
def _rls_step(
    covariance, weights, trace, psi, y, forgetting, trace_max
):  # pragma: no cover - compiled
    r"""One exponentially forgetting RLS step, in place.

    .. math::

        g = \frac{P\psi}{\lambda + \psi^T P\psi},\quad
        W \mathrel{+}= g\,(y - W^T\psi)^T,\quad
        P \leftarrow (P - g\,(P\psi)^T)/\lambda,

    then P is scaled down if its trace exceeds ``trace_max``. The trace is
    carried in ``trace[0]``: the update changes it by :math:`-g^T P\psi`.
    """
    n, m = weights.shape
    p_psi = np.empty(n)
    for i in range(n):
        total = 0.0
        for j in range(n):
            total += covariance[i, j] * psi[j]
        p_psi[i] = total
    denominator = forgetting
    for i in range(n):
        denominator += psi[i] * p_psi[i]
    gain = p_psi / denominator
    for k in range(m):
        predicted = 0.0
        for i in range(n):
            predicted += psi[i] * weights[i, k]
        innovation = y[k] - predicted
        for i in range(n):
            weights[i, k] += gain[i] * innovation
    for i in range(n):
        for j in range(n):
            covariance[i, j] = (covariance[i, j] - gain[i] * p_psi[j]) / forgetting
    decrease = 0.0
    for i in range(n):
        decrease += gain[i] * p_psi[i]
    trace[0] = (trace[0] - decrease) / forgetting
    if trace[0] > trace_max:
        scale = trace_max / trace[0]
        for i in range(n):
            for j in range(n):
                covariance[i, j] *= scale
        trace[0] = trace_max


@kernel
def batch_rls_step(
    covariance, weights, trace, psi, y, forgetting, trace_max
):  # pragma: no cover - compiled
    """:func:`_rls_step` for each environment of a batch (rows of each array)."""
    for e in range(psi.shape[0]):
        _rls_step(
            covariance[e],
            weights[e],
            trace[e],
            psi[e],
            y[e],
            forgetting[e],
            trace_max[e],
        )
