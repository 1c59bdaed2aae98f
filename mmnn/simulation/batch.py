r"""Many runs of one arm stepped together: the study engine's batched loop.

A study runs hundreds of closed loops that differ only in their settings.
One run at a time, each control step pays Python's call overhead dozens of
times for a few hundred floating-point operations. Here ``N`` built runs
(:class:`~mmnn.experiments.Experiment`) whose true arms are the same
Pinocchio model advance together, one control step for all of them at a
time:

- the plant: RK4 (:func:`~.integrators.batch_rk4_stage`) over Pinocchio's
  ``abaInParallel`` on a ``ModelPool`` of the true model — four calls per
  step for the whole batch;
- the controllers' and the paper's decoupler's arithmetic: the compiled
  kernels of the single-run path, looped over the environments inside one
  compiled call (``batch_*`` in :mod:`mmnn.controllers._kernels`,
  :mod:`mmnn.networks._kernels`);
- what stays per environment: each run's own Pinocchio models — the true
  end-point (forward kinematics) and the mini's own model (eq. 7's terms),
  which may differ from run to run (inertia error); one call for the batch
  each (:meth:`~mmnn.model.MacroMiniModel.task_states`,
  :class:`~mmnn.model.MiniModels`), which loops over the environments in
  compiled code when the helper of :mod:`mmnn.model._native` is built;
- the sensors (:class:`~mmnn.sensors.batch.BatchedSensors`: joint data
  paths, the end-point sensor with each run's own noise, the velocity
  estimate) and mmnn's default decoupler
  (:class:`~mmnn.networks.batch.BatchedPredictionError`: regressor, filters,
  least squares, the mini model's prior) in their batched forms, which
  compute each environment's numbers with its single run's operations.

Every environment computes what its single run computes, operation for
operation: the same kernels on the same numbers, Pinocchio's same
algorithms in the same frame convention (``tests/test_batch.py`` holds the
two engines equal bit for bit). Runs
stop the way single runs stop (same times, same reasons) and leave the
batch; the others go on.

What it supports is what the paper's experiments and the studies over them
use: a rigid plant without plant effects, RK4, exact or modelled sensors
without a base IMU (the runs of one batch share their data paths' timing),
no privileged observers, a macro joint controller with constant inertia and
a constant set-point, the square task-space mini law (eq. 17) on a constant
reference, and the decouplers ``none``, ``rbf`` (joint and task inputs) and
``prediction_error`` (mmnn's default, without IMU inputs).
:func:`batch_obstacle` names what keeps a run out; such a run goes through
the single-run :class:`~.simulator.Simulator` (the study engine decides).

A run keeps what a study row needs: the rows of its metrics window, the
largest weight norm and its outcome (:class:`BatchOutcome`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..controllers._kernels import (
    batch_condition_number,
    batch_joint_torque,
    batch_square_task_torque,
    batch_task_errors,
)
from ..controllers.decoupler import NoDecoupler
from ..controllers.macro import MacroComputedTorqueController, MacroPDGravityController
from ..controllers.mini import MiniTaskSpaceController
from ..controllers.references import ConstantReference
from ..errors import SingularJacobian
from ..model.mini import MiniModels
from ..networks._kernels import batch_rbf_step, batch_weights_norm
from ..networks.batch import (
    BatchedPredictionError,
    prediction_error_obstacle,
    prediction_error_signature,
)
from ..networks.decoupler import AdaptiveDecoupler
from ..networks.prediction_error import PredictionErrorDecoupler
from ..sensors.batch import BatchedSensors, sensor_obstacle, sensor_signature
from .integrators import RK4Integrator, batch_rk4_stage
from .log import window_mask
from .recorder import _weight_stride
from .simulator import blow_up, condition_note


@dataclass
class BatchOutcome:
    """What one environment of a batch leaves: its window rows or its divergence.

    Attributes:
        steps: control steps of the whole run (when it completed).
        rows: indices of the metrics window's steps.
        q, v, a: true joint positions [rad], velocities [rad/s] and
            accelerations at the start of each window step [rad/s^2],
            (T, nv) each.
        x: true end-point position, (T, m) [m].
        x_ref: the (constant) task reference, (m,) [m].
        tau: controller torques as commanded, (T, nv) [N m].
        correction: decoupler output NN (eq. 17), (T, m) [m/s^2].
        weights_norm_max: largest norm of the decoupler's weights over the
            run (sampled as the single run's log samples them).
        diverged: None, or ``(t, reason)`` as
            :class:`~mmnn.errors.SimulationDiverged` would carry them.
        wall_time_s: the batch's wall time shared by its environments [s].
    """

    steps: int
    rows: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    x: np.ndarray
    x_ref: np.ndarray
    tau: np.ndarray
    correction: np.ndarray
    weights_norm_max: float = 0.0
    diverged: tuple[float, str] | None = None
    wall_time_s: float = float("nan")

    @property
    def error(self) -> np.ndarray:
        """True task error e = x_r - x over the window, (T, m) [m]."""
        return self.x_ref - self.x


_MACROS = (MacroComputedTorqueController, MacroPDGravityController)


def batch_obstacle(experiment) -> str | None:
    """Why a built run cannot be stepped in a batch; None if it can."""
    sim = experiment.simulator
    plant, mini, macro = sim.plant, sim.mini_controller, sim.macro_controller
    sensor = sensor_obstacle(sim.sensor)
    default = (
        prediction_error_obstacle(mini.decoupler)
        if isinstance(mini.decoupler, PredictionErrorDecoupler)
        else None
    )
    checks = (
        (plant._effects, "plant effects (friction, drives, a flexible macro)"),
        (not isinstance(plant.integrator, RK4Integrator), "an integrator not RK4"),
        (sensor is not None, sensor),
        (bool(sim.observers), "a privileged observer (oracle, floor)"),
        (
            not isinstance(macro, _MACROS),
            f"the macro controller {type(macro).__name__}",
        ),
        (
            isinstance(macro, MacroComputedTorqueController) and macro.inertia is None,
            "a macro inertia evaluated at every reading",
        ),
        (
            not isinstance(macro.reference, ConstantReference),
            "a macro reference that moves",
        ),
        (
            type(mini) is not MiniTaskSpaceController or not mini._square,
            "a mini law that is not the square task-space law",
        ),
        (
            not isinstance(mini.reference, ConstantReference),
            "a task reference that moves",
        ),
        (
            not isinstance(
                mini.decoupler,
                NoDecoupler | AdaptiveDecoupler | PredictionErrorDecoupler,
            ),
            f"the decoupler {type(mini.decoupler).__name__}",
        ),
        (default is not None, f"a default decoupler with {default}"),
        (
            isinstance(mini.decoupler, AdaptiveDecoupler)
            and (mini.decoupler.inputs._with_accel or mini.decoupler.inputs._with_imu),
            "acceleration or IMU network inputs",
        ),
    )
    for failed, what in checks:
        if failed:
            return f"the batched loop does not model {what}"
    return None


def batch_signature(experiment) -> tuple | None:
    """What runs sharing a batch must share; None if this run cannot join one.

    The control period, the number of steps, the metrics window, the true
    model's digest (equal models: the copies of the batched ABA's pool) and
    the sensors' timing (:func:`~mmnn.sensors.batch.sensor_signature`).
    """
    if batch_obstacle(experiment) is not None:
        return None
    sim, scenario = experiment.simulator, experiment.scenario
    return (
        sim.dt,
        sim.steps_for(scenario.duration),
        tuple(scenario.metrics_window),
        sim.plant.model.digest(),
        sensor_signature(sim.sensor),
    )


def batch_groups(experiments) -> list[list[int]]:
    """Indices of the runs that can share a batch: equal :func:`batch_signature`.

    Runs with a :func:`batch_obstacle` are left out.
    """
    groups: dict[tuple, list[int]] = {}
    for i, experiment in enumerate(experiments):
        signature = batch_signature(experiment)
        if signature is not None:
            groups.setdefault(signature, []).append(i)
    return list(groups.values())


@dataclass
class _RBFGroup:
    """The paper's decouplers of a contiguous slice of the batch, stacked."""

    start: int
    stop: int
    centers: np.ndarray
    scale2: np.ndarray
    neg_inv_2s2: np.ndarray
    index: np.ndarray
    gain: np.ndarray
    sigma: np.ndarray
    dt: np.ndarray
    exact: np.ndarray
    update_first: np.ndarray
    stride: np.ndarray
    weights: np.ndarray = field(init=False)
    phi: np.ndarray = field(init=False)

    def __post_init__(self):
        n, m = self.centers.shape[1], self.gain.shape[1]
        self.weights = np.zeros((self.stop - self.start, n, m))
        self.phi = np.zeros((self.stop - self.start, n))

    def keep(self, mask: np.ndarray) -> _RBFGroup | None:
        """This group after dropping the environments ``mask`` leaves out."""
        own = mask[self.start : self.stop]
        if not own.any():
            return None
        weights = self.weights[own]
        kept = _RBFGroup(
            self.start,
            self.start + int(own.sum()),
            *(
                getattr(self, name)[own]
                for name in (
                    "centers",
                    "scale2",
                    "neg_inv_2s2",
                    "index",
                    "gain",
                    "sigma",
                    "dt",
                    "exact",
                    "update_first",
                    "stride",
                )
            ),
        )
        kept.weights = weights
        return kept


def _rbf_group(decouplers) -> _RBFGroup:
    """The paper's decouplers of the batch's first environments, stacked."""
    networks = [d.network for d in decouplers]
    return _RBFGroup(
        0,
        len(decouplers),
        np.stack([n.raw_centers for n in networks]),
        np.stack([n.raw_scale2 for n in networks]),
        np.stack([n.neg_inv_2s2 for n in networks]),
        np.stack([d.inputs._index for d in decouplers]),
        np.stack([d.law.gain for d in decouplers]),
        np.array([d.law.sigma for d in decouplers]),
        np.array([d.law.dt for d in decouplers]),
        np.array([d.law.exact for d in decouplers]),
        np.array([d._update_first for d in decouplers]),
        np.array([_weight_stride(n.weights) for n in networks]),
    )


@dataclass
class _DefaultGroup:
    """mmnn's default decouplers of some environments (equal signatures)."""

    rows: np.ndarray
    decoupler: BatchedPredictionError
    stride: int


def _default_groups(decouplers, n_macro: int) -> list[_DefaultGroup]:
    """The batch's default decouplers, grouped by what their batched form shares."""
    groups: dict[tuple, list[int]] = {}
    for e, d in enumerate(decouplers):
        if isinstance(d, PredictionErrorDecoupler):
            groups.setdefault(prediction_error_signature(d), []).append(e)
    return [
        _DefaultGroup(
            np.array(rows),
            BatchedPredictionError([decouplers[e] for e in rows], n_macro),
            _weight_stride(decouplers[rows[0]].weights),
        )
        for rows in groups.values()
    ]


class BatchedLoop:
    """``N`` runs of one true arm, stepped together (see the module docstring).

    Args:
        experiments: built runs of one :func:`batch_groups` group.

    Raises:
        ValueError: a run has a :func:`batch_obstacle`, or the runs do not
            share their arm, period and length.
    """

    def __init__(self, experiments):
        experiments = list(experiments)
        if not experiments:
            raise ValueError("a batch needs at least one run")
        if batch_groups(experiments) != [list(range(len(experiments)))]:
            reasons = {batch_obstacle(e) for e in experiments} - {None}
            raise ValueError(
                "these runs cannot share a batch: "
                + (
                    "; ".join(sorted(reasons))
                    or "their arms, periods or lengths differ"
                )
            )
        # the paper's decouplers first, so that they form one contiguous slice
        order = sorted(
            range(len(experiments)),
            key=lambda i: (
                not isinstance(
                    experiments[i].simulator.mini_controller.decoupler,
                    AdaptiveDecoupler,
                )
            ),
        )
        self.order = order
        self.experiments = [experiments[i] for i in order]
        first = self.experiments[0].simulator
        self.dt = first.dt
        self.steps = first.steps_for(self.experiments[0].scenario.duration)

    def run(self) -> list[BatchOutcome]:
        """Run every environment to its end; one outcome per run, in input order."""
        start = time.perf_counter()
        outcomes = _Run(self.experiments, self.dt, self.steps).run()
        wall = (time.perf_counter() - start) / len(outcomes)
        result: list[BatchOutcome | None] = [None] * len(outcomes)
        for position, outcome in zip(self.order, outcomes, strict=True):
            outcome.wall_time_s = wall
            result[position] = outcome
        return result


def _torque(macro) -> bool:
    """Computed torque (eq. 6: its inertia, its reference's acceleration), not PD."""
    return isinstance(macro, MacroComputedTorqueController)


class _Run:
    """One batched run: the stacked state, stepped until every run has ended."""

    def __init__(self, experiments, dt: float, steps: int):
        self.dt, self.steps = dt, steps
        n_env = len(experiments)
        sims = [e.simulator for e in experiments]
        plant = sims[0].plant
        self.nv, self.nm, self.m = plant.nv, plant.n_macro, plant.task_dim
        for sim in sims:
            sim.mini_controller.reset()  # the decouplers' weights to zero
            sim.disturbance.reset()
        self.aba = plant.model.batch_forward_dynamics_function(n_env)
        env = {}
        env["q"] = np.stack([e.q0 for e in experiments]).astype(float)
        env["v"] = np.stack([e.v0 for e in experiments]).astype(float)
        env["tau_dist"] = np.stack(
            [s.disturbance.sample(np.arange(steps) * dt) for s in sims]
        )
        macros = [s.macro_controller for s in sims]
        env["scale"] = np.stack(
            [m.inertia if _torque(m) else m._identity for m in macros]
        )
        refs = [m.reference.evaluate(0.0) for m in macros]
        env["q_r"] = np.stack([r[0] for r in refs])
        env["v_r"] = np.stack([r[1] for r in refs])
        env["a_r"] = np.stack(
            [
                r[2] if _torque(m) else m._no_feedforward
                for r, m in zip(refs, macros, strict=True)
            ]
        )
        env["kp"] = np.stack([m.kp for m in macros])
        env["kd"] = np.stack([m.kd for m in macros])
        minis = [s.mini_controller for s in sims]
        env["x_r"] = np.stack([c.reference.evaluate(0.0)[0] for c in minis])
        env["gains"] = np.stack([c._gains for c in minis])
        env["condition_limit"] = np.array([c.condition_limit for c in minis])
        env["bound2"] = np.array([s._bound2 for s in sims])
        env["worst"] = np.full(n_env, -np.inf)
        env["worst_k"] = np.zeros(n_env, dtype=int)
        env["weights_max"] = np.zeros(n_env)
        env["id"] = np.arange(n_env)
        window = experiments[0].scenario.metrics_window
        rows = np.flatnonzero(window_mask(np.arange(steps) * dt, dt, *window))
        self.rows = rows
        self.first_row = int(rows[0]) if rows.size else steps
        n_rows = rows.size
        for name, width in (
            ("rec_q", self.nv),
            ("rec_v", self.nv),
            ("rec_a", self.nv),
            ("rec_x", self.m),
            ("rec_tau", self.nv),
            ("rec_corr", self.m),
        ):
            env[name] = np.full((n_env, n_rows, width), np.nan)
        self.env = env
        self.gravity_free = all(m.model.gravity_free for m in macros)
        self.true_model = plant.model  # equal digests: one arm for all
        self.minis = MiniModels(c.model for c in minis)
        self.macro_gravity = [m._gravity for m in macros]
        rbf = [c.decoupler for c in minis if isinstance(c.decoupler, AdaptiveDecoupler)]
        self.rbf = _rbf_group(rbf) if rbf else None
        self.sensors = BatchedSensors([s.sensor for s in sims], self.nm)
        self.defaults = _default_groups([c.decoupler for c in minis], self.nm)
        self._reading = None  # this step's readings (k, arrays)
        self.bounds = [s.error_bound for s in sims]
        self.outcomes: dict[int, BatchOutcome] = {}
        self.x_ref_all = env["x_r"].copy()

    # -- the loop ------------------------------------------------------------

    def run(self) -> list[BatchOutcome]:
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(self.steps):
                if not self.env["id"].size:
                    break
                self._step(k)
        env = self.env
        for i, ident in enumerate(env["id"]):
            self.outcomes[int(ident)] = self._outcome(i, None)
        return [self.outcomes[i] for i in range(len(self.outcomes))]

    def _step(self, k: int) -> None:
        env, nm, m, dt = self.env, self.nm, self.m, self.dt
        n_env = env["id"].size
        q, v = env["q"], env["v"]
        x, xd = self.true_model.task_states(q, v)  # one true arm for all
        error = env["x_r"] - x
        far = ~(np.einsum("ij,ij->i", error, error) <= env["bound2"])
        if far.any():
            self._stop(
                far,
                k * dt,
                [
                    f"true task error {math.sqrt(float(error[i] @ error[i])):.4g} m "
                    f"exceeds the bound {self.bounds[i]} m"
                    for i in np.flatnonzero(far)
                ],
                steps_done=k,
            )
            return self._step(k) if self.env["id"].size else None
        if self._reading is None or self._reading[0] != k:  # once per step
            self._reading = (k, self.sensors.measure(k, q, v, x, xd))
        q_m, v_m, x_m, xd_m = self._reading[1]
        # each run's own mini knowledge, from its joint readings
        mass, nle, jac, jdv = self.minis.evaluate_readings(q_m, v_m[:, nm:])
        cond = np.empty(n_env)
        batch_condition_number(jac, cond)  # what eq. (17)'s solve checks first
        singular = ~(cond <= env["condition_limit"])
        if singular.any():
            reasons = [
                str(SingularJacobian(cond[i], q_m[i], env["condition_limit"][i]))
                for i in np.flatnonzero(singular)
            ]
            self._stop(singular, k * dt, reasons, steps_done=k)
            return self._step(k) if self.env["id"].size else None
        tau = np.empty((n_env, self.nv))
        offset = (
            np.zeros((n_env, nm))
            if self.gravity_free
            else np.stack([g(q[e, :nm]) for e, g in enumerate(self.macro_gravity)])
        )
        batch_joint_torque(
            env["scale"],
            env["a_r"],
            env["kp"],
            env["kd"],
            env["q_r"],
            env["v_r"],
            q[:, :nm],
            v[:, :nm],
            offset,
            tau[:, :nm],
        )
        errors = np.empty((n_env, 4, m))
        zero = np.zeros((n_env, m))
        batch_task_errors(env["x_r"], zero, zero, x_m, xd_m, env["gains"], errors)
        correction = np.zeros((n_env, m))
        group = self.rbf
        if group is not None:
            s = slice(group.start, group.stop)
            batch_rbf_step(
                group.centers,
                group.scale2,
                group.neg_inv_2s2,
                group.index,
                q_m[s],
                v_m[s],
                x_m[s],
                env["x_r"][s],
                group.weights,
                errors[s, 2],
                group.gain,
                group.sigma,
                group.dt,
                group.exact,
                group.update_first,
                group.phi,
                correction[s],
            )
        for g in self.defaults:
            r = g.rows
            correction[r] = g.decoupler.compute_correction(
                q_m[r], v_m[r], x_m[r], env["x_r"][r], errors[r], mass[r], jac[r]
            )
        batch_square_task_torque(
            mass, nle, jac, errors[:, 3], jdv, correction, tau[:, nm:], cond
        )
        better = cond > env["worst"]
        env["worst"] = np.where(better, cond, env["worst"])
        env["worst_k"] = np.where(better, k, env["worst_k"])
        if group is not None:
            sampled = k % group.stride == 0
            if sampled.any():
                norm = np.empty(group.stop - group.start)
                batch_weights_norm(group.weights, norm)
                s = slice(group.start, group.stop)
                env["weights_max"][s] = np.where(
                    sampled,
                    np.maximum(env["weights_max"][s], norm),
                    env["weights_max"][s],
                )
        for g in self.defaults:
            if k % g.stride == 0:
                norm = np.empty(g.rows.size)
                batch_weights_norm(g.decoupler.weights, norm)
                env["weights_max"][g.rows] = np.maximum(
                    env["weights_max"][g.rows], norm
                )
        total = tau + env["tau_dist"][:, k]
        q_next, v_next, a_start = self._rk4(q, v, total)
        r = k - self.first_row
        if 0 <= r < self.rows.size:
            env["rec_q"][:, r] = q
            env["rec_v"][:, r] = v
            env["rec_a"][:, r] = a_start
            env["rec_x"][:, r] = x
            env["rec_tau"][:, r] = tau
            env["rec_corr"][:, r] = correction
        env["q"], env["v"] = q_next, v_next
        blown = ~np.isfinite(v_next).all(axis=1)
        if blown.any():
            self._stop(
                blown,
                (k + 1) * dt,
                [blow_up(v_next[i]) for i in np.flatnonzero(blown)],
                steps_done=k + 1,
            )

    def _rk4(self, q, v, tau):
        """One RK4 step of every environment (eq. 1 on the true arm, ABA)."""
        n_env, nv, dt = q.shape[0], self.nv, self.dt
        aba = self.aba
        work = np.empty((6, n_env, nv))
        a_start = np.empty((n_env, nv))
        aba(q, v, tau, a_start)
        batch_rk4_stage(1, q, v, a_start, dt, work)
        a = np.empty((n_env, nv))
        for stage in (2, 3, 4):
            aba(work[2], work[3], tau, a)
            batch_rk4_stage(stage, q, v, a, dt, work)
        return work[4].copy(), work[5].copy(), a_start

    # -- ending runs ---------------------------------------------------------

    def _stop(self, which: np.ndarray, t: float, reasons, steps_done: int) -> None:
        """End the runs ``which`` at time ``t`` [s]; drop them from the batch."""
        env = self.env
        for i, reason in zip(np.flatnonzero(which), reasons, strict=True):
            worst = None
            if steps_done > 0:
                worst = (float(env["worst"][i]), int(env["worst_k"][i]) * self.dt)
                if not math.isfinite(worst[0]):
                    worst = (math.nan, 0.0)
            self.outcomes[int(env["id"][i])] = self._outcome(
                i, (t, reason + condition_note(worst))
            )
        keep = ~which
        for name in list(env):
            env[name] = env[name][keep]
        self.minis.keep(keep)
        for name in ("macro_gravity", "bounds"):
            setattr(
                self,
                name,
                [f for f, k in zip(getattr(self, name), keep, strict=True) if k],
            )
        if self.rbf is not None:
            self.rbf = self.rbf.keep(keep)
        self.sensors.keep(keep)
        if self._reading is not None:
            k, reading = self._reading
            self._reading = (k, tuple(r[keep] for r in reading))
        position = np.cumsum(keep) - 1
        defaults = []
        for g in self.defaults:
            own = keep[g.rows]
            if own.any():
                g.decoupler.keep(own)
                defaults.append(
                    _DefaultGroup(position[g.rows[own]], g.decoupler, g.stride)
                )
        self.defaults = defaults

    def _outcome(self, i: int, diverged) -> BatchOutcome:
        env = self.env
        ident = int(env["id"][i])
        return BatchOutcome(
            steps=self.steps,
            rows=self.rows,
            q=env["rec_q"][i],
            v=env["rec_v"][i],
            a=env["rec_a"][i],
            x=env["rec_x"][i],
            x_ref=self.x_ref_all[ident],
            tau=env["rec_tau"][i],
            correction=env["rec_corr"][i],
            weights_norm_max=float(env["weights_max"][i]),
            diverged=diverged,
        )
