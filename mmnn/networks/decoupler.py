r"""The adaptive RBF decoupler: NN of eq. (17), learned online.

At each control step the decoupler reads the selected, normalised inputs,
computes the activations :math:`\phi` (eqs. 18-19), adapts the weights with
the filtered error :math:`e_v` (eqs. 29-30), and returns
:math:`NN = w^T\phi`.

Order of update and use (``order``):

- ``"update_then_use"``: :math:`w_{k+1} = w_k + \Delta(\phi_k, e_{v,k})`,
  then :math:`NN_k = w_{k+1}^T\phi_k`. The output already contains this
  step's adaptation, a direct feedback of :math:`e_{v,k}` with gain
  :math:`\Gamma\,dt\,\phi^T\phi`.
- ``"use_then_update"``: :math:`NN_k = w_k^T\phi_k`, then update; the
  adaptation acts one step late.

The one-step delay is what limits the admissible adaptation gain: on the
paper's arm at 1 kHz with the default 3x3 grid (sigma = 0), the loop stays
stable up to :math:`\Gamma \approx 8.2\cdot10^3` with use-then-update and
up to :math:`\Gamma \approx 1.19\cdot10^6` with update-then-use, about 145
times more (``examples/admissible_gain.py``).
"""

from __future__ import annotations

import numpy as np

from .._validation import one_of
from ..errors import InvalidParameter
from ..interfaces import TaskErrors
from ..signals import Measurement
from ..stacking import Stacked
from ._kernels import batch_adapt_and_output
from .adaptation import SigmaModificationLaw
from .inputs import NetworkInputs
from .rbf import RBFNetwork

ORDERS = ("update_then_use", "use_then_update")


def peak_activation_energy(network: RBFNetwork) -> float:
    r"""Largest :math:`\phi^T\phi` at the network's centres (eqs. 18-19).

    Every unit's activation is 1 at its own centre, so this is at least 1;
    with overlapping units it is more (3.01 at the middle of a 3x3 grid).
    First environment.
    """
    return max(
        float(np.dot(phi, phi))
        for phi in map(network.compute_activations, network.centers[0])
    )


def check_adaptation_gain(network: RBFNetwork, law: SigmaModificationLaw) -> None:
    r"""Refuse a gain whose one-step adaptation loop is unstable at a centre.

    Over one step the correction changes by :math:`\Gamma\,dt\,\phi^T\phi
    \,e_v` and that change moves :math:`e_v` by :math:`dt` times it: the
    loop :math:`e_{k+1} = (2 - g)e_k - e_{k-1}`, with
    :math:`g = \Gamma\,dt^2\phi^T\phi`, has a root outside the unit
    circle once :math:`g > 4`, whatever the controller's damping (which
    only lowers the limit). On the paper's experiment A, whose state stays
    near the grid's middle, the limit is sharp: at 0.9 times it the network
    converges, at 1.05 times its correction chatters a hundred times larger
    (``tests/test_bad_inputs.py``).

    Raises:
        InvalidParameter: :math:`\Gamma\,dt^2 \max\phi^T\phi \ge 4` on
            some axis.
    """
    peak = peak_activation_energy(network)
    limit = 4.0 / (law.dt**2 * peak)
    worst = float(np.max(law.gain))
    if worst >= limit:
        raise InvalidParameter(
            "adaptation_gain",
            worst,
            f"above {limit:.3g} the adaptation's one-step loop is unstable "
            f"(Gamma dt^2 phi^T phi >= 4 with dt = {law.dt:g} s and phi^T phi = "
            f"{peak:.3g} at a centre); the paper's arm uses 1e4",
        )


class AdaptiveDecoupler(Stacked):
    """RBF network with online sigma-modification adaptation.

    Args:
        network: the RBF layer (holds the weights).
        law: the adaptation law.
        inputs: input selection and normalisation.
        order: ``"update_then_use"`` or ``"use_then_update"``.

    Attributes:
        activations: last activations phi, (N, n_units).
    """

    shared = ("order",)
    parts = ("network", "law", "inputs")

    def __init__(
        self,
        network: RBFNetwork,
        law: SigmaModificationLaw,
        inputs: NetworkInputs,
        order: str = "update_then_use",
    ):
        self.network = network
        self.law = law
        self.inputs = inputs
        check_adaptation_gain(network, law)
        self.order = one_of(order, ORDERS, "order")
        self.task_dim = network.n_outputs
        network.bind_inputs(inputs.mid, inputs.inv_half)
        self.n_env = 1
        self._allocate()

    def _allocate(self) -> None:
        self.activations = np.zeros((self.n_env, self.network.n_units))
        self._output = np.empty((self.n_env, self.task_dim))

    @property
    def weights(self) -> np.ndarray:
        """Output weights, (N, n_units, m)."""
        return self.network.weights

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        """NN of eq. (17) for this tick, adapting the weights (eqs. 29-30), (N, m).

        The inputs gathered (one compiled call), then the layer's
        activations, the law's update and the layer's output in one compiled
        call (the kernels of :meth:`RBFNetwork.compute_activations`,
        :meth:`SigmaModificationLaw.update` and
        :meth:`RBFNetwork.compute_output`).
        """
        network, law = self.network, self.law
        batch_adapt_and_output(
            network.raw_centers,
            network.raw_scale2,
            network.neg_inv_2s2,
            self.inputs.raw(measurement, task.x_r),
            network.weights,
            task.filtered_error,
            law.gain,
            law.sigma,
            law.dt,
            law.exact,
            self.order == "update_then_use",
            self.activations,
            self._output,
        )
        return self._output

    def reset(self) -> None:
        """Zero the weights and the inputs' memory."""
        self.network.reset()
        self.inputs.reset()
        self.activations[:] = 0.0
