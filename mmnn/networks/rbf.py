r"""Radial-basis-function network with fixed centres (eqs. 18-19).

One hidden layer of Gaussian units with fixed centres :math:`c_j` and widths
:math:`s_j` in the normalised input space, and adaptive output weights:

.. math::

    \phi_j(z) = \exp\left(-\frac{\lVert z - c_j\rVert^2}{2 s_j^2}\right),
    \qquad NN_k = w_k^T \phi \quad (k = x, y[, z]).

The paper gives each task axis its own network (:math:`\phi_x, \phi_y`). With
the same inputs, centres and widths these activations coincide, so mmnn
computes :math:`\phi` once and keeps one weight column per axis: ``weights``
is ``(n_units, m)``, column k is :math:`w_k`.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_matrix
from ..errors import InvalidParameter
from ..stacking import Stacked
from ._kernels import batch_gaussians, gaussians, weighted_sum


class RBFNetwork(Stacked):
    """Gaussian RBF layer with one output per task axis.

    Args:
        centers: unit centres in normalised input space, (n_units, d).
        widths: Gaussian widths s_j, scalar or (n_units,) (normalised units).
        n_outputs: number of outputs m (task axes).
        bias: add a constant unit (activation 1) to the layer.

    Attributes:
        centers: the centres, (N, n, d) (one layer per environment).
        weights: output weights w, (N, n_units [+1], m); zero at start.
        raw_centers: the centres in raw input units, (N, n, d); set by
            :meth:`bind_inputs` (the normalised centres until then).
        raw_scale2: squared normalisation scale per input, (N, d); ones
            until :meth:`bind_inputs`.
        neg_inv_2s2: :math:`-1/(2 s_j^2)` per unit, (N, n).
    """

    shared = ("n_units", "input_dim", "n_outputs", "bias")
    env_fields = (
        "centers",
        "widths",
        "neg_inv_2s2",
        "raw_centers",
        "raw_scale2",
        "unit_scale2",
        "weights",
    )

    def __init__(self, centers, widths, n_outputs: int, bias: bool = False):
        centers = np.asarray(centers, dtype=float)
        if centers.ndim != 2 or centers.shape[0] < 1:
            raise InvalidParameter("centers", centers.shape, "need (n_units, d)")
        centers = as_matrix(centers, centers.shape, "centers")
        widths = np.asarray(widths, dtype=float)
        if widths.ndim == 0:
            widths = np.full(centers.shape[0], float(widths))
        elif widths.shape != (centers.shape[0],):
            raise InvalidParameter(
                "widths",
                widths.shape,
                f"needs a scalar or one per unit ({centers.shape[0]})",
            )
        if not np.all(np.isfinite(widths)) or np.any(widths <= 0.0):
            raise InvalidParameter("widths", widths, "every width must be > 0")
        if int(n_outputs) < 1:
            raise InvalidParameter("n_outputs", n_outputs, "must be >= 1")
        self.centers = centers[None].copy()
        self.widths = widths[None].copy()
        self.n_outputs = int(n_outputs)
        self.bias = bool(bias)
        self.input_dim = centers.shape[1]
        self.n_units = centers.shape[0] + (1 if self.bias else 0)
        self.neg_inv_2s2 = -0.5 / (self.widths * self.widths)
        self.unit_scale2 = np.ones((1, self.input_dim))
        self.raw_centers = self.centers
        self.raw_scale2 = self.unit_scale2
        self.weights = np.zeros((1, self.n_units, self.n_outputs))
        self.n_env = 1
        self._allocate()

    def _allocate(self) -> None:
        self._phi = np.empty((self.n_env, self.n_units))

    def compute_activations(self, z: np.ndarray) -> np.ndarray:
        r"""Activations :math:`\phi(z)` (eqs. 18-19) of normalised inputs.

        Args:
            z: normalised inputs, (N, d), or (d,) for the first environment.

        Returns:
            (N, n_units) (a buffer of the layer's), or (n_units,) for (d,)
            inputs (a new array). Each is in (0, 1]; a bias unit is 1.
        """
        if np.ndim(z) == 1:
            phi = np.empty(self.n_units)
            gaussians(self.centers[0], self.unit_scale2[0], self.neg_inv_2s2[0], z, phi)
            return phi
        batch_gaussians(self.centers, self.unit_scale2, self.neg_inv_2s2, z, self._phi)
        return self._phi

    def bind_inputs(self, mid: np.ndarray, inv_half: np.ndarray) -> None:
        r"""Fold an input normalisation :math:`z = (u - mid)\,s` into the layer.

        Afterwards the decoupler's step takes the raw inputs u: with centres
        mapped back to raw units, :math:`c^u = mid + c/s`, the squared
        distance is :math:`\sum_i s_i^2 (c^u_{ji} - u_i)^2`, which saves the
        normalisation's array operations in the control loop.

        Args:
            mid: the inputs' range middles, (N, d).
            inv_half: their inverse half-widths, (N, d).
        """
        self.raw_centers = mid[:, None, :] + self.centers / inv_half[:, None, :]
        self.raw_scale2 = inv_half * inv_half

    def compute_output(self, activations: np.ndarray) -> np.ndarray:
        r"""Network output :math:`w^T\phi` (eqs. 18-19) of environment 0, (m,)."""
        out = np.empty(self.n_outputs)
        weighted_sum(self.weights[0], activations, out)
        return out

    def reset(self) -> None:
        """Zero the output weights."""
        self.weights[:] = 0.0
