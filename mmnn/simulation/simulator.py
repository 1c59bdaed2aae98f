"""Closed-loop simulation: sensors -> controllers -> plant, at a fixed step.

The one closed loop of mmnn. It steps N environments of one arm at once
(every piece has a leading environment axis; a single run is N = 1). Each
control step (period ``dt``):

1. the sensor hardware samples the true state and delivers what arrives
   (:class:`~mmnn.signals.Readings`);
2. the macro's closed controller computes its torque from the macro's own
   joints; every privileged reference on the mini's side is handed the
   true plant; the mini's side (a :class:`mmnn.Controller`, or a
   reference) computes the mini's torque from the readings;
3. the disturbance is sampled at the start of the step (or supplied by the
   caller of :meth:`Simulator.step`);
4. the plant is integrated over the step with every torque held.

With an actuation delay of d steps (``actuation_delay``), the mini's
torque computed at step k is applied over step k + d (zero before the
first command arrives): d = 1 is a controller that reads a step's samples
at its boundary and whose command the drive takes at the next boundary,
as a served robot over a network (``docs/real-loop.md``). The log's mini
torque is the one applied.

The mini's side may be several pieces, each stepping a contiguous range of
the environments (runs of one arm with different decouplers).

A run can be driven step by step (:meth:`Simulator.start`,
:meth:`Simulator.step`, :meth:`Simulator.advance_to`, :meth:`Simulator.log`)
to close a loop with the caller's own code, or in one call
(:meth:`Simulator.run`, built on the same step).

An environment stops — with :class:`~mmnn.errors.SimulationDiverged`,
carrying the time, the last finite state and the log up to the last valid
step — when its state turns non-finite, its true task error exceeds its
``error_bound`` (checked every step), or its mini's side fails (e.g. a
singular task Jacobian). The others go on.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from .._validation import as_vector, below_nyquist, check_allocation, positive
from ..disturbances import Disturbance, NoDisturbance
from ..errors import (
    ConfigurationError,
    InvalidParameter,
    MmnnError,
    ShapeMismatch,
    SimulationDiverged,
)
from ..interfaces import (
    MacroController,
    MiniCommand,
    MiniSide,
    Plant,
    PlantSnapshot,
    Sensor,
)
from .recorder import Recorder, beyond, log_bytes_per_step, not_finite

Progress = Callable[[int, int], None]

#: Errors of a controller step that are mistakes in the set-up, not a
#: divergence of the run: they propagate as they are.
_NOT_DIVERGENCE = (ShapeMismatch, ConfigurationError, InvalidParameter)

#: What each piece must provide, for a clear error when it does not.
_REQUIRED = {
    "plant": ("reset", "step", "task_state", "keep", "nv", "n_macro", "task_dim"),
    "macro_controller": ("reset", "compute_torque"),
    "mini": ("reset", "tick", "reference", "singular", "measurement", "correction"),
    "sensor": ("reset", "measure", "exact", "describe", "readings"),
}


def _require(obj, role: str) -> None:
    missing = [name for name in _REQUIRED[role] if not hasattr(obj, name)]
    if obj is None or missing:
        what = "None" if obj is None else type(obj).__name__
        raise ConfigurationError(
            f"the simulator's {role} is {what}, which lacks "
            f"{', '.join(missing or _REQUIRED[role])}"
        )


class _Part:
    """One piece of the mini's side and the environments it steps."""

    def __init__(self, side, start: int, stop: int):
        self.side, self.start, self.stop = side, start, stop
        self.rows = slice(start, stop)
        self.observes = hasattr(side, "observe_plant")


class Simulator:
    """Fixed-step closed-loop simulator of a macro-mini arm, N environments at once.

    Args:
        plant: the true arm (its model, state and integrator), N environments.
        macro_controller: the macro's closed controller.
        mini: the mini's side (a :class:`mmnn.Controller` or a reference),
            or several, each stepping the next environments in order.
        dt: control and integration step [s].
        disturbance: external torque; one per environment or one for all;
            none by default.
        sensor: the sensor hardware (:class:`~mmnn.sensors.SensorSuite`).
        error_bound: true task error norm beyond which a run is declared
            diverged [m]; one per environment or one for all.
        actuation_delay: control steps between the mini's tick and the
            step its torque is applied over (0: the same step).
    """

    def __init__(
        self,
        plant: Plant,
        macro_controller: MacroController,
        mini: MiniSide | Sequence[MiniSide],
        dt: float,
        disturbance: Disturbance | Sequence[Disturbance] | None = None,
        sensor: Sensor | None = None,
        error_bound: float | Sequence[float] = 0.5,
        actuation_delay: int = 0,
    ):
        _require(plant, "plant")
        _require(macro_controller, "macro_controller")
        sides = list(mini) if isinstance(mini, list | tuple) else [mini]
        for side in sides:
            _require(side, "mini")
        if sensor is None:
            raise ConfigurationError("the simulator needs the sensor hardware")
        _require(sensor, "sensor")
        self.plant = plant
        #: what the privileged observers, the IMU and the log may ask of
        #: the true plant; None for a plant that offers none
        self.truth = getattr(plant, "truth", None)
        self.macro_controller = macro_controller
        self.dt = positive(dt, "dt")
        n = getattr(plant, "n_env", 1)
        self.parts, start = [], 0
        for side in sides:
            self.parts.append(_Part(side, start, start + side.n_env))
            start += side.n_env
        if start != n:
            raise ConfigurationError(
                f"the mini's side steps {start} environments, the plant {n}"
            )
        if self.truth is None:
            for part in self.parts:
                if part.observes:
                    raise ConfigurationError(
                        f"{type(part.side).__name__} is a privileged reference: it "
                        f"needs the true plant's truth, which "
                        f"{type(plant).__name__} does not offer"
                    )
        if disturbance is None:
            disturbance = NoDisturbance(plant.nv)
        disturbances = (
            list(disturbance)
            if isinstance(disturbance, list | tuple)
            else [disturbance] * n
        )
        if len(disturbances) != n:
            raise ConfigurationError(f"{len(disturbances)} disturbances for {n} runs")
        for d in disturbances:
            band = getattr(d, "bandwidth_hz", None)
            if band is not None:
                below_nyquist(band, self.dt, "disturbance frequency")
        self.disturbances = disturbances
        self.sensor = sensor
        bounds = np.broadcast_to(np.asarray(error_bound, dtype=float), (n,)).copy()
        for bound in bounds:
            positive(bound, "error_bound")
        self.error_bound = bounds
        if (
            isinstance(actuation_delay, bool)
            or not isinstance(actuation_delay, int | np.integer)
            or actuation_delay < 0
        ):
            raise InvalidParameter(
                "actuation_delay", actuation_delay, "must be an integer >= 0 [steps]"
            )
        self.actuation_delay = int(actuation_delay)
        self._recorder: Recorder | None = None

    # -- the parts ---------------------------------------------------------------

    @property
    def n_env(self) -> int:
        """Environments still running."""
        return self.plant.n_env if self._recorder is None else self._ids.size

    @property
    def mini(self) -> MiniSide:
        """The mini's side (with one piece)."""
        return self.parts[0].side

    @property
    def controller(self) -> MiniSide:
        """The mini's side (one piece): its :class:`mmnn.Controller` or reference."""
        return self.parts[0].side

    # -- a run, step by step ---------------------------------------------------

    def start(
        self,
        q0,
        v0,
        duration: float | None = None,
        meta=None,
        window: tuple[float, float] | None = None,
    ) -> None:
        """Start a run from (q0, v0): reset every piece and the log.

        Args:
            q0: initial joint positions, (nv,) or (N, nv) [rad].
            v0: initial joint velocities, (nv,) or (N, nv) [rad/s].
            duration: planned length [s]; the disturbance is sampled for it
                and the log sized for it (it grows if the run goes on).
            meta: metadata stored in the log (seed, scenario name, ...), one
                dict for all or one per environment.
            window: keep only the steps of ``[start, stop)`` [s] in the logs
                (a study's metrics window); needs ``duration``.
        """
        plant = self.plant
        n = plant.n_env
        plant.reset(q0, v0)
        for part in (self.sensor, self.macro_controller):
            part.reset()
        for part in self.parts:
            part.side.reset()
        for d in self.disturbances:
            d.reset()
        capacity = 1 if duration is None else self.steps_for(duration)
        self._check_memory(capacity)
        times = np.arange(capacity) * self.dt
        self._tau_dist = np.stack([d.sample(times) for d in self.disturbances], axis=1)
        self._tau = np.zeros((n, plant.nv))  # controller torques, macro then mini
        # the mini's commands on their way to the drives: slot k % d holds the
        # command of step k - d until step k takes it
        self._in_flight = np.zeros((self.actuation_delay, n, plant.nv - plant.n_macro))
        self._ids = np.arange(n)
        self._bound2 = self.error_bound**2
        self._distance = np.empty(n)
        self._blown = np.zeros(n, dtype=bool)
        self._x_r = np.zeros((n, plant.task_dim))
        self._no_passive = np.zeros((n, 0))
        self._k = 0
        self._wall = 0.0
        self._outcomes: dict[int, SimulationDiverged] = {}
        self._readings()
        metas = list(meta) if isinstance(meta, list | tuple) else [meta] * n
        rows = None
        if window is not None:
            if duration is None:
                raise ConfigurationError("a window of the log needs the duration")
            rows = (
                round(window[0] / self.dt - 1e-9),
                min(round(window[1] / self.dt - 1e-9), capacity),
            )
        self._recorder = Recorder(
            plant,
            self.truth,
            capacity,
            self.dt,
            self._weight_shapes(),
            metas,
            self.sensor.exact,
            rows,
        )

    def _weight_shapes(self) -> list:
        """Per environment, the shape of what its mini's side learns, or None."""
        shapes = []
        for part in self.parts:
            for start, stop, weights in part.side.weight_groups():
                shape = None if weights is None else weights.shape[1:]
                shapes.extend([shape] * (stop - start))
        return shapes

    def _readings(self) -> None:
        """The readings the sensors deliver into, and each part's rows of them."""
        self.readings = self.sensor.readings()
        for part in self.parts:
            part.readings = (
                self.readings
                if len(self.parts) == 1
                else self.readings.rows(part.start, part.stop)
            )

    def steps_for(self, duration: float) -> int:
        """Number of control steps in ``duration`` seconds.

        Raises:
            InvalidParameter: shorter than one step.
        """
        n_steps = round(positive(duration, "duration") / self.dt)
        if n_steps < 1:
            raise InvalidParameter(
                "duration", duration, f"shorter than one step ({self.dt} s)"
            )
        return n_steps

    def _check_memory(self, n_steps: int) -> None:
        """Refuse, before allocating, a run whose logs would not fit in memory.

        Raises:
            InvalidParameter: the logs and the disturbance tables of
                ``n_steps`` steps need more than the memory available now.
        """
        per_step = sum(
            log_bytes_per_step(self.plant, shape, self.sensor.exact, self.truth)
            for shape in self._weight_shapes()
        )
        per_step += 8.0 * (self.plant.nv + 1) * self.n_env  # disturbance tables
        check_allocation(
            per_step * n_steps,
            "duration",
            n_steps * self.dt,
            f"{n_steps} steps of dt = {self.dt} s "
            f"({per_step:.0f} bytes a step of logs)",
        )

    @property
    def t(self) -> float:
        """Time of the current state [s]."""
        return self._k * self.dt

    def step(self, disturbance=None) -> MiniCommand:
        """One control step of every environment.

        Args:
            disturbance: torque on the joints over this step, (nv,) or
                (N, nv) [N m]; by default the simulator's disturbance at this
                time.

        Returns:
            The mini's side's command of this step (the first piece's).

        Raises:
            SimulationDiverged: a run of a single environment diverged (see
                the module docstring); with several, the others go on and
                the diverged ones are in :meth:`outcomes`.
        """
        if self._recorder is None:
            raise ConfigurationError("call Simulator.start(q0, v0) before stepping")
        if not self.n_env:
            raise ConfigurationError("every run of this simulator has ended")
        stopped = self._step(disturbance)
        if stopped and self._recorder.n_env == 1:
            raise self._outcomes[0]
        if not self.parts:
            return None
        side = self.parts[0].side
        rows = self.parts[0].rows
        torque = (
            self._in_flight[(self._k - 1) % self.actuation_delay, rows]
            if self.actuation_delay
            else self._tau[rows, self.plant.n_macro :]
        )
        return MiniCommand(
            torque,
            side.correction,
            side.filtered_error,
            side.condition,
        )

    def _step(self, disturbance) -> bool:
        """One step of every environment; whether some run ended."""
        plant, k = self.plant, self._k
        t = k * self.dt
        nm = plant.n_macro
        if disturbance is not None:
            tau_dist = np.asarray(disturbance, dtype=float)
            if tau_dist.shape != (self.n_env, plant.nv):
                tau_dist = np.tile(
                    as_vector(tau_dist, plant.nv, "disturbance"), (self.n_env, 1)
                )
            elif not np.all(np.isfinite(tau_dist)):
                as_vector(tau_dist[0], plant.nv, "disturbance")
        elif k < self._tau_dist.shape[0]:
            tau_dist = self._tau_dist[k]
        else:
            tau_dist = self._sample_more(k)
        x, xd = plant.task_state()
        parts = self.parts
        if len(parts) == 1:
            x_r = parts[0].side.reference.evaluate(t)[0]
        else:
            x_r = self._x_r
            for part in parts:
                x_r[part.rows] = part.side.reference.evaluate(t)[0]
        # runs that end at this step, and why (the first reason found, and the
        # error it came from)
        failed: dict[int, tuple[str, Exception | None]] = {}
        if beyond(x_r, x, self._bound2, self._distance):
            for e in np.flatnonzero(~(self._distance <= self._bound2)):
                failed[int(e)] = (
                    f"true task error {math.sqrt(self._distance[e]):.4g} m exceeds "
                    f"the bound {self.error_bound[e]:g} m",
                    None,
                )
        q, v = plant.q, plant.v
        self.sensor.measure(k, q, v, x, xd, self.readings, self.truth)
        tau = self._tau
        try:
            tau[:, :nm] = self.macro_controller.compute_torque(t, q[:, :nm], v[:, :nm])
        except _NOT_DIVERGENCE:
            raise
        except MmnnError as err:
            for e in range(self.n_env):
                failed.setdefault(e, (str(err), err))
        for part in parts:
            side = part.side
            try:
                if part.observes:
                    rows = part.rows
                    tau[rows, nm:] = 0.0
                    snapshot = PlantSnapshot(
                        t,
                        q[rows],
                        v[rows],
                        x[rows],
                        xd[rows],
                        tau[rows] + tau_dist[rows],
                        rows,
                    )
                    side.observe_plant(self.truth, snapshot)
                tau[part.rows, nm:] = side.tick(t, part.readings, strict=False)
            except _NOT_DIVERGENCE:
                raise  # a wiring or input mistake, not the arm's behaviour
            except MmnnError as err:
                for e in range(part.start, part.stop):
                    failed.setdefault(e, (str(err), err))
                continue
            if side.n_singular:
                for local in np.flatnonzero(side.singular()):
                    error = side.singular_error(int(local))
                    failed.setdefault(part.start + int(local), (str(error), error))
        if self.actuation_delay:  # this step's commands in flight, older ones applied
            slot = self._in_flight[k % self.actuation_delay]
            commanded = tau[:, nm:].copy()
            tau[:, nm:] = slot
            slot[:] = commanded
        ended = None
        if failed:
            ended = np.array(sorted(failed), dtype=np.int64)
            self._end(ended, [failed[e] for e in ended], q, v, t, t, k)
            tau[ended] = 0.0  # integrated once more, then dropped
        truth = self.truth
        passive = self._no_passive if truth is None else truth.passive_state
        a = plant.step(tau, tau_dist, self.dt)
        self._record(k, q, v, a, x, xd, x_r, tau, tau_dist, passive, ended)
        self._k = k + 1
        # A non-finite q propagates into v within one step, so v alone is
        # checked every step.
        if not_finite(plant.v, self._blown):
            blown = self._blown.copy()
            if ended is not None:
                blown[ended] = False
            rows = np.flatnonzero(blown)
            if rows.size:
                self._end(
                    rows,
                    [(blow_up(plant.v[e]), None) for e in rows],
                    q,
                    v,
                    self._k * self.dt,
                    t,
                    self._k,
                )
                ended = rows if ended is None else np.union1d(ended, rows)
        if ended is not None:
            self._keep(np.setdiff1d(np.arange(self.n_env), ended))
            return True
        return False

    def _record(self, k, q, v, a, x, xd, x_r, tau, tau_dist, passive, ended) -> None:
        """Log step ``k`` of every environment that goes on."""
        recorder, truth = self._recorder, self.truth
        if truth is None:  # the command, as ideal drives apply it
            tau_applied, passive_accel = tau, self._no_passive
        else:
            tau_applied, passive_accel = truth.tau_applied, truth.passive_accel
        if ended is None and len(self.parts) == 1:
            recorder.record(
                k,
                self._ids,
                q,
                v,
                a,
                x,
                xd,
                x_r,
                tau,
                tau_dist,
                passive,
                tau_applied,
                passive_accel,
                self.parts[0].side,
            )
            return
        for part in self.parts:
            rows, local = part.rows, None
            if ended is not None:
                inside = ended[(ended >= part.start) & (ended < part.stop)] - part.start
                if inside.size == part.stop - part.start:
                    continue
                if inside.size:  # the part's runs that go on
                    local = np.setdiff1d(np.arange(part.stop - part.start), inside)
                    rows = local + part.start
            recorder.record(
                k,
                self._ids[rows],
                q[rows],
                v[rows],
                a[rows],
                x[rows],
                xd[rows],
                x_r[rows],
                tau[rows],
                tau_dist[rows],
                passive[rows],
                tau_applied[rows],
                passive_accel[rows],
                part.side,
                local,
            )

    def advance_to(self, t: float, progress: Progress | None = None) -> None:
        """Step until the current time reaches ``t`` [s] (rounded to a step).

        Args:
            t: target time [s].
            progress: called as ``progress(step, n_steps)`` about every 1 %.
        """
        target = round(t / self.dt)
        first = self._k
        total = max(target - first, 1)
        every = max(total // 100, 1)
        step = self.step
        wall = time.perf_counter()
        # Overflow on the way to divergence is caught as a non-finite state
        # and reported as SimulationDiverged, not as numpy warnings.
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                while self._k < target and self.n_env:
                    step()
                    done = self._k - first
                    if progress is not None and done % every == 0:
                        progress(done, total)
        finally:
            self._wall += time.perf_counter() - wall

    def log(self, e: int = 0):
        """The log of environment ``e`` (of those still running) since :meth:`start`."""
        recorder = self._running()
        ident = int(self._ids[e])
        log = recorder.build(ident, self._k)
        log.q_final, log.v_final = self.plant.q[e].copy(), self.plant.v[e].copy()
        log.meta["wall_time_s"] = self._wall / max(recorder.n_env, 1)
        log.meta.update(self._side_record(e))
        return log

    def _side_record(self, e: int) -> dict:
        """What the mini's side records of environment ``e`` (its ``report``)."""
        for part in self.parts:
            if part.start <= e < part.stop:
                report = getattr(part.side, "report", None)
                return {} if report is None else report(e - part.start)
        return {}

    def outcomes(self) -> list:
        """Every environment's result: its log, or the divergence that stopped it.

        In the order of the environments at :meth:`start`.
        """
        out: list = [None] * self._running().n_env
        for position, ident in enumerate(self._ids):
            out[int(ident)] = self.log(position)
        for ident, error in self._outcomes.items():
            out[ident] = error
        return out

    # -- a run in one call -----------------------------------------------------

    def run(
        self,
        q0,
        v0,
        duration: float,
        progress: Progress | None = None,
        meta: dict | None = None,
        window: tuple[float, float] | None = None,
    ):
        """Simulate from (q0, v0) for ``duration`` seconds.

        Args:
            q0: initial joint positions, (nv,) or (N, nv) [rad].
            v0: initial joint velocities, (nv,) or (N, nv) [rad/s].
            duration: simulated time [s].
            progress: called as ``progress(step, n_steps)`` about every 1 %.
            meta: metadata stored in the log (seed, scenario name, ...).
            window: keep only these steps in the logs (see :meth:`start`).

        Returns:
            With one environment, its :class:`~mmnn.simulation.SimulationLog`;
            with several, :meth:`outcomes`.

        Raises:
            SimulationDiverged: the run of a single environment diverged;
                ``err.log`` holds the rows computed so far.
        """
        n_steps = self.steps_for(duration)
        self.start(q0, v0, duration, meta, window)
        single = self.n_env == 1
        self.advance_to(n_steps * self.dt, progress)
        if single:
            return self.log()
        return self.outcomes()

    # -- helpers ---------------------------------------------------------------

    def _running(self) -> Recorder:
        """The recorder of the current run."""
        if self._recorder is None:
            raise ConfigurationError("call Simulator.start(q0, v0) before stepping")
        return self._recorder

    def _sample_more(self, k: int) -> np.ndarray:
        """Past the sampled length: sample the disturbances up to step ``k``.

        The table at least doubles, so that a long step-by-step run samples
        it a logarithmic number of times.
        """
        have = self._tau_dist.shape[0]
        times = np.arange(have, max(k + 1, 2 * have)) * self.dt
        active = [self.disturbances[int(i)] for i in self._ids]
        more = np.stack([d.sample(times) for d in active], axis=1)
        self._tau_dist = np.concatenate((self._tau_dist, more), axis=0)
        return self._tau_dist[k]

    def _end(self, rows, reasons, q, v, t: float, state_t: float, steps: int) -> None:
        """Record the runs at positions ``rows`` as diverged at ``t`` [s].

        ``reasons`` are ``(reason, the error it came from or None)``; their
        state (q, v) is that at ``state_t`` (the last finite one), their
        partial log the first ``steps`` steps.
        """
        recorder = self._recorder
        for e, (reason, cause) in zip(rows, reasons, strict=True):
            ident = int(self._ids[e])
            reason += condition_note(recorder.worst_condition(ident))
            partial = recorder.build(ident, steps)
            partial.meta.update(self._side_record(int(e)))
            partial.q_final, partial.v_final = np.array(q[e]), np.array(v[e])
            partial.meta["diverged"] = {"t": t, "reason": reason, "state_t": state_t}
            partial.meta["wall_time_s"] = self._wall / max(recorder.n_env, 1)
            error = SimulationDiverged(
                t, q[e], v[e], reason, log=partial, state_t=state_t
            )
            error.__cause__ = cause
            self._outcomes[ident] = error

    def _keep(self, keep: np.ndarray) -> None:
        """Go on with the environments at positions ``keep`` only."""
        if keep.size == self.n_env:
            return
        if keep.size == 0:  # all ended: the pieces stay as they were
            self._ids = self._ids[keep]
            return
        self.plant.keep(keep)
        self.sensor.keep(keep)
        self.macro_controller.keep(keep)
        parts, start = [], 0
        for part in self.parts:
            local = keep[(keep >= part.start) & (keep < part.stop)] - part.start
            if local.size == 0:
                continue
            part.side.keep(local)
            parts.append(_Part(part.side, start, start + local.size))
            start += local.size
        self.parts = parts
        self._ids = self._ids[keep]
        self._tau_dist = self._tau_dist[:, keep]
        self.error_bound = self.error_bound[keep]
        self._bound2 = self._bound2[keep]
        self._distance = self._distance[keep]
        self._blown = self._blown[keep]
        self._tau = self._tau[keep]
        self._in_flight = self._in_flight[:, keep]
        self._x_r = self._x_r[keep]
        self._no_passive = self._no_passive[keep]
        self._readings()


def condition_note(worst: tuple[float, float] | None) -> str:
    """What a divergence reason adds about the mini's Jacobian: ``""`` or a clause.

    Args:
        worst: the largest condition number of the run so far and when [s],
            or None before the first step.
    """
    if worst is not None and worst[0] > 1e3:
        return (
            f"; the mini's task Jacobian reached condition number "
            f"{worst[0]:.3g} at t = {worst[1]:.4f} s"
        )
    return ""


def blow_up(v: np.ndarray) -> str:
    """The reason for a run whose velocities are no longer finite or bounded."""
    if np.all(np.isfinite(v)):
        return f"joint velocities blew up (max |v| = {np.max(np.abs(v)):.3g} rad/s)"
    return "the state became non-finite"
