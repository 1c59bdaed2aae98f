r"""Feedforward of the measured macro motion through the mini's own model.

The coupling the mini's law leaves (:meth:`mmnn.MacroMiniModel.coupling_residual`),

.. math::

    r = J_2 M_{22}^{-1}\left(M_{21}\ddot\theta_1 + \Delta C\right)
        - J_1\ddot\theta_1 - \left(\dot J\dot\theta - \dot J\dot\theta|_0\right),

involves, on the mini's rows, only bodies the mini carries: the mini's own
model (its inertias, the macro's kinematics) predicts it from the macro's
joint readings and an estimate of the macro's acceleration
(:meth:`mmnn.MiniModel.coupling_residual`). It is exact for a rigid arm
whose mini model is right; model error, an unknown payload or a flexible
macro make it the nominal prediction only. The decoupler cancels it,
:math:`NN = \hat r`.

The macro's acceleration comes from its velocity readings, which are
old: their positions are late by their age :math:`\tau_q` (latency and
half the hold) and their velocity by its filter's delay :math:`\tau_v`
beyond that, and the torque the estimate shapes is held over the next step.
With ``prediction = "ahead"`` an
:class:`~mmnn.estimators.acceleration.AccelerationPredictor` fits the last
``window`` velocity readings and takes the derivative where the command
will act, :math:`\tau_q + \tau_v + dt/2` ahead of the newest reading; with
``"none"`` the estimate is the backward difference of the last two
readings, as it arrives (what the oracle uses). The lags are what the mini
knows of its data paths (the interface's specification), not measured.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import non_negative, one_of, positive
from ..interfaces import DecouplerContext, TaskErrors
from ..model import MiniModel
from ..sensors import Measurement
from .acceleration import AccelerationPredictor

#: How the acceleration estimate is carried over its lag.
PREDICTIONS = ("none", "ahead")


@dataclass(frozen=True)
class FeedforwardSettings:
    """``[decoupler.feedforward]``: the mini's own model fed the macro's motion.

    Attributes:
        prediction: ``"ahead"`` (fit and extrapolate over the known lag) or
            ``"none"`` (the backward difference as it arrives).
        window: velocity samples in the fit.
        order: polynomial order of the fit.
        period: control steps between the readings' samples.
        latency: the readings' delivery delay [control steps].
    """

    prediction: str = "ahead"
    window: int = 16
    order: int = 3


class ModelFeedforward:
    """Cancels the coupling the mini's own model predicts (module docstring).

    Args:
        model: the mini's own model.
        dt: control period [s].
        lag: age of the macro's velocity readings [s] (their positions' age
            and their velocity filter's delay).
        prediction: ``"none"`` or ``"ahead"``.
        window: velocity samples in the fit.
        order: polynomial order of the fit.
        period: control steps between the readings' samples.
        latency: the readings' delivery delay [control steps].

    Attributes:
        weights: None (it learns no weights).
        lead: how far ahead of the newest reading the acceleration is
            predicted [s].
    """

    weights = None

    def __init__(
        self,
        model: MiniModel,
        dt: float,
        lag: float = 0.0,
        prediction: str = "ahead",
        window: int = 16,
        order: int = 3,
        period: int = 1,
        latency: int = 0,
    ):
        self.model = model
        self.task_dim = model.task_dim
        self.n_macro = model.n_macro
        self.dt = positive(dt, "dt")
        self.prediction = one_of(prediction, PREDICTIONS, "feedforward prediction")
        self.lead = non_negative(lag, "lag") + 0.5 * dt
        self._predictor = (
            AccelerationPredictor(
                self.n_macro, dt, self.lead, window, order, 1, period, latency
            )
            if self.prediction == "ahead"
            else None
        )
        self.reset()

    def reset(self) -> None:
        """Forget the previous readings."""
        self._v_prev: np.ndarray | None = None
        if self._predictor is not None:
            self._predictor.reset()

    def acceleration(self, v_macro: np.ndarray) -> np.ndarray:
        """The macro's acceleration estimate for this step [rad/s^2]."""
        if self._predictor is not None:
            return self._predictor.update(v_macro)
        if self._v_prev is None:
            a = np.zeros(self.n_macro)
        else:
            a = (v_macro - self._v_prev) / self.dt
        self._v_prev = v_macro
        return a

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        r""":math:`NN = \hat r` at the readings, (m,) [m/s^2]."""
        meas = measurement
        a_macro = self.acceleration(meas.v_macro)
        return self.model.coupling_residual(meas.q, meas.v, a_macro).total


def build(settings: FeedforwardSettings, context: DecouplerContext):
    """The model feedforward of ``settings`` for the context's arm."""
    return ModelFeedforward(
        context.mini_model,
        context.dt,
        context.joint_age + context.joint_velocity_delay,
        settings.prediction,
        settings.window,
        settings.order,
        context.joint_period,
        context.joint_latency,
    )
