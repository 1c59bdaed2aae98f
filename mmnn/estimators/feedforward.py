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
half the hold, read from the samples' time stamps) and their velocity by
its filter's delay :math:`\tau_v` beyond that, and the torque the
estimate shapes is held over the next step.
With ``prediction = "ahead"`` an
:class:`~mmnn.estimators.acceleration.AccelerationPredictor` fits the last
``window`` velocity readings and takes the derivative where the command
will act, :math:`\tau_q + \tau_v + dt/2` ahead of the newest reading; with
``"none"`` the estimate is the backward difference of the last two
readings, as it arrives (what the oracle uses). The positions' age is
measured from the samples' time stamps; the velocity filter's delay is what
the mini knows of its interface (its specification).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import one_of, positive
from ..interfaces import DecouplerContext, TaskErrors
from ..model import MiniModel, MiniModels
from ..signals import Measurement
from ..stacking import Stacked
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
    """

    prediction: str = "ahead"
    window: int = 16
    order: int = 3


class ModelFeedforward(Stacked):
    """Cancels the coupling the mini's own model predicts (module docstring).

    Args:
        model: the mini's own model.
        dt: control period [s].
        delay: how much the macro's velocity readings lag their positions
            [s] (their velocity filter's delay; the positions' age is read
            from the samples' time stamps).
        prediction: ``"none"`` or ``"ahead"``.
        window: velocity samples in the fit.
        order: polynomial order of the fit.
        period: control steps between the readings' samples.

    Attributes:
        weights: None (it learns no weights).
    """

    weights = None
    shared = ("task_dim", "n_macro", "dt", "prediction")
    env_fields = ("_v_prev",)
    parts = ("models", "_predictor")

    def __init__(
        self,
        model: MiniModel,
        dt: float,
        delay: float = 0.0,
        prediction: str = "ahead",
        window: int = 16,
        order: int = 3,
        period: int = 1,
    ):
        self.models = MiniModels([model])
        self.task_dim = model.task_dim
        self.n_macro = model.n_macro
        self.dt = positive(dt, "dt")
        self.prediction = one_of(prediction, PREDICTIONS, "feedforward prediction")
        self._predictor = (
            AccelerationPredictor(
                self.n_macro, dt, delay, window, order, 1, period, "macro_joints"
            )
            if self.prediction == "ahead"
            else None
        )
        self.n_env = 1
        self._allocate()
        self.reset()

    def _allocate(self) -> None:
        self._accel = np.zeros((self.n_env, self.n_macro))
        self._correction = np.empty((self.n_env, self.task_dim))

    def reset(self) -> None:
        """Forget the previous readings."""
        self._v_prev = None
        if self._predictor is not None:
            self._predictor.reset()

    def acceleration(self, measurement: Measurement) -> np.ndarray:
        """The macro's acceleration estimate for this tick, (N, n_macro) [rad/s^2]."""
        v_macro = measurement.v_macro
        if self._predictor is not None:
            return self._predictor.update(v_macro, measurement)
        if self._v_prev is None:
            self._accel[:] = 0.0
            self._v_prev = np.array(v_macro)
        else:
            np.subtract(v_macro, self._v_prev, out=self._accel)
            np.divide(self._accel, self.dt, out=self._accel)
            self._v_prev[:] = v_macro
        return self._accel

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        r""":math:`NN = \hat r` at the readings, (N, m) [m/s^2]."""
        meas = measurement
        a_macro = self.acceleration(meas)
        self.models.coupling_residual(meas.q, meas.v, a_macro, self._correction)
        return self._correction


def build(settings: FeedforwardSettings, context: DecouplerContext):
    """The model feedforward of ``settings`` for the context's arm."""
    return ModelFeedforward(
        context.mini_model,
        context.dt,
        context.joint_velocity_delay,
        settings.prediction,
        settings.window,
        settings.order,
        context.joint_period,
    )
