r"""The default decoupler: an acceleration-modulated RBF network, learned by RLS.

It is trained on the prediction error that the mini's own error dynamics
reveal.

Why not the paper's law under real sensors. Eq. (29) adapts on the measured
filtered error :math:`e_v`; the end-point sensor's latency and the velocity
estimate's lag sit inside that adaptation loop, so only a small gain is
stable, and the coupling of a randomly shaken macro — driven by the macro's
acceleration — is not even a function of the paper's inputs.

What this decoupler does instead, with only what the mini may know:

1. **Regressor.** RBF units on the macro's joint readings (as the paper's),
   each also multiplied by the macro's joint accelerations (backward
   differences of the encoder velocities — fast and precise, no sensor
   latency):

   .. math:: \psi = [\,\phi(z);\ \phi(z)\otimes a\,],\qquad NN = W^T\psi.

   The coupling is, to first order, affine in the macro's acceleration with
   configuration-dependent coefficients (eq. 5: :math:`M_{21}\ddot\theta_1`),
   which :math:`\psi` represents; the output is feedforward, so the error
   feedback loop is not sped up at all.

2. **Prediction error.** With the mini's own gains the error obeys
   :math:`\ddot e + K_d\dot e + K_p e = r - NN` exactly, i.e.
   :math:`r - NN = \frac{s^2 + K_d s + K_p}{s + \lambda}\,e_v`. Filtering both
   sides with :math:`F(s) = 1/(\tau s + 1)` gives a proper filter that
   reconstructs the coupling the network missed from the measured
   :math:`e_v`:

   .. math:: \varepsilon = F\,\frac{s^2 + K_d s + K_p}{s+\lambda}\, e_v
             \approx F[r - NN](t - L),

   delayed by the sensor latency L (F's cut-off is 1 Hz by default). (The
   reference's part is taken from its own derivatives, not by filtering a
   jump of the set-point: see :meth:`PredictionErrorDecoupler._reconstruct`.) So
   :math:`y = \varepsilon + F[NN](t-L) \approx W^{*T} F[\psi](t - L)` is a
   plain linear regression.

   With a prior :math:`\hat r_0` — the coupling the mini's own model
   predicts from the macro's measured motion — the output is
   :math:`NN = \hat r_0 + W^T\psi` and the same regression, with the
   learned part :math:`W^T\psi` in place of NN, learns what the model
   gets wrong (model error, a payload, friction).

3. **Learning.** Recursive least squares on that regression (lag-aware: the
   regressor is filtered by the same F and delayed by the same L as the
   measurement), with forgetting and a bounded covariance. Convergence no
   longer depends on how fast the feedback loop may be; noise is averaged
   over the RLS memory.

4. **What the mini's own model gets wrong.** The law (eq. 17) turns the
   commanded task acceleration :math:`a = a_{des} + NN` into torques with
   the mini's nominal inertia; with the true one the end-point receives
   :math:`(I + E)\,a` instead, :math:`E = J M_{22}^{-1}(\hat M_{22} -
   M_{22})J^{-1}` to first order, nearly constant over the small motion the
   mini makes. Of :math:`E\,a = E\,a_{des} + E\,NN`, the learned part of
   the second term is already in the span of :math:`\psi` (it rescales
   :math:`W`); the regressor therefore also carries :math:`a_{des}`, and
   the same least squares learns :math:`E` on it with the rest
   (``command_features``). (Carrying :math:`a_{des} + NN` instead feeds the
   output back into its own regressor; under the stress sensors that loop
   chattered.) Friction of the
   mini's joints enters through features of their velocities mapped by the
   mini's model (``friction_velocity``).

The paper's scheme (:class:`~mmnn.networks.AdaptiveDecoupler`) stays
available as ``type = "rbf"``.
"""

from __future__ import annotations

import numpy as np

from .._validation import below_nyquist, positive, positive_vector
from ..estimators._signals import History
from ..estimators.acceleration import AccelerationPredictor
from ..filters import StreamingFilter
from ..interfaces import TaskErrors
from ..signals import Measurement
from ..stacking import Stacked
from ._kernels import friction_features
from .inputs import NetworkInputs
from .rbf import RBFNetwork
from .reconstruction import Reconstruction, low_pass
from .rls import RecursiveLeastSquares


class PredictedSignals(Stacked):
    """Modulating signals carried from their readings' age to the coming step.

    A joint acceleration ``a[j]`` is the derivative, and an IMU channel
    ``acc[x]``, ... the value, of a polynomial fitted to the last readings
    and evaluated ahead by the signal's lag
    (:class:`~mmnn.estimators.acceleration.AccelerationPredictor`); other
    signals are read as they are.

    Args:
        names: the modulators' single names.
        joints: every joint's name, in the measurement's order.
        n_macro: how many of them are the macro's.
        dt: control period [s].
        window: samples in each fit.
        order: polynomial order of the fits.
        paths: what the mini knows of each data path
            (:class:`~mmnn.interfaces.PathKnowledge` by path name).
    """

    shared = ("names", "_sources")
    parts = ("predictors",)

    def __init__(
        self, names, joints, n_macro: int, dt: float, window: int, order: int, paths
    ):
        self.names = tuple(names)
        joints = list(joints)
        sources, predictors = [], []
        for k, name in enumerate(self.names):
            if name.startswith("a["):
                index = joints.index(name[2:-1])
                path = "macro_joints" if index < n_macro else "mini_joints"
                source, derivative = ("v", index), 1
            elif name.startswith(("acc[", "gyro[")):
                kind = name.split("[")[0]
                index = "xyz".index(name[len(kind) + 1]) + (3 if kind == "gyro" else 0)
                path, source, derivative = "imu", ("imu", index), 0
            else:
                continue
            known = paths[path]
            sources.append((k, *source))
            predictors.append(
                AccelerationPredictor(
                    1, dt, known.delay, window, order, derivative, known.period, path
                )
            )
        self._sources = tuple(sources)
        self.predictors = predictors
        self.n_env = 1
        self._allocate()

    def _allocate(self) -> None:
        self._out = np.empty((self.n_env, len(self.names)))

    def reset(self) -> None:
        """Forget every window."""
        for predictor in self.predictors:
            predictor.reset()

    def predict(self, raw: np.ndarray, measurement: Measurement) -> np.ndarray:
        """The modulators' raw values (N, k) with the predicted ones in place."""
        out = self._out
        out[:] = raw
        for (k, kind, index), predictor in zip(
            self._sources, self.predictors, strict=True
        ):
            signal = measurement.v if kind == "v" else measurement.imu
            out[:, k] = predictor.update(signal[:, index : index + 1], measurement)[
                :, 0
            ]
        return out


class ModulatedRegressor(Stacked):
    r"""RBF activations, alone and multiplied by modulating signals.

    :math:`\psi = [\phi;\ \phi\, m_1;\ \dots;\ \phi\, m_k]`, size
    ``n_units * (1 + k)``. The modulators are old when they arrive (a macro
    acceleration from joint readings is late by the readings' age and
    filters); with ``predicted`` they are carried to the coming step
    (:class:`PredictedSignals`), so that the feedforward they shape is on
    time.

    Args:
        network: the RBF layer (its weights are not used).
        inputs: inputs of the RBF units.
        modulators: the modulating signals (e.g. ``a[macro_joint]``),
            normalised by their declared ranges.
        predicted: their predictions, or None to use them as they arrive.
    """

    parts = ("network", "inputs", "modulators", "predicted")

    def __init__(
        self,
        network: RBFNetwork,
        inputs: NetworkInputs,
        modulators: NetworkInputs,
        predicted: PredictedSignals | None = None,
    ):
        self.network = network
        self.inputs = inputs
        self.modulators = modulators
        self.predicted = predicted
        self.size = network.n_units * (1 + modulators.size)
        self.task_dim = network.n_outputs
        self.n_env = 1
        self._allocate()
        self.reset()

    def _allocate(self) -> None:
        n = self.network.n_units
        self._modulated = np.empty((self.n_env, self.modulators.size, n))

    def reset(self) -> None:
        """Reset the inputs' memory (acceleration estimates, windows)."""
        self.inputs.reset()
        self.modulators.reset()
        if self.predicted is not None:
            self.predicted.reset()

    def into(self, measurement: Measurement, x_r: np.ndarray, psi: np.ndarray) -> None:
        """Regressor psi for one tick into ``psi`` (N, size)."""
        n = self.network.n_units
        phi = self.network.compute_activations(self.inputs(measurement, x_r))
        raw = self.modulators.raw(measurement, x_r)
        if self.predicted is not None:
            raw = self.predicted.predict(raw, measurement)
        gains = self.modulators.normalize(raw)
        psi[:, :n] = phi
        np.multiply(gains[:, :, None], phi[:, None, :], out=self._modulated)
        psi[:, n : self.size] = self._modulated.reshape(psi.shape[0], -1)

    def __call__(self, measurement: Measurement, x_r: np.ndarray) -> np.ndarray:
        """Regressor psi for one tick, (N, size) (a new array)."""
        psi = np.empty((measurement.n_env, self.size))
        self.into(measurement, x_r, psi)
        return psi


class PredictionErrorDecoupler(Stacked):
    r"""Feedforward decoupler learned by RLS on the reconstructed coupling.

    Args:
        regressor: the (modulated) RBF regressor.
        kp: the mini's task stiffness per axis [1/s^2].
        kd: the mini's task damping per axis [1/s].
        lam: the mini's lambda per axis [1/s].
        dt: control period [s].
        filter_cutoff: cut-off of F [Hz].
        memory: RLS forgetting time [s].
        initial_covariance: RLS p0.
        prior: a model-based correction added to the learned one (the
            mini's own model fed the macro's motion); the network then
            learns what it misses. None for none.
        friction_velocity: with a value v_0 [rad/s], the regressor also
            carries the mini's own joint friction as its model maps it to
            the task, :math:`(J_2 M_{22}^{-1})_{ki}\tanh(\dot\theta_i/v_0)`
            and :math:`(J_2 M_{22}^{-1})_{ki}\dot\theta_i` for each axis k and
            mini joint i, so the learned correction can cancel Coulomb and
            viscous friction; None for no friction features.
        n_mini: number of mini joints (for the friction features).
        command_features: the regressor also carries the law's desired
            task acceleration :math:`a_{des}`, so that the learned correction
            can cancel what an error of the mini's own inertia model makes of
            it (module docstring, 4.).
        prior_weights: where the weights of the regressor's own columns
            start (the rest start at zero): a regressor that spells out a
            model's prediction (:meth:`~.model_regressor.ModelRegressor.prior_weights`)
            starts at that prediction.

    Attributes:
        rls: the learner (its ``weights`` are W).
        activations: this tick's regressor psi, (N, n_features).

    The end-point sensor's latency L, by which the learning is delayed, is
    read from the samples' time stamps.
    """

    shared = (
        "task_dim",
        "size",
        "dt",
        "friction",
        "command_features",
        "n_mini",
    )
    env_fields = ("friction_velocity", "filter_cutoff")
    parts = (
        "regressor",
        "rls",
        "prior",
        "_reconstruction",
        "_psi_filter",
        "_nn_filter",
        "_psi_delayed",
        "_nn_delayed",
    )

    def __init__(
        self,
        regressor: ModulatedRegressor,
        kp,
        kd,
        lam,
        dt: float,
        filter_cutoff: float = 1.0,
        memory: float = 10.0,
        initial_covariance: float = 10.0,
        prior=None,
        friction_velocity: float | None = None,
        n_mini: int = 0,
        command_features: bool = False,
    ):
        m = regressor.task_dim
        self.prior = prior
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
        self.n_mini = int(n_mini)
        n_friction = 2 * m * self.n_mini if self.friction else 0
        self.command_features = bool(command_features)
        self.size = regressor.size + n_friction + (m if self.command_features else 0)
        self.task_dim = m
        self.regressor = regressor
        self.dt = positive(dt, "dt")
        cutoff = below_nyquist(
            positive(filter_cutoff, "filter_cutoff"), dt, "filter_cutoff"
        )
        self.filter_cutoff = np.array([cutoff])
        kp, kd, lam = (
            positive_vector(g, m, name)
            for g, name in ((kp, "kp"), (kd, "kd"), (lam, "lam"))
        )
        self._reconstruction = Reconstruction(kp, kd, lam, dt, cutoff)
        b, a = low_pass(cutoff, dt)
        self._psi_filter = StreamingFilter(b, a, self.size)
        self._nn_filter = StreamingFilter(b, a, m)
        self.rls = RecursiveLeastSquares(self.size, m, dt, memory, initial_covariance)
        self._psi_delayed = History(self.size)
        self._nn_delayed = History(m)
        self.n_env = 1
        self._allocate()
        self.reset()

    def _allocate(self) -> None:
        n, m = self.n_env, self.task_dim
        self.activations = np.zeros((n, self.size))
        self._learned = np.empty((n, 1, m))
        self._target = np.empty((n, m))
        self._output = np.empty((n, m))
        self._tanh = np.empty((n, self.n_mini))

    @property
    def weights(self) -> np.ndarray:
        """W, (N, n_features, m)."""
        return self.rls.weights

    def reset(self) -> None:
        """Zero the weights and every filter; empty the delay lines."""
        self.rls.reset()
        self.regressor.reset()
        self._reconstruction.reset()
        for part in (
            self._psi_filter,
            self._nn_filter,
            self._psi_delayed,
            self._nn_delayed,
        ):
            part.reset()
        if self.prior is not None:
            self.prior.reset()
        self.activations[:] = 0.0

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        """NN for this tick, (N, m); learns from the error the sensor reports now."""
        psi = self.activations
        self.regressor.into(measurement, task.x_r, psi)
        start = self.regressor.size
        if self.friction:
            start = self._friction_features(measurement, task, psi, start)
        if self.command_features:
            psi[:, start : start + self.task_dim] = task.desired_acceleration
        latency = measurement.latency_steps("end_point")
        eps = self._reconstruction.missed(task, latency)
        for line in (self._psi_delayed, self._nn_delayed):
            line.ensure(latency + 1)
        if self._psi_delayed.count >= latency + 1:
            nn_f = self._nn_delayed.ago(latency + 1)
            np.add(eps, nn_f, out=self._target)
            self.rls.update(self._psi_delayed.ago(latency + 1), self._target)
        np.matmul(psi[:, None, :], self.rls.weights, out=self._learned)
        learned = self._learned[:, 0]
        self._psi_delayed.push_filtered(self._psi_filter, psi)
        self._nn_delayed.push_filtered(self._nn_filter, learned)
        if self.prior is None:
            return learned
        np.add(
            self.prior.compute_correction(measurement, task), learned, out=self._output
        )
        return self._output

    def _friction_features(self, measurement, task, psi, start: int) -> int:
        """The mini's joint friction mapped to the task by its own model, into psi."""
        terms = task.model_terms
        mass, jac = terms.mass_matrix, terms.jacobian
        gain = np.swapaxes(
            np.linalg.solve(np.swapaxes(mass, 1, 2), np.swapaxes(jac, 1, 2)), 1, 2
        )  # J M^-1, (N, m, n)
        v = measurement.v_mini
        np.divide(v, self.friction_velocity, out=self._tanh)
        np.tanh(self._tanh, out=self._tanh)
        friction_features(gain, v, self._tanh, psi, start)
        return start + 2 * gain.shape[1] * gain.shape[2]
