"""Closed-loop simulation: sensors -> controllers -> plant, at a fixed step.

Each control step (period ``dt``):

1. the sensor reports a :class:`~mmnn.sensors.Measurement` of the true state;
2. the macro's closed controller computes its torque from the macro's
   readings; the mini's controller computes its torque from the full
   measurement;
3. the disturbance is sampled at the start of the step;
4. the plant (Pinocchio ABA) is integrated over the step with all torques
   held (zero-order hold).

The run stops with :class:`~mmnn.errors.SimulationDiverged` — carrying the
time, the state and the log up to the last valid step — when the state turns
non-finite, the true task error exceeds ``error_bound``, or a controller
fails (e.g. a singular mini Jacobian).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from .._jit import kernel
from .._validation import as_vector, positive
from ..controllers.mini import MiniTaskSpaceController
from ..disturbances import Disturbance, NoDisturbance
from ..errors import InvalidParameter, MmnnError, ShapeMismatch, SimulationDiverged
from ..model import MacroMiniModel
from ..sensors import IdealSensor
from .integrators import RK4Integrator
from .log import COLUMNS, SimulationLog

Progress = Callable[[int, int], None]


class Simulator:
    """Fixed-step closed-loop simulator of a macro-mini arm.

    Args:
        model: the full model (the plant).
        macro_controller: the macro's closed controller
            (``compute_torque(t, q_macro, v_macro)``).
        mini_controller: the mini's controller.
        dt: control and integration step [s].
        disturbance: external torque; none by default.
        sensor: sensor model; ideal by default.
        integrator: plant integrator; RK4 by default.
        error_bound: true task error norm beyond which the run is declared
            diverged [m].
        check_every: check the error bound every this many steps (a
            non-finite state is caught at every step).
    """

    def __init__(
        self,
        model: MacroMiniModel,
        macro_controller,
        mini_controller: MiniTaskSpaceController,
        dt: float,
        disturbance: Disturbance | None = None,
        sensor=None,
        integrator=None,
        error_bound: float = 0.5,
        check_every: int = 10,
    ):
        self.model = model
        self.macro_controller = macro_controller
        self.mini_controller = mini_controller
        self.dt = positive(dt, "dt")
        self.disturbance = disturbance or NoDisturbance(model.nv)
        self.sensor = sensor or IdealSensor(model.n_macro)
        self.integrator = integrator or RK4Integrator()
        self.error_bound = positive(error_bound, "error_bound")
        self.check_every = max(int(check_every), 1)

    def run(
        self,
        q0,
        v0,
        duration: float,
        progress: Progress | None = None,
        meta: dict | None = None,
    ) -> SimulationLog:
        """Simulate from (q0, v0) for ``duration`` seconds.

        Args:
            q0: initial joint positions, (nv,) [rad].
            v0: initial joint velocities, (nv,) [rad/s].
            duration: simulated time [s].
            progress: called as ``progress(step, n_steps)`` about every 1 %.
            meta: metadata stored in the log (seed, scenario name, ...).

        Returns:
            The complete :class:`SimulationLog`.

        Raises:
            SimulationDiverged: see the module docstring; ``err.log`` holds
                the rows computed so far.
        """
        model = self.model
        q = as_vector(q0, model.nq, "q0").copy()
        v = as_vector(v0, model.nv, "v0").copy()
        n_steps = round(positive(duration, "duration") / self.dt)
        if n_steps < 1:
            raise InvalidParameter(
                "duration", duration, f"shorter than one step ({self.dt} s)"
            )
        for part in (self.sensor, self.macro_controller, self.mini_controller):
            part.reset()
        self.disturbance.reset()

        mini = self.mini_controller
        weights = getattr(mini.decoupler, "weights", None)
        recorder = _Recorder(
            model, n_steps, self.dt, weights, meta, getattr(self.sensor, "exact", False)
        )
        tau_dist = self.disturbance.sample(np.arange(n_steps) * self.dt)  # held
        dt = self.dt
        accel = model.forward_dynamics_function()
        task_state = model.task_state_unchecked
        measure = self.sensor.measure
        macro_torque = self.macro_controller.compute_torque
        mini_torque = mini.compute_torque
        step = self.integrator.step
        reference = mini.reference.evaluate
        bound2 = self.error_bound**2
        check_every = self.check_every
        nm = model.n_macro
        tau = np.zeros(model.nv)  # controller torques, macro then mini
        privileged = getattr(mini, "privileged", False)
        record = recorder.record
        every = max(n_steps // 100, 1)
        wall_start = time.perf_counter()

        # Overflow on the way to divergence is caught below as a non-finite
        # state and reported as SimulationDiverged, not as numpy warnings.
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(n_steps):
                t = k * dt
                x, xd = task_state(q, v)
                x_r = reference(t)[0]
                if k % check_every == 0:
                    e = x_r - x
                    if not float(e @ e) <= bound2:
                        raise recorder.diverged(
                            k,
                            t,
                            q,
                            v,
                            f"true task error {math.sqrt(float(e @ e)):.4g} m exceeds "
                            f"the bound {self.error_bound} m",
                            tau_dist,
                        )
                meas = measure(t, q, v, x, xd)
                try:
                    tau[:nm] = macro_torque(t, meas.q_macro, meas.v_macro)
                    if privileged:  # the sensor-limited floor's exact knowledge
                        tau[nm:] = 0.0
                        mini.observe_plant(q, v, tau + tau_dist[k])
                    tau[nm:] = mini_torque(meas)
                except MmnnError as err:
                    raise recorder.diverged(k, t, q, v, str(err), tau_dist) from err
                q_next, v_next, a = step(accel, q, v, tau + tau_dist[k], dt)
                record(k, q, v, a, x, xd, x_r, meas, tau, mini)
                # A non-finite q propagates into v within one step, so v alone
                # is checked every step.
                if not math.isfinite(float(v_next @ v_next)):
                    raise recorder.diverged(
                        k + 1, t + dt, q_next, v_next, _blow_up(v_next), tau_dist
                    )
                q, v = q_next, v_next
                if progress is not None and (k + 1) % every == 0:
                    progress(k + 1, n_steps)

        log = recorder.build(n_steps, tau_dist)
        log.q_final, log.v_final = q, v
        log.meta["wall_time_s"] = time.perf_counter() - wall_start
        return log


def _blow_up(v: np.ndarray) -> str:
    if np.all(np.isfinite(v)):
        return f"joint velocities blew up (max |v| = {np.max(np.abs(v)):.3g} rad/s)"
    return "state became non-finite"


#: Per-step columns written together, in this order, by one concatenation.
_PACKED = ("q", "v", "a", "x", "xd", "x_ref", "tau", "correction", "filtered_error")
_PACKED_MEAS = ("q_meas", "v_meas", "x_meas", "xd_meas")


class _Recorder:
    """Writes each step into preallocated tables; builds the log at the end.

    The step's vectors are written as one row by one compiled call instead
    of one numpy call per column. (Copying into preallocated memory is also
    cheaper, in the loop, than keeping every step's small arrays alive.)
    """

    def __init__(
        self,
        model: MacroMiniModel,
        n_steps: int,
        dt: float,
        weights,
        meta,
        exact_sensor: bool,
    ):
        self.model = model
        self.exact_sensor = exact_sensor
        self.dt = dt
        self.weights = weights
        self.meta = dict(meta or {})
        sizes = {"": 1, "nv": model.nv, "m": model.task_dim}
        self._slices: dict[str, slice] = {}
        self._tables: dict[str, np.ndarray] = {}
        for group, names in (("state", _PACKED), ("meas", _PACKED_MEAS)):
            start = 0
            for name in names:
                width = sizes[COLUMNS[name][0]]
                self._slices[name] = slice(start, start + width)
                start += width
            self._tables[group] = np.full((n_steps, start), np.nan)
        self._state = self._tables["state"]
        self._meas = self._tables["meas"]
        self._condition: list[float] = []
        # small networks: every step; large ones: every 10th step
        self.stride = 1 if weights is None or weights.size <= 256 else 10
        if weights is not None:
            n_samples = (n_steps + self.stride - 1) // self.stride
            self.weight_rows = np.full((n_samples, *weights.shape), np.nan)

    def record(self, k, q, v, a, x, xd, x_r, meas, tau, mini) -> None:
        """Store step ``k`` (an exact sensor's readings are not copied)."""
        corr, filtered = mini.correction, mini.filtered_error
        if not _write_row(self._state[k], q, v, a, x, xd, x_r, tau, corr, filtered):
            raise ShapeMismatch(
                "mini controller correction and filtered error",
                (self.model.task_dim, self.model.task_dim),
                (corr.size, filtered.size),
            )
        self._condition.append(mini.condition_number)
        if not self.exact_sensor:
            self._meas[k] = np.concatenate((meas.q, meas.v, meas.x, meas.xd))
        if self.weights is not None and k % self.stride == 0:
            self.weight_rows[k // self.stride] = self.weights

    def build(self, steps: int, tau_dist: np.ndarray) -> SimulationLog:
        """The log of the first ``steps`` rows."""
        model, m = self.model, self.model.task_dim
        arrays = {
            name: self._state[:steps, self._slices[name]].copy() for name in _PACKED
        }
        for name in _PACKED_MEAS:
            arrays[name] = self._meas[:steps, self._slices[name]].copy()
        arrays["condition"] = np.array(self._condition[:steps], dtype=float)
        arrays["t"] = np.arange(steps) * self.dt
        arrays["tau_dist"] = tau_dist[:steps].copy()
        if self.exact_sensor:  # the readings are the true state
            for meas, true in (
                ("q_meas", "q"),
                ("v_meas", "v"),
                ("x_meas", "x"),
                ("xd_meas", "xd"),
            ):
                arrays[meas] = arrays[true].copy()
        log = SimulationLog(
            self.dt,
            model.joint_names,
            model.n_macro,
            ("x", "y", "z")[:m],
            arrays,
            steps,
        )
        log.meta = dict(self.meta)
        if self.weights is None:
            arrays["weights_norm"] = np.zeros((steps, m))
            return log
        n_samples = (steps + self.stride - 1) // self.stride
        log.weights = self.weight_rows[:n_samples].copy()
        log.weights_t = np.arange(n_samples) * self.stride * self.dt
        norms = np.sqrt(np.einsum("kij,kij->kj", log.weights, log.weights))
        # each row holds the norm of the latest sample (every step for small nets)
        arrays["weights_norm"] = norms[np.arange(steps) // self.stride]
        return log

    def diverged(
        self,
        k: int,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        reason: str,
        tau_dist: np.ndarray,
    ) -> SimulationDiverged:
        partial = self.build(k, tau_dist)
        partial.q_final, partial.v_final = np.array(q), np.array(v)
        partial.meta["diverged"] = {"t": t, "reason": reason}
        return SimulationDiverged(t, q, v, reason, log=partial)


@kernel
def _put(row, start, values):  # pragma: no cover - compiled
    for i in range(values.size):
        row[start + i] = values[i]
    return start + values.size


@kernel
def _write_row(row, q, v, a, x, xd, x_r, tau, correction, filtered):  # pragma: no cover
    """Copy one step's vectors into ``row``, in the order of ``_PACKED``.

    Returns False, writing nothing, if their sizes do not add up to the row's.
    """
    total = q.size + v.size + a.size + x.size + xd.size + x_r.size + tau.size
    if total + correction.size + filtered.size != row.size:
        return False
    start = _put(row, 0, q)
    start = _put(row, start, v)
    start = _put(row, start, a)
    start = _put(row, start, x)
    start = _put(row, start, xd)
    start = _put(row, start, x_r)
    start = _put(row, start, tau)
    start = _put(row, start, correction)
    _put(row, start, filtered)
    return True
