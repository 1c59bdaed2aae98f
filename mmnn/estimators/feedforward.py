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

The macro's acceleration is the backward difference of its velocity
readings, optionally low-passed (first order, ``cutoff``). That estimate is
old: the readings' positions are late by their age :math:`\tau_q` (latency
and half the hold), their velocity by its filter's delay :math:`\tau_v`
beyond that, the backward difference by half a step, and the torque it
shapes is held over the next step (half a step more); with the low-pass's
delay :math:`1/\omega_c` it lags the coupling it must cancel by

.. math:: \tau = \tau_q + \tau_v + dt + 1/\omega_c.

With ``prediction = "linear"`` it is extrapolated over that lag from its
last two values. The lags are what the mini knows of its data paths (the
interface's specification), not measured.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validation import non_negative, one_of, positive
from ..errors import InvalidParameter
from ..interfaces import DecouplerContext, TaskErrors
from ..model import MiniModel
from ..sensors import Measurement

#: How the acceleration estimate is carried over its lag.
PREDICTIONS = ("none", "linear")


@dataclass(frozen=True)
class FeedforwardSettings:
    """``[decoupler.feedforward]``: the mini's own model fed the macro's motion.

    Attributes:
        cutoff: first-order low-pass on the acceleration estimate [Hz]; 0
            for none.
        prediction: ``"none"`` or ``"linear"`` (extrapolate over the lag).
    """

    cutoff: float = 0.0
    prediction: str = "linear"


class ModelFeedforward:
    """Cancels the coupling the mini's own model predicts (module docstring).

    Args:
        model: the mini's own model.
        dt: control period [s].
        lag: age of the macro's velocity readings [s] (their positions' age
            and their velocity filter's delay).
        cutoff: low-pass on the acceleration estimate [Hz]; 0 for none.
        prediction: ``"none"`` or ``"linear"``.

    Attributes:
        weights: None (it learns no weights).
        lead: the lag the prediction makes up [s].
    """

    weights = None

    def __init__(
        self,
        model: MiniModel,
        dt: float,
        lag: float = 0.0,
        cutoff: float = 0.0,
        prediction: str = "linear",
    ):
        self.model = model
        self.task_dim = model.task_dim
        self.n_macro = model.n_macro
        self.dt = positive(dt, "dt")
        self.cutoff = non_negative(cutoff, "feedforward cutoff")
        if self.cutoff >= 0.5 / self.dt:
            raise InvalidParameter(
                "feedforward cutoff",
                cutoff,
                f"must be below Nyquist ({0.5 / self.dt:g} Hz)",
            )
        self.prediction = one_of(prediction, PREDICTIONS, "feedforward prediction")
        omega = 2.0 * math.pi * self.cutoff
        self._alpha = 1.0 - math.exp(-omega * dt) if self.cutoff > 0 else 1.0
        filter_delay = 1.0 / omega if self.cutoff > 0 else 0.0
        self.lead = lag + dt + filter_delay
        self.reset()

    def reset(self) -> None:
        """Forget the previous readings."""
        self._v_prev: np.ndarray | None = None
        self._a: np.ndarray | None = None
        self._a_prev: np.ndarray | None = None

    def acceleration(self, v_macro: np.ndarray) -> np.ndarray:
        """The macro's acceleration estimate for this step [rad/s^2]."""
        if self._v_prev is None:
            raw = np.zeros(self.n_macro)
        else:
            raw = (v_macro - self._v_prev) / self.dt
        self._v_prev = v_macro
        a = raw if self._a is None else self._a + self._alpha * (raw - self._a)
        self._a_prev, self._a = self._a, a
        if self.prediction == "linear" and self._a_prev is not None:
            return a + self.lead / self.dt * (a - self._a_prev)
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
        settings.cutoff,
        settings.prediction,
    )
