"""Closed-loop simulation: sensors -> controllers -> plant, at a fixed step.

Each control step (period ``dt``):

1. the sensor reports a :class:`~mmnn.sensors.Measurement` of the true state;
2. the macro's closed controller computes its torque from the macro's own
   joints; every privileged reference among the observers is handed the
   true plant; the mini's controller computes its torque from the
   measurement;
3. the disturbance is sampled at the start of the step (or supplied by the
   caller of :meth:`Simulator.step`);
4. the plant is integrated over the step with every torque held.

A run can be driven step by step (:meth:`Simulator.start`,
:meth:`Simulator.step`, :meth:`Simulator.advance_to`, :meth:`Simulator.log`)
to close a loop with the caller's own code, or in one call
(:meth:`Simulator.run`, built on the same step).

The run stops with :class:`~mmnn.errors.SimulationDiverged` — carrying the
time, the last finite state and the log up to the last valid step — when
the state turns non-finite, the true task error exceeds ``error_bound``
(checked every step), or a controller fails (e.g. a singular mini Jacobian).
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
    MiniController,
    Plant,
    PlantObserver,
    PlantSnapshot,
    Sensor,
)
from ..sensors import IdealSensor
from .recorder import Recorder, log_bytes_per_step, squared_distance

Progress = Callable[[int, int], None]

#: Errors of a controller step that are mistakes in the set-up, not a
#: divergence of the run: they propagate as they are.
_NOT_DIVERGENCE = (ShapeMismatch, ConfigurationError, InvalidParameter)

#: What each piece must provide, for a clear error when it does not.
_REQUIRED = {
    "plant": (
        "reset",
        "step",
        "task_state",
        "nv",
        "n_macro",
        "task_dim",
        "tau_applied",
        "deflection",
        "passive_state",
        "passive_accel",
    ),
    "macro_controller": ("reset", "compute_torque"),
    "mini_controller": ("reset", "compute_torque", "reference", "decoupler"),
    "sensor": ("reset", "measure", "exact", "describe"),
    "observer": ("observe_plant",),
}


def _require(obj, role: str) -> None:
    missing = [name for name in _REQUIRED[role] if not hasattr(obj, name)]
    if obj is None or missing:
        what = "None" if obj is None else type(obj).__name__
        raise ConfigurationError(
            f"the simulator's {role} is {what}, which lacks "
            f"{', '.join(missing or _REQUIRED[role])}"
        )


class Simulator:
    """Fixed-step closed-loop simulator of a macro-mini arm.

    Args:
        plant: the true arm (its model, state and integrator).
        macro_controller: the macro's closed controller.
        mini_controller: the mini's controller.
        dt: control and integration step [s].
        disturbance: external torque; none by default.
        sensor: what the mini reads; ideal by default.
        observers: privileged references handed the true plant before every
            mini step (the oracle, the floor); none by default.
        error_bound: true task error norm beyond which the run is declared
            diverged [m].
    """

    def __init__(
        self,
        plant: Plant,
        macro_controller: MacroController,
        mini_controller: MiniController,
        dt: float,
        disturbance: Disturbance | None = None,
        sensor: Sensor | None = None,
        observers: Sequence[PlantObserver] = (),
        error_bound: float = 0.5,
    ):
        _require(plant, "plant")
        _require(macro_controller, "macro_controller")
        _require(mini_controller, "mini_controller")
        self.plant = plant
        self.macro_controller = macro_controller
        self.mini_controller = mini_controller
        self.dt = positive(dt, "dt")
        self.disturbance = disturbance or NoDisturbance(plant.nv)
        band = getattr(self.disturbance, "bandwidth_hz", None)
        if band is not None:
            below_nyquist(band, self.dt, "disturbance frequency")
        self.sensor = sensor or IdealSensor(plant.n_macro)
        _require(self.sensor, "sensor")
        for observer in observers:
            _require(observer, "observer")
        self.observers = tuple(observers)
        self.error_bound = positive(error_bound, "error_bound")
        self._bound2 = self.error_bound**2
        self._recorder: Recorder | None = None

    # -- a run, step by step ---------------------------------------------------

    def start(self, q0, v0, duration: float | None = None, meta=None) -> None:
        """Start a run from (q0, v0): reset every piece and the log.

        Args:
            q0: initial joint positions, (nv,) [rad].
            v0: initial joint velocities, (nv,) [rad/s].
            duration: planned length [s]; the disturbance is sampled for it
                and the log sized for it (it grows if the run goes on).
            meta: metadata stored in the log (seed, scenario name, ...).
        """
        plant = self.plant
        plant.reset(as_vector(q0, plant.nv, "q0"), as_vector(v0, plant.nv, "v0"))
        for part in (self.sensor, self.macro_controller, self.mini_controller):
            part.reset()
        self.disturbance.reset()
        capacity = 1 if duration is None else self.steps_for(duration)
        self._check_memory(capacity)
        self._tau_dist = self.disturbance.sample(np.arange(capacity) * self.dt)
        self._tau = np.zeros(plant.nv)  # controller torques, macro then mini
        self._flexible = len(plant.deflection) > 0
        self._no_passive = np.zeros(0)
        self._zero_v = np.zeros(plant.nv)
        self._k = 0
        self._wall = 0.0
        self._recorder = Recorder(
            plant,
            capacity,
            self.dt,
            self.mini_controller.decoupler.weights,
            meta,
            self.sensor.exact,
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
        """Refuse, before allocating, a run whose log would not fit in memory.

        Raises:
            InvalidParameter: the log and the disturbance table of
                ``n_steps`` steps need more than the memory available now.
        """
        per_step = log_bytes_per_step(
            self.plant, self.mini_controller.decoupler.weights, self.sensor.exact
        )
        per_step += 8.0 * (self.plant.nv + 1)  # disturbance table, its times
        check_allocation(
            per_step * n_steps,
            "duration",
            n_steps * self.dt,
            f"{n_steps} steps of dt = {self.dt} s ({per_step:.0f} bytes a step of log)",
        )

    @property
    def t(self) -> float:
        """Time of the current state [s]."""
        return self._k * self.dt

    def step(self, disturbance=None) -> MiniCommand:
        """One control step.

        Args:
            disturbance: torque on the joints over this step, (nv,) [N m];
                by default the simulator's disturbance at this time.

        Returns:
            The mini controller's command of this step.

        Raises:
            SimulationDiverged: see the module docstring.
        """
        if self._recorder is None:
            raise ConfigurationError("call Simulator.start(q0, v0) before stepping")
        plant, k = self.plant, self._k
        t = k * self.dt
        nm = plant.n_macro
        if disturbance is not None:
            tau_dist = as_vector(disturbance, plant.nv, "disturbance")
        elif k < self._tau_dist.shape[0]:
            tau_dist = self._tau_dist[k]
        else:
            tau_dist = self._sample_more(k)
        x, xd = plant.task_state()
        mini = self.mini_controller
        x_r = mini.reference.evaluate(t)[0]
        if not squared_distance(x_r, x) <= self._bound2:
            raise self._diverged(
                f"true task error {math.sqrt(squared_distance(x_r, x)):.4g} m "
                f"exceeds the bound {self.error_bound} m"
            )
        q, v = plant.q, plant.v
        meas = self.sensor.measure(t, q, v, x, xd)
        tau = self._tau
        try:
            tau[:nm] = self.macro_controller.compute_torque(t, q[:nm], v[:nm])
            if self.observers:
                tau[nm:] = 0.0
                snapshot = PlantSnapshot(t, q, v, x, xd, tau + tau_dist)
                for observer in self.observers:
                    observer.observe_plant(plant, snapshot)
            command = mini.compute_torque(meas)
            tau[nm:] = command.torque
        except _NOT_DIVERGENCE:
            raise  # a wiring or input mistake, not the arm's behaviour
        except MmnnError as err:
            raise self._diverged(str(err)) from err
        hidden = plant.passive_state if self._flexible else self._no_passive
        a = plant.step(tau, tau_dist, self.dt)
        self._recorder.record(
            k, q, v, a, x, xd, x_r, meas, tau, tau_dist, command, hidden
        )
        self._k = k + 1
        v_next = plant.v
        # A non-finite q propagates into v within one step, so v alone is
        # checked every step.
        if not math.isfinite(squared_distance(v_next, self._zero_v)):
            raise self._diverged(blow_up(v_next), last=(q, v))
        return command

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
                while self._k < target:
                    step()
                    done = self._k - first
                    if progress is not None and done % every == 0:
                        progress(done, total)
        finally:
            self._wall += time.perf_counter() - wall

    def log(self):
        """The log of every step taken since :meth:`start`."""
        recorder = self._running()
        log = recorder.build(self._k)
        log.q_final, log.v_final = self.plant.q.copy(), self.plant.v.copy()
        log.meta["wall_time_s"] = self._wall
        return log

    # -- a run in one call -----------------------------------------------------

    def run(
        self,
        q0,
        v0,
        duration: float,
        progress: Progress | None = None,
        meta: dict | None = None,
    ):
        """Simulate from (q0, v0) for ``duration`` seconds.

        Args:
            q0: initial joint positions, (nv,) [rad].
            v0: initial joint velocities, (nv,) [rad/s].
            duration: simulated time [s].
            progress: called as ``progress(step, n_steps)`` about every 1 %.
            meta: metadata stored in the log (seed, scenario name, ...).

        Returns:
            The complete :class:`~mmnn.simulation.SimulationLog`.

        Raises:
            SimulationDiverged: see the module docstring; ``err.log`` holds
                the rows computed so far.
        """
        n_steps = self.steps_for(duration)
        self.start(q0, v0, duration, meta)
        self.advance_to(n_steps * self.dt, progress)
        return self.log()

    # -- helpers ---------------------------------------------------------------

    def _running(self) -> Recorder:
        """The recorder of the current run."""
        if self._recorder is None:
            raise ConfigurationError("call Simulator.start(q0, v0) before stepping")
        return self._recorder

    def _sample_more(self, k: int) -> np.ndarray:
        """Past the sampled length: sample the disturbance up to step ``k``.

        The table at least doubles, so that a long step-by-step run samples
        it a logarithmic number of times.
        """
        have = self._tau_dist.shape[0]
        times = np.arange(have, max(k + 1, 2 * have)) * self.dt
        self._tau_dist = np.vstack((self._tau_dist, self.disturbance.sample(times)))
        return self._tau_dist[k]

    def _diverged(self, reason: str, last=None) -> SimulationDiverged:
        """The error for a run stopped now; the partial log goes with it.

        ``last`` is the last finite state (q, v), one step back, when the
        current one is not finite.
        """
        plant = self.plant
        t = self._k * self.dt
        if last is None:
            q, v, state_t = plant.q, plant.v, t
        else:
            (q, v), state_t = last, t - self.dt
        reason += condition_note(self._recorder.worst_condition(self._k))
        partial = self._recorder.build(self._k)
        partial.q_final, partial.v_final = np.array(q), np.array(v)
        partial.meta["diverged"] = {"t": t, "reason": reason, "state_t": state_t}
        partial.meta["wall_time_s"] = self._wall
        return SimulationDiverged(t, q, v, reason, log=partial, state_t=state_t)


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
