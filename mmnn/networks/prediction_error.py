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

import math
from collections import deque

import numpy as np
import scipy  # scipy.signal loads on first use (tests/test_public_api.py)

from .._validation import non_negative, positive, positive_vector
from ..estimators.acceleration import AccelerationPredictor
from ..filters import StreamingFilter
from ..interfaces import TaskErrors
from ..sensors import Measurement
from .inputs import NetworkInputs
from .rbf import RBFNetwork
from .rls import RecursiveLeastSquares


class PredictedSignals:
    """Modulating signals carried from their readings' age to the coming step.

    A joint acceleration ``a[j]`` is the derivative, and an IMU channel
    ``acc[x]``, ... the value, of a polynomial fitted to the last readings
    and evaluated ahead by the signal's lag
    (:class:`~mmnn.estimators.acceleration.AccelerationPredictor`); other
    signals are read as they are.

    Args:
        names: the modulators' single names.
        joints: every joint's name, in the measurement's order.
        dt: control period [s].
        leads: per modulator, how far ahead of its newest reading it is
            wanted [s].
        window: samples in each fit.
        order: polynomial order of the fits.
        timing: per modulator, its data path's ``(period, latency)`` [control
            steps]; every step, on time, by default.
    """

    def __init__(
        self, names, joints, dt: float, leads, window: int, order: int, timing=None
    ):
        self.names = tuple(names)
        joints = list(joints)
        self._sources = []
        timing = [(1, 0)] * len(self.names) if timing is None else list(timing)
        for name, lead, (period, latency) in zip(
            self.names, leads, timing, strict=True
        ):
            if name.startswith("a["):
                source = ("v", joints.index(name[2:-1]), 1)
            elif name.startswith("acc["):
                source = ("acc", "xyz".index(name[4]), 0)
            elif name.startswith("gyro["):
                source = ("gyro", "xyz".index(name[5]), 0)
            else:
                source = None
            predictor = (
                None
                if source is None
                else AccelerationPredictor(
                    1, dt, lead, window, order, source[2], period, latency
                )
            )
            self._sources.append((source, predictor))

    def reset(self) -> None:
        """Forget every window."""
        for _, predictor in self._sources:
            if predictor is not None:
                predictor.reset()

    def predict(self, raw: np.ndarray, measurement: Measurement) -> np.ndarray:
        """The modulators' raw values with the predicted ones in place, (k,)."""
        out = raw.copy()
        for k, (source, predictor) in enumerate(self._sources):
            if source is None:
                continue
            kind, index, _ = source
            if kind == "v":
                reading = measurement.v[index]
            else:
                imu = measurement.imu
                reading = (imu.accel if kind == "acc" else imu.gyro)[index]
            out[k] = predictor.update(np.array([reading]))[0]
        return out


class ModulatedRegressor:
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
        self.reset()

    def reset(self) -> None:
        """Reset the inputs' memory (acceleration estimates, windows)."""
        self.inputs.reset()
        self.modulators.reset()
        if self.predicted is not None:
            self.predicted.reset()

    def __call__(self, measurement: Measurement, x_r: np.ndarray) -> np.ndarray:
        """Regressor psi for one step, (size,)."""
        phi = self.network.compute_activations(self.inputs(measurement, x_r))
        raw = self.modulators.raw(measurement, x_r)
        if self.predicted is not None:
            raw = self.predicted.predict(raw, measurement)
        gains = self.modulators.normalize(raw)
        return np.concatenate((phi, np.outer(gains, phi).ravel()))


class PredictionErrorDecoupler:
    r"""Feedforward decoupler learned by RLS on the reconstructed coupling.

    Args:
        regressor: the (modulated) RBF regressor.
        kp: the mini's task stiffness per axis [1/s^2].
        kd: the mini's task damping per axis [1/s].
        lam: the mini's lambda per axis [1/s].
        dt: control period [s].
        latency: end-point sensor latency [control steps].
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
        command_features: the regressor also carries the law's desired
            task acceleration :math:`a_{des}`, so that the learned correction
            can cancel what an error of the mini's own inertia model makes of
            it (module docstring, 4.).

    Attributes:
        rls: the learner (its ``weights`` are W).
    """

    def __init__(
        self,
        regressor: ModulatedRegressor,
        kp,
        kd,
        lam,
        dt: float,
        latency: int = 0,
        filter_cutoff: float = 1.0,
        memory: float = 10.0,
        initial_covariance: float = 10.0,
        prior=None,
        friction_velocity: float | None = None,
        n_mini: int = 0,
        command_features: bool = False,
    ):
        m = regressor.network.n_outputs
        self.prior = prior
        self.friction_velocity = (
            None
            if friction_velocity is None
            else positive(friction_velocity, "friction_velocity")
        )
        n_friction = 2 * m * n_mini if friction_velocity is not None else 0
        self.command_features = bool(command_features)
        self.size = regressor.size + n_friction + (m if self.command_features else 0)
        self.task_dim = m
        self.regressor = regressor
        self.dt = positive(dt, "dt")
        self.latency = int(non_negative(latency, "latency"))
        self.filter_cutoff = positive(filter_cutoff, "filter_cutoff")
        kp, kd, lam = (
            positive_vector(g, m, name)
            for g, name in ((kp, "kp"), (kd, "kd"), (lam, "lam"))
        )
        tau = 1.0 / (2.0 * math.pi * self.filter_cutoff)
        # eps = F (s^2 + kd s + kp) / (s + lam) e_v, one biquad per axis
        self._error_filters = [
            StreamingFilter(
                *scipy.signal.bilinear(
                    [1.0, kd[k], kp[k]],
                    np.polymul([tau, 1.0], [1.0, lam[k]]),
                    fs=1.0 / dt,
                ),
                1,
            )
            for k in range(m)
        ]
        b, a = scipy.signal.bilinear([1.0], [tau, 1.0], fs=1.0 / dt)
        self._psi_filter = StreamingFilter(b, a, self.size)
        self._nn_filter = StreamingFilter(b, a, m)
        self._reference_filter = StreamingFilter(b, a, m)
        self._kp, self._kd, self._lam = kp, kd, lam
        self.rls = RecursiveLeastSquares(self.size, m, dt, memory, initial_covariance)
        self.reset()

    @property
    def weights(self) -> np.ndarray:
        """W, (n_features, m)."""
        return self.rls.weights

    def reset(self) -> None:
        """Zero the weights and every filter; empty the delay line."""
        self.rls.reset()
        self.regressor.reset()
        for f in self._error_filters:
            f.reset()
        self._psi_filter.reset()
        self._nn_filter.reset()
        self._reference_filter.reset()
        self._origin: np.ndarray | None = None
        self._references: deque[np.ndarray] = deque(maxlen=self.latency + 1)
        if self.prior is not None:
            self.prior.reset()
        self._delayed: deque[tuple[np.ndarray, np.ndarray]] = deque(
            maxlen=self.latency + 1
        )
        self.activations = np.zeros(self.size)

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        """NN for this step; learns from the error the sensor reports now."""
        psi = self.regressor(measurement, task.x_r)
        if self.friction_velocity is not None:
            psi = np.concatenate((psi, self._friction_features(measurement, task)))
        if self.command_features:
            psi = np.concatenate((psi, task.desired_acceleration))
        self.activations = psi
        eps = self._reconstruct(task)
        if len(self._delayed) == self.latency + 1:
            psi_f, nn_f = self._delayed[0]
            self.rls.update(psi_f, eps + nn_f)
        learned = psi @ self.rls.weights
        self._delayed.append(
            (self._psi_filter.step(psi), self._nn_filter.step(learned))
        )
        if self.prior is None:
            return learned
        return self.prior.compute_correction(measurement, task) + learned

    def _reconstruct(self, task: TaskErrors) -> np.ndarray:
        r"""The coupling the output missed, filtered by F: :math:`\varepsilon`.

        :math:`\varepsilon = F[\ddot x_r + K_d\dot x_r + K_p x_r]
        - F\frac{s^2 + K_d s + K_p}{s + \lambda}[\dot x + \lambda x]`, the
        measured end-point's part through the filter of the module docstring
        and the reference's part from its own derivatives (as the law uses
        them), taken L steps back to meet the measurement it is compared
        with. For a constant reference it is that filter applied to
        :math:`e_v`; a reference that jumps (a set-point moved at once) is
        not differentiated, so the jump is not mistaken for coupling.
        Positions are taken from the first reference, so that the filters
        start at rest.
        """
        if self._origin is None:
            self._origin = task.x_r.copy()
        x_r = task.x_r - self._origin
        # the measured end-point's xd + lam x, from the law's own e_v
        measured = task.xd_r + self._lam * x_r - task.filtered_error
        reference = task.xdd_r + self._kd * task.xd_r + self._kp * x_r
        # the reference as it was when the measurement was taken (L steps ago)
        self._references.append(self._reference_filter.step(reference))
        return self._references[0] - np.array(
            [
                f.step(x)[0]
                for f, x in zip(
                    self._error_filters, measured.reshape(-1, 1), strict=True
                )
            ]
        )

    def _friction_features(self, measurement: Measurement, task: TaskErrors):
        """The mini's joint friction mapped to the task by its own model."""
        terms = task.model_terms
        gain = np.linalg.solve(terms.mass_matrix.T, terms.jacobian.T).T  # J M^-1
        v = measurement.v_mini
        coulomb = gain * np.tanh(v / self.friction_velocity)[None, :]
        viscous = gain * v[None, :]
        return np.concatenate((coulomb.ravel(), viscous.ravel()))
