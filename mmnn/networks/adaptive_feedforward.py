r"""mmnn's default decoupler: the mini model's feedforward, corrected online.

The output is the coupling the mini's own model predicts from the macro's
motion, term by term, each term weighted per task axis:

.. math::

    NN_k = \sum_i \theta_{ki}\,\psi_{ki},\qquad
    \psi_k = [\,A_{kj}\hat a_j\ (j);\ b_k;\ A_{kj}\hat{\dot a}_j\tau_\ell\ (j);
        \ a_{des};\ \tau_s (J_2 M_{22}^{-1})_{ki}\tanh(\dot\theta_i/v_0),\
        \tau_s (J_2 M_{22}^{-1})_{ki}\dot\theta_i\ (i)\,]

(the model's terms and their timing, :mod:`.model_regressor`; what the
mini's inertia error makes of its commanded acceleration :math:`a_{des}`;
the mini's joint friction mapped to the task by its model, scaled by the
mini's weight torque :math:`\tau_s` so that every entry is an acceleration
[m/s^2]). The weights start at the model's prediction (ones on its terms,
zeros elsewhere) and are dimensionless, so one initial covariance serves
every arm.

**Learning.** As the former default, from the prediction error: the
coupling the applied correction missed, read back from the measured error
through a slow filter F (:class:`~.reconstruction.Reconstruction`),
:math:`\varepsilon \approx F[r - NN](t - L)`, so that
:math:`y_k = \varepsilon_k + F[NN_k](t - L) \approx F[\psi_k](t - L)^T
\theta_k`: one recursive least squares per axis on its own regressor
(exponential forgetting over ``memory``, the covariance's trace capped),
fed the regressor filtered by the same F and delayed by the same L. Both
sides of each axis' regression are divided by the regressor's running RMS
:math:`s_k` (over the memory), so the least squares sees data of unit size
on every arm: its initial covariance and the cap on its trace mean the
same on a planar arm and on a UR10. It learns from ``LEARN_AFTER`` on, once
that scale is measured; until then the output is the model's prediction.

**Supervision.** Which correction is applied — the learned one, the
model's prediction alone, or none — is chosen from what each would have
left (:class:`~.supervisor.Supervisor`): a correction that makes the
end-point worse than doing nothing is backed off within a fraction of a
second, and the learning goes on meanwhile.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from .._validation import positive
from ..controllers._kernels import lu_solve
from ..estimators._signals import History
from ..filters import StreamingFilter, batch_biquad_into
from ..interfaces import TaskErrors
from ..signals import PATH_INDEX, Measurement
from ..stacking import Stacked
from .model_regressor import ModelRegressor
from .reconstruction import Reconstruction, low_pass, reconstruct
from .rls import _rls_step
from .supervisor import Supervisor

#: Added to the regressor's mean square before it divides the least squares'
#: data [(m/s^2)^2]: below 1 um/s^2 RMS (the macro at rest) nothing is magnified.
SCALE_FLOOR = 1e-12

#: The end-point path's column of :attr:`Measurement.latency`.
END_POINT = PATH_INDEX["end_point"]

#: The least squares learns from this time on [s]; before, only the
#: regressor's scale is measured (the weights stay at the model's prediction).
LEARN_AFTER = 0.5


class AdaptiveFeedforward(Stacked):
    r"""The default decoupler (module docstring).

    Args:
        regressor: the model's terms (:class:`~.model_regressor.ModelRegressor`).
        kp: the mini's task stiffness per axis [1/s^2].
        kd: its damping per axis [1/s].
        lam: its filtered-error bandwidth per axis [1/s].
        dt: control period [s].
        filter_cutoff: F's cut-off [Hz].
        memory: the least squares' forgetting time [s].
        initial_covariance: :math:`P_0 = p_0 I` of each axis' weights
            (dimensionless: the weights are corrections of the model).
        friction_velocity: :math:`v_0` of the friction terms [rad/s]; None
            for none.
        torque_scale: :math:`\tau_s` [N m] (:meth:`mmnn.MiniModel.weight_torque`).
        n_mini: the mini's joints.
        command_features: carry :math:`a_{des}`.
        supervisor: the :class:`~.supervisor.Supervisor`, or None to always
            apply the learned correction.

    Attributes:
        theta: :math:`\theta`, (N, m, size, 1).
    """

    shared = ("task_dim", "size", "dt", "friction", "command_features", "n_mini")
    env_fields = (
        "friction_velocity",
        "torque_scale",
        "forgetting",
        "initial_covariance",
        "trace_max",
        "theta",
        "covariance",
        "_trace",
        "_scale2",
        "_samples",
    )
    parts = (
        "regressor",
        "supervisor",
        "_reconstruction",
        "_psi_filter",
        "_nn_filter",
        "_psi_delayed",
        "_nn_delayed",
    )

    def __init__(
        self,
        regressor: ModelRegressor,
        kp,
        kd,
        lam,
        dt: float,
        filter_cutoff: float = 1.0,
        memory: float = 10.0,
        initial_covariance: float = 1.0,
        friction_velocity: float | None = 0.01,
        torque_scale: float = 1.0,
        n_mini: int = 0,
        command_features: bool = True,
        supervisor: Supervisor | None = None,
    ):
        m = regressor.task_dim
        self.task_dim, self.regressor, self.supervisor = m, regressor, supervisor
        self.dt = positive(dt, "dt")
        self.friction = friction_velocity is not None
        self.friction_velocity = np.array(
            [
                [
                    positive(friction_velocity, "friction_velocity")
                    if self.friction
                    else 1.0
                ]
            ]
        )
        self.torque_scale = np.array([positive(torque_scale, "torque_scale")])
        self.n_mini = int(n_mini)
        self.command_features = bool(command_features)
        self.terms = regressor.terms_per_axis
        self.size = (
            self.terms
            + (m if self.command_features else 0)
            + (2 * self.n_mini if self.friction else 0)
        )
        # F for the learning, and the supervisor's fast F_s, from one reading
        cutoffs = [filter_cutoff] + ([] if supervisor is None else [supervisor.cutoff])
        self._reconstruction = Reconstruction(kp, kd, lam, dt, cutoffs)
        b, a = low_pass(filter_cutoff, dt)
        self._psi_filter = StreamingFilter(b, a, m * self.size)
        self._nn_filter = StreamingFilter(b, a, m)
        self._psi_delayed = History(m * self.size)
        self._nn_delayed = History(m)
        self.forgetting = np.array([1.0 - self.dt / positive(memory, "memory")])
        p0 = positive(initial_covariance, "initial_covariance")
        self.initial_covariance = np.array([p0])
        self.trace_max = np.array([self.size * p0])
        self.theta = np.zeros((1, m, self.size, 1))
        self.covariance = np.zeros((1, m, self.size, self.size))
        self._trace = np.zeros((1, m, 1))
        self._scale2 = np.zeros((1, m))
        self._samples = np.zeros(1, dtype=np.int64)
        self._learn_after = round(LEARN_AFTER / self.dt)
        self.n_env = 1
        self._allocate()
        self.reset()

    def _allocate(self) -> None:
        n, m = self.n_env, self.task_dim
        self.activations = np.zeros((n, m, self.size))
        self._learned = np.zeros((n, m))
        self._model = np.zeros((n, m))
        self._target = np.zeros((n, m))
        self._psi_scaled = np.zeros(self.size)
        # what the supervisor's fast F_s missed (the second block)
        self._fast_missed = self._reconstruction.result[:, m : 2 * m]
        # what output() reads and writes besides this tick's inputs
        self._arrays = (
            self.covariance,
            self._trace,
            self.forgetting,
            self.trace_max,
            self._scale2,
            self._samples,
            self._learn_after,
            self._psi_scaled,
            self._target,
            self._learned,
            self._model,
            *self._psi_filter.step_arrays,
            self._psi_filter.out,
        )

    def reset(self) -> None:
        """Weights at the model's prediction, covariance at p0 I; filters at rest."""
        self._start_learning(slice(None))
        self.regressor.reset()
        self._reconstruction.reset()
        for part in (
            self._psi_filter,
            self._nn_filter,
            self._psi_delayed,
            self._nn_delayed,
        ):
            part.reset()
        if self.supervisor is not None:
            self.supervisor.reset()

    def restart_smoother(self, rows: np.ndarray) -> None:
        """Environments ``rows``: the smoother acceleration estimate, learning anew.

        The supervisor's safe setting (:class:`~.supervisor.Supervisor`):
        the weights go back to the model's prediction and the covariance to
        p0 I; the least squares waits ``LEARN_AFTER`` again, while the
        filters and delay lines fill with the new estimate's terms.
        """
        self.regressor.smooth(rows)
        self._start_learning(rows)

    def _start_learning(self, rows) -> None:
        """Environments ``rows`` (indices or a slice): the least squares anew.

        Weights at the model's prediction, covariance at p0 I, the
        regressor's scale unmeasured.
        """
        self.theta[rows] = 0.0
        self.theta[rows, :, : self.regressor.model_terms, 0] = 1.0
        p0 = self.initial_covariance[rows]
        self.covariance[rows] = np.eye(self.size) * p0[:, None, None, None]
        self._trace[rows] = (p0 * self.size)[:, None, None]
        self._scale2[rows] = 0.0
        self._samples[rows] = 0

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        """NN for this tick, (N, m) [m/s^2]; learns from what the sensor reports now."""
        psi = self.activations
        self.regressor.into(measurement, psi)
        terms = task.model_terms
        mini_terms(
            terms.mass_matrix,
            terms.jacobian,
            measurement.v_mini,
            self.friction_velocity,
            self.torque_scale,
            task.desired_acceleration,
            psi,
            self.terms if self.command_features else -1,
            self.size - 2 * self.n_mini if self.friction else -1,
        )
        latency = int(measurement.latency[0, END_POINT])
        psi_delayed, nn_delayed = self._psi_delayed, self._nn_delayed
        psi_delayed.ensure(latency + 1)
        nn_delayed.ensure(latency + 1)
        learn = psi_delayed.count >= latency + 1
        past = psi_delayed.slot(latency + 1)
        output(
            self._reconstruction.arguments(task, latency),
            psi,
            self.theta,
            self.regressor.model_terms,
            nn_delayed.ago(latency + 1),
            psi_delayed.ring,
            past,
            learn,
            *self._arrays,
            psi_delayed.advance(),
        )
        applied = self._learned
        if self.supervisor is not None:
            applied = self.supervisor.choose(
                float(task.t), latency, self._learned, self._model, self._fast_missed
            )
            if self.supervisor.switched.size:
                self.restart_smoother(self.supervisor.switched)
        nn_delayed.push_filtered(self._nn_filter, applied)
        return applied

    @property
    def weights(self) -> np.ndarray:
        """The weights as the log keeps them: (N, size, m) (a view of theta)."""
        return self.theta[:, :, :, 0].transpose(0, 2, 1)

    def report(self, e: int = 0) -> dict | None:
        """What environment ``e``'s supervisor did, or None without one."""
        return None if self.supervisor is None else self.supervisor.report(e)


@kernel
def mini_terms(
    mass, jac, v, v0, scale, desired, psi, command_start, friction_start
):  # pragma: no cover - compiled
    r"""The regressor's terms of the mini's own into ``psi[:, k]``, per axis k.

    From ``command_start`` (unless negative), the law's desired task
    acceleration :math:`a_{des}` (``desired`` (N, m)); from
    ``friction_start`` (unless negative), the mini's friction through its
    model: :math:`\tau_s (J M^{-1})_{ki}\tanh(\dot\theta_i/v_0)` then
    :math:`\tau_s (J M^{-1})_{ki}\dot\theta_i`, i over the mini's joints,
    with :math:`J M^{-1}` from the mini model's inertia ``mass`` (N, n, n)
    and task Jacobian ``jac`` (N, m, n) (M symmetric: row k of
    :math:`J M^{-1}` solves :math:`M x = J_k^T`); ``v0`` (N, 1) [rad/s],
    ``scale`` (N,) [N m]. (The tanh is the C library's, the same on every
    processor, not numpy's vectorised one.)
    """
    n, m = mass.shape[1], jac.shape[1]
    row = np.empty(n)
    for e in range(mass.shape[0]):
        if command_start >= 0:
            for k in range(m):
                for j in range(m):
                    psi[e, k, command_start + j] = desired[e, j]
        if friction_start >= 0:
            s = scale[e]
            for k in range(m):
                lu_solve(mass[e], jac[e, k], row)
                for i in range(n):
                    slip = math.tanh(v[e, i] / v0[e, 0])
                    psi[e, k, friction_start + i] = s * row[i] * slip
                    psi[e, k, friction_start + n + i] = s * row[i] * v[e, i]


@kernel
def output(
    reconstruction,
    psi,
    weights,
    model_terms,
    nn_past,
    ring,
    past_slot,
    learn,
    covariance,
    trace,
    forgetting,
    trace_max,
    scale2,
    samples,
    learn_after,
    scaled,
    target,
    learned,
    model,
    filter_coefficients,
    filter_s1,
    filter_s2,
    filter_out,
    slot,
):  # pragma: no cover - compiled
    r"""Learn from the delayed regressor, then this tick's outputs, per axis.

    First :math:`\varepsilon`, the coupling the applied correction missed
    (``reconstruct(*reconstruction)``,
    :meth:`~.reconstruction.Reconstruction.arguments`); last, this tick's
    regressor through F into its delay line (``ring[:, slot]``, the
    filter's arrays given), once every read of the past is done.

    With ``learn``: the running mean square :math:`s_k^2` of
    :math:`\lVert F[\psi_k](t-L)\rVert` (``scale2``, forgetting as the
    least squares, unbiased by the ``samples`` count) is updated; after
    ``learn_after`` samples, one forgetting RLS step of axis k on
    :math:`F[\psi_k](t-L)/s_k` with target
    :math:`(\varepsilon_k + F[NN_k](t-L))/s_k` (``ring[:, past_slot]``
    (N, m size), ``nn_past`` (N, m)). Then ``learned`` :math:`= \sum_i
    \theta_{ki}\psi_{ki}` and ``model`` :math:`= \sum_{i < t}\psi_{ki}`
    (the first ``model_terms`` columns: the model's prediction).
    """
    n_env, m, size = psi.shape[0], psi.shape[1], psi.shape[2]
    missed = reconstruct(*reconstruction)
    psi_past = ring[:, past_slot]
    for e in range(n_env):
        for k in range(m):
            if learn:
                row = psi_past[e, k * size : (k + 1) * size]
                norm2 = 0.0
                for i in range(size):
                    norm2 += row[i] * row[i]
                lam = forgetting[e]
                scale2[e, k] = lam * scale2[e, k] + (1.0 - lam) * norm2
                if k == 0:
                    samples[e] += 1
                if samples[e] > learn_after:
                    mean = scale2[e, k] / (1.0 - lam ** samples[e])  # unbiased
                    inverse = 1.0 / math.sqrt(mean + SCALE_FLOOR)
                    for i in range(size):
                        scaled[i] = row[i] * inverse
                    target[e, k] = (missed[e, k] + nn_past[e, k]) * inverse
                    _rls_step(
                        covariance[e, k],
                        weights[e, k],
                        trace[e, k],
                        scaled,
                        target[e, k : k + 1],
                        lam,
                        trace_max[e],
                    )
            total = 0.0
            prior = 0.0
            for i in range(size):
                total += weights[e, k, i, 0] * psi[e, k, i]
                if i < model_terms:
                    prior += psi[e, k, i]
            learned[e, k] = total
            model[e, k] = prior
    batch_biquad_into(
        filter_coefficients,
        filter_s1,
        filter_s2,
        psi.reshape((n_env, m * size)),
        filter_out,
        ring,
        slot,
    )
