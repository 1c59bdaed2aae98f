r"""mmnn's default decoupler for several runs at once: the batched loop's form.

:class:`BatchedPredictionError` steps the
:class:`~.prediction_error.PredictionErrorDecoupler` s of ``N`` runs of one
batch (:mod:`mmnn.simulation.batch`). Each environment computes what its
own decoupler computes, operation for operation, so the corrections are the
same bit for bit (``tests/test_batch_realistic.py``):

- the compiled kernels of the single-run path, looped over the environments
  in one compiled call (the RBF layer, the inputs, the least squares, the
  filters: ``batch_*`` beside each kernel);
- numpy's elementwise operations on stacked arrays (the same operation on
  every element whatever the array's length), and numpy's stacked ``matmul``
  and ``linalg.solve`` (one BLAS/LAPACK call per environment, as the single
  run makes it);
- the prior (the mini's own model fed the macro's motion,
  :class:`~mmnn.estimators.feedforward.ModelFeedforward`): one Pinocchio
  pass per environment, in one call for the environments whose mini models
  are equal (:meth:`~mmnn.model.MiniModel.coupling_residual_rows`).

What it supports: what :func:`prediction_error_obstacle` does not name (no
IMU inputs or modulators); :func:`prediction_error_signature` is what the
runs of one batch must share (layer sizes, inputs, the delays' and
predictors' lengths). Gains, ranges, centres, memory and filters may differ.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ..estimators.feedforward import ModelFeedforward
from ..filters import batch_biquad_step
from ._kernels import batch_gather_inputs, batch_gaussians
from .inputs import _NO_IMU
from .prediction_error import PredictionErrorDecoupler
from .rls import batch_rls_step


def prediction_error_obstacle(decoupler) -> str | None:
    """Why a run's default decoupler cannot be stepped in a batch; None if it can."""
    regressor = decoupler.regressor
    if regressor.inputs._with_imu or regressor.modulators._with_imu:
        return "IMU inputs or modulators"
    prior = decoupler.prior
    if prior is not None and not isinstance(prior, ModelFeedforward):
        return f"the prior {type(prior).__name__}"
    if prior is not None and prior._predictor is None:
        return "a prior without its acceleration predictor"
    return None


def _predictor_signature(predictor) -> tuple | None:
    if predictor is None:
        return None
    return (predictor.size, predictor.window, predictor.period, predictor.latency)


def prediction_error_signature(decoupler: PredictionErrorDecoupler) -> tuple:
    """What the default decoupler of runs stepped in one batch must share."""
    regressor = decoupler.regressor
    predicted = regressor.predicted
    prior = decoupler.prior
    return (
        regressor.network.centers.shape,
        regressor.network.n_units,
        tuple(regressor.inputs._index),
        regressor.inputs._with_accel,
        tuple(regressor.modulators._index),
        regressor.modulators._with_accel,
        None
        if predicted is None
        else tuple(
            (source, _predictor_signature(p)) for source, p in predicted._sources
        ),
        decoupler.size,
        decoupler.latency,
        decoupler.friction_velocity is None,
        decoupler.command_features,
        None if prior is None else _predictor_signature(prior._predictor),
    )


class _Predictors:
    """:class:`~mmnn.estimators.acceleration.AccelerationPredictor` s of a batch."""

    def __init__(self, predictors):
        first = predictors[0]
        self.window, self.period, self.latency = (
            first.window,
            first.period,
            first.latency,
        )
        self._weights = np.stack([p._weights for p in predictors])  # (N, P, W)
        self._history = None
        self._step = 0
        self._since = 0

    def update(self, v: np.ndarray) -> np.ndarray:
        """Every environment's update with its reading, (N, size)."""
        k = self._step
        self._step = k + 1
        if self._history is None:
            self._history = np.repeat(
                np.asarray(v, float)[:, None, :], self.window, axis=1
            )
            self._since = 0
        elif k >= self.period + self.latency and (k - self.latency) % self.period == 0:
            self._history[:, 1:] = self._history[:, :-1]
            self._history[:, 0] = v
            self._since = 0
        else:
            self._since = min(self._since + 1, self.period - 1)
        weights = self._weights[:, self._since][:, None, :]  # (N, 1, W)
        return np.matmul(weights, self._history)[:, 0]

    def keep(self, mask: np.ndarray) -> None:
        self._weights = self._weights[mask]
        if self._history is not None:
            self._history = self._history[mask]


class _Filter:
    """Several :class:`~mmnn.filters.StreamingFilter` s (one per environment)."""

    def __init__(self, filters):
        self.coefficients = np.stack([f._coefficients for f in filters])
        channels = filters[0].channels
        self.s1 = np.zeros((len(filters), channels))
        self.s2 = np.zeros((len(filters), channels))

    def step(self, x: np.ndarray) -> np.ndarray:
        y = np.empty_like(x)
        batch_biquad_step(self.coefficients, self.s1, self.s2, x, y)
        return y

    def keep(self, mask: np.ndarray) -> None:
        self.coefficients, self.s1, self.s2 = (
            self.coefficients[mask],
            self.s1[mask],
            self.s2[mask],
        )


class BatchedPredictionError:
    """The default decoupler of ``N`` runs (see the module docstring).

    Args:
        decouplers: each run's :class:`~.prediction_error.PredictionErrorDecoupler`
            (reset here), with equal :func:`prediction_error_signature`.
        n_macro: number of macro joints.
    """

    def __init__(self, decouplers, n_macro: int):
        decouplers = list(decouplers)
        if len({prediction_error_signature(d) for d in decouplers}) != 1 or any(
            prediction_error_obstacle(d) for d in decouplers
        ):
            raise ValueError("these decouplers cannot be stepped in one batch")
        for d in decouplers:
            d.reset()
        first = decouplers[0]
        self.nm, self.m = int(n_macro), first.task_dim
        self.latency = first.latency
        regressors = [d.regressor for d in decouplers]
        networks = [r.network for r in regressors]
        self._centers = np.stack([n.centers for n in networks])
        self._scale2 = np.stack([n._unit_scale2 for n in networks])
        self._neg = np.stack([n.neg_inv_2s2 for n in networks])
        self.n_units = first.regressor.network.n_units
        inputs = [r.inputs for r in regressors]
        mods = [r.modulators for r in regressors]
        self._in = (first.regressor.inputs._index, inputs[0]._inv_dt)
        self._in_mid = np.stack([i.mid for i in inputs])
        self._in_scale = np.stack([i.inv_half for i in inputs])
        self._in_accel = inputs[0]._with_accel
        self._mod = (mods[0]._index, mods[0]._inv_dt)
        self._mod_mid = np.stack([i.mid for i in mods])
        self._mod_scale = np.stack([i.inv_half for i in mods])
        self._mod_accel = mods[0]._with_accel
        self._in_prev = self._mod_prev = None
        predicted = first.regressor.predicted
        self._predicted = []
        if predicted is not None:
            for k, (source, _) in enumerate(predicted._sources):
                if source is not None:
                    self._predicted.append(
                        (
                            k,
                            source[1],
                            _Predictors(
                                [r.predicted._sources[k][1] for r in regressors]
                            ),
                        )
                    )
        self._friction = first.friction_velocity is not None
        if self._friction:
            self._v0 = np.array([d.friction_velocity for d in decouplers])[:, None]
        self._command = first.command_features
        self._lam = np.stack([d._lam for d in decouplers])
        self._kd = np.stack([d._kd for d in decouplers])
        self._kp = np.stack([d._kp for d in decouplers])
        # the per-axis error filters: one row per (environment, axis)
        self._error_filters = _Filter([f for d in decouplers for f in d._error_filters])
        self._psi_filter = _Filter([d._psi_filter for d in decouplers])
        self._nn_filter = _Filter([d._nn_filter for d in decouplers])
        self._reference_filter = _Filter([d._reference_filter for d in decouplers])
        rls = [d.rls for d in decouplers]
        self.weights = np.stack([r.weights for r in rls])
        self._covariance = np.stack([r.covariance for r in rls])
        self._trace = np.stack([r._trace for r in rls])
        self._forgetting = np.array([r.forgetting for r in rls])
        self._trace_max = np.array([r.trace_max for r in rls])
        self._origin = None
        self._references: deque = deque(maxlen=self.latency + 1)
        self._delayed: deque = deque(maxlen=self.latency + 1)
        priors = [d.prior for d in decouplers]
        self._prior = priors[0] is not None
        if self._prior:
            self._prior_predictor = _Predictors([p._predictor for p in priors])
            self._prior_models = [p.model for p in priors]
            self._prior_groups()

    def _prior_groups(self) -> None:
        """Environments whose mini models are equal: one Pinocchio call each."""
        groups: dict[str, list[int]] = {}
        for e, model in enumerate(self._prior_models):
            groups.setdefault(model.digest(), []).append(e)
        self._groups = [
            (self._prior_models[g[0]], np.array(g)) for g in groups.values()
        ]

    @staticmethod
    def _gather(q, v, x, x_r, spec, prev):
        """:meth:`~.inputs.NetworkInputs.raw` of every environment, (N, d)."""
        index, inv_dt = spec
        raw = np.empty((q.shape[0], index.size))
        batch_gather_inputs(
            q, v, v if prev is None else prev, x, x_r, _NO_IMU, index, inv_dt, raw
        )
        return raw

    def compute_correction(self, q, v, x, x_r, errors, mass, jac) -> np.ndarray:
        """NN of every environment for this step, (N, m) [m/s^2].

        Args:
            q: joint readings, (N, nv) [rad].
            v: joint velocity readings, (N, nv) [rad/s].
            x: end-point readings, (N, m) [m].
            x_r: the (constant) task references, (N, m) [m].
            errors: :func:`~mmnn.controllers._kernels.task_errors`' rows
                (error, its rate, e_v, a_des), (N, 4, m).
            mass: the mini's own inertia at the readings (eq. 7's M22),
                (N, n, n) [kg m^2].
            jac: its task Jacobian there (J2), (N, m, n) [m/rad].
        """
        n_env = q.shape[0]
        # the regressor (ModulatedRegressor.__call__)
        raw = self._gather(q, v, x, x_r, self._in, self._in_prev)
        if self._in_accel:
            self._in_prev = v
        z = (raw - self._in_mid) * self._in_scale
        phi = np.empty((n_env, self.n_units))
        batch_gaussians(self._centers, self._scale2, self._neg, z, phi)
        raw = self._gather(q, v, x, x_r, self._mod, self._mod_prev)
        if self._mod_accel:
            self._mod_prev = v
        if self._predicted:
            raw = raw.copy()
            for k, joint, predictor in self._predicted:
                raw[:, k] = predictor.update(v[:, joint : joint + 1])[:, 0]
        gains = (raw - self._mod_mid) * self._mod_scale
        parts = [phi, (gains[:, :, None] * phi[:, None, :]).reshape(n_env, -1)]
        if self._friction:
            gain = np.swapaxes(
                np.linalg.solve(np.swapaxes(mass, 1, 2), np.swapaxes(jac, 1, 2)), 1, 2
            )
            v_mini = v[:, self.nm :]
            coulomb = gain * np.tanh(v_mini / self._v0)[:, None, :]
            viscous = gain * v_mini[:, None, :]
            parts += [coulomb.reshape(n_env, -1), viscous.reshape(n_env, -1)]
        if self._command:
            parts.append(errors[:, 3])
        psi = np.concatenate(parts, axis=1)
        eps = self._reconstruct(x_r, errors[:, 2])
        if len(self._delayed) == self.latency + 1:
            psi_f, nn_f = self._delayed[0]
            batch_rls_step(
                self._covariance,
                self.weights,
                self._trace,
                psi_f,
                eps + nn_f,
                self._forgetting,
                self._trace_max,
            )
        learned = np.matmul(psi[:, None, :], self.weights)[:, 0]
        self._delayed.append(
            (self._psi_filter.step(psi), self._nn_filter.step(learned))
        )
        if not self._prior:
            return learned
        return self._prior_correction(q, v) + learned

    def _reconstruct(self, x_r, filtered) -> np.ndarray:
        """:meth:`PredictionErrorDecoupler._reconstruct` on a constant reference."""
        if self._origin is None:
            self._origin = x_r.copy()
        x_r = x_r - self._origin
        zero = np.zeros_like(x_r)  # a constant reference's xd_r and xdd_r
        measured = zero + self._lam * x_r - filtered
        reference = zero + self._kd * zero + self._kp * x_r
        self._references.append(self._reference_filter.step(reference))
        n_env, m = x_r.shape
        column = measured.reshape(n_env * m, 1)
        return self._references[0] - self._error_filters.step(column).reshape(n_env, m)

    def _prior_correction(self, q, v) -> np.ndarray:
        """The prior's correction (:meth:`ModelFeedforward.compute_correction`)."""
        a_macro = self._prior_predictor.update(v[:, : self.nm])
        out = np.empty((q.shape[0], self.m))
        for model, rows in self._groups:
            out[rows] = model.coupling_residual_rows(q[rows], v[rows], a_macro[rows])
        return out

    def keep(self, mask: np.ndarray) -> None:
        """Drop the environments ``mask`` leaves out."""
        for name in (
            "_centers",
            "_scale2",
            "_neg",
            "_in_mid",
            "_in_scale",
            "_mod_mid",
            "_mod_scale",
            "_lam",
            "_kd",
            "_kp",
            "weights",
            "_covariance",
            "_trace",
            "_forgetting",
            "_trace_max",
            "_origin",
            "_in_prev",
            "_mod_prev",
        ):
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, value[mask])
        if self._friction:
            self._v0 = self._v0[mask]
        for _, _, predictor in self._predicted:
            predictor.keep(mask)
        rows = np.repeat(mask, self.m)
        self._error_filters.keep(rows)
        for f in (self._psi_filter, self._nn_filter, self._reference_filter):
            f.keep(mask)
        self._references = deque(
            (r[mask] for r in self._references), maxlen=self.latency + 1
        )
        self._delayed = deque(
            ((p[mask], n[mask]) for p, n in self._delayed), maxlen=self.latency + 1
        )
        if self._prior:
            self._prior_predictor.keep(mask)
            self._prior_models = [
                m for m, k in zip(self._prior_models, mask, strict=True) if k
            ]
            self._prior_groups()
