r"""The default decoupler's regressor: the coupling as the mini's own model shapes it.

The coupling the mini's law leaves is affine in the macro's joint
accelerations (eqs. 5, 20):

.. math::

    r = A(q)\,\ddot\theta_1 + b(q, \dot q),\qquad
    A = J_2 M_{22}^{-1} M_{21} - J_1,\quad
    b = J_2 M_{22}^{-1}\Delta C - (\dot J\dot q - \dot J\dot q|_{\dot\theta_1 = 0}),

and the mini's own model (its inertias, the macro's kinematics) gives
:math:`A` and :math:`b` at the joint readings
(:meth:`mmnn.MiniModels.coupling_sensitivity`). The regressor holds each
term of that prediction separately, one per task axis k and macro joint j,

.. math::

    \psi_k = [\,A_{kj}\,\hat a_j\ (j);\ \ b_k;\ \
        A_{kj}\,\hat{\dot a}_j\,\tau_\ell\ (j)\,]\quad\text{for axis } k,

with :math:`\hat a` the macro's acceleration carried over the readings' age
to the coming step (:class:`~mmnn.estimators.acceleration.AccelerationPredictor`)
and, with ``lead``, its rate :math:`\hat{\dot a}` scaled by a time
:math:`\tau_\ell`: a weight on it moves the term's timing by a fraction of
:math:`\tau_\ell` (what the acceleration's prediction over its lag gets
wrong). Every entry is an acceleration at the end-point [m/s^2], in the
units of the coupling it predicts; the weights that turn it back into the
prediction are ones on the model's terms and zeros on the lead terms. So a
least squares on it starts at the mini-model feedforward and learns
dimensionless corrections of it: per axis and joint, what the model gets
wrong of that joint's part (a payload, an inertia error, a flexible
mount) and of its timing. Nothing in it depends on the arm's scale or on
declared input ranges.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..estimators.acceleration import AccelerationPredictor, fit_ahead
from ..filters import StreamingSOS, batch_sos_step, butterworth_sections
from ..model import MiniModel, MiniModels
from ..signals import Measurement
from ..stacking import Stacked

#: The time scale of the lead features [s]: a weight of 1 on one moves its
#: term 10 ms earlier.
LEAD_SCALE = 0.01


class ModelRegressor(Stacked):
    """The mini model's coupling prediction, term by term (module docstring).

    Args:
        model: the mini's own model.
        dt: control period [s].
        delay: how much the macro's reported velocities lag their positions
            [s] (their filter's delay, from the interface's specification).
        window: velocity samples in the acceleration's fit.
        order: polynomial order of that fit.
        period: control steps between the macro's joint samples.
        lead: also carry the lead features (the acceleration's rate).
        lead_cutoff: the lead features' low-pass cut-off [Hz].
        lead_window: velocity samples in the rate's fit; by default ``window``.
        smooth_window: velocity samples in the smoother acceleration fit an
            environment can be switched to (:meth:`smooth`); None for none.
    """

    shared = ("task_dim", "n_macro", "lead")
    parts = ("models", "predictor", "rate", "_rate_filter")

    def __init__(
        self,
        model: MiniModel,
        dt: float,
        delay: float = 0.0,
        window: int = 16,
        order: int = 3,
        period: int = 1,
        lead: bool = True,
        lead_cutoff: float = 50.0,
        lead_window: int | None = None,
        smooth_window: int | None = None,
    ):
        self.models = MiniModels([model])
        self.task_dim, self.n_macro = model.task_dim, model.n_macro
        self.lead = bool(lead)
        path = "macro_joints"
        self.predictor = AccelerationPredictor(
            self.n_macro, dt, delay, window, order, 1, period, path, smooth_window
        )
        self.rate = (
            AccelerationPredictor(
                self.n_macro,
                dt,
                delay,
                window if lead_window is None else lead_window,
                order,
                2,
                period,
                path,
            )
            if self.lead
            else None
        )
        self._rate_filter = (
            StreamingSOS(butterworth_sections(lead_cutoff, dt), self.n_macro)
            if self.lead
            else None
        )
        nm = self.n_macro
        #: the model's terms per axis (its prediction: weights one)
        self.model_terms = nm + 1
        #: every term per axis, with the lead terms
        self.terms_per_axis = nm * (2 if self.lead else 1) + 1
        self.n_env = 1
        self._allocate()

    def _allocate(self) -> None:
        n, m, nm = self.n_env, self.task_dim, self.n_macro
        self.sensitivity = np.zeros((n, m, nm))
        self.bias = np.zeros((n, m))
        self.carried = np.zeros((n, m))
        # the rate's low-pass as model_terms() reads it (zeros without lead)
        self._rate_arrays = (
            (*self._rate_filter.step_arrays, self._rate_filter.out)
            if self.lead
            else (np.zeros((n, 1, 5)), np.zeros((n, 1, 2, nm)), np.zeros((n, nm)))
        )

    def reset(self) -> None:
        """Forget the acceleration fits' windows."""
        self.predictor.reset()
        if self.rate is not None:
            self.rate.reset()
            self._rate_filter.reset()

    def smooth(self, rows: np.ndarray) -> None:
        """Switch environments ``rows`` to the smoother acceleration fit."""
        self.predictor.smooth(rows)

    def into(self, measurement: Measurement, psi: np.ndarray) -> None:
        """This tick's terms into ``psi[:, k, :terms_per_axis]`` for each axis k."""
        meas = measurement
        self.models.coupling_sensitivity(
            meas.q, meas.v, self.sensitivity, self.bias, self.carried
        )
        fit = self.predictor.arguments(meas.v_macro, meas)
        model_terms(
            fit,
            self.rate.arguments(meas.v_macro, meas) if self.lead else fit,
            self._rate_arrays,
            self.sensitivity,
            self.bias,
            LEAD_SCALE,
            self.lead,
            psi,
        )


@kernel
def model_terms(
    fit, rate_fit, rate_filter, sensitivity, bias, scale, lead, psi
):  # pragma: no cover - compiled
    r"""The acceleration's fits, then :func:`model_features`, in one call.

    Args:
        fit: :func:`~mmnn.estimators.acceleration.fit_ahead`'s arguments for
            :math:`\hat a` (the predictor's ``arguments``).
        rate_fit: the same for :math:`\hat{\dot a}` (not used without ``lead``).
        rate_filter: ``(coefficients, states, out)`` of the rate's low-pass
            (:class:`~mmnn.filters.StreamingSOS`), its output buffer last.
        sensitivity: (N, m, n_macro) :math:`A` [m/rad].
        bias: (N, m) :math:`b` [m/s^2].
        scale: :math:`\tau_\ell` [s].
        lead: whether the rate's terms are carried.
        psi: (N, m, >= terms) output [m/s^2].
    """
    accel = fit_ahead(*fit)
    rate = rate_filter[2]
    if lead:
        batch_sos_step(rate_filter[0], rate_filter[1], fit_ahead(*rate_fit), rate)
    model_features(sensitivity, bias, accel, rate, scale, lead, psi)


@kernel
def model_features(
    sensitivity, bias, accel, rate, scale, lead, psi
):  # pragma: no cover - compiled
    r"""The terms of the module docstring, per environment and axis, into ``psi``.

    ``psi[e, k]``: :math:`A_{kj}\hat a_j` (j), then :math:`b_k`, then with
    ``lead`` :math:`A_{kj}\hat{\dot a}_j\tau_\ell` (j).

    Args:
        sensitivity: (N, m, n_macro) :math:`A` [m/rad].
        bias: (N, m) :math:`b` [m/s^2].
        accel: (N, n_macro) :math:`\hat a` [rad/s^2].
        rate: (N, n_macro) :math:`\hat{\dot a}` [rad/s^3].
        scale: :math:`\tau_\ell` [s].
        lead: whether the lead columns are written.
        psi: (N, m, >= terms) output [m/s^2].
    """
    m, nm = bias.shape[1], accel.shape[1]
    for e in range(psi.shape[0]):
        for k in range(m):
            for j in range(nm):
                psi[e, k, j] = sensitivity[e, k, j] * accel[e, j]
            psi[e, k, nm] = bias[e, k]
            if lead:
                for j in range(nm):
                    psi[e, k, nm + 1 + j] = sensitivity[e, k, j] * rate[e, j] * scale
