"""Writes each control step into preallocated tables; builds the log.

The step's vectors are written as one row by one compiled call instead of
one numpy call per column. The tables grow (doubling) when a step-by-step
run goes past its planned length.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..errors import InvalidParameter, ShapeMismatch
from ..interfaces import MiniCommand, Plant
from .log import COLUMNS, SimulationLog

#: Per-step columns written together, in this order, by one compiled call.
_PACKED = (
    "q",
    "v",
    "a",
    "x",
    "xd",
    "x_ref",
    "tau",
    "tau_applied",
    "tau_dist",
    "correction",
    "filtered_error",
    "condition",
    "deflection",
    "deflection_rate",
    "deflection_accel",
)
_PACKED_MEAS = ("q_meas", "v_meas", "x_meas", "xd_meas")


def _layout(plant: Plant) -> tuple[dict[str, slice], dict[str, int]]:
    """Where each packed column sits in its table, and the tables' widths."""
    sizes = {
        "": 1,
        "nv": plant.nv,
        "m": plant.task_dim,
        "passive": len(plant.deflection),
    }
    slices: dict[str, slice] = {}
    widths: dict[str, int] = {}
    for group, names in (("state", _PACKED), ("meas", _PACKED_MEAS)):
        start = 0
        for name in names:
            width = sizes[COLUMNS[name][0]]
            slices[name] = slice(start, start + width)
            start += width
        widths[group] = start
    return slices, widths


def _weight_stride(weights: np.ndarray | None) -> int:
    """Small networks' weights are logged every step, large ones every 10th."""
    return 1 if weights is None or weights.size <= 256 else 10


def log_bytes_per_step(
    plant: Plant, weights: np.ndarray | None, exact_sensor: bool
) -> float:
    """Memory a run's log takes per control step [bytes].

    Args:
        plant: the plant (its sizes).
        weights: the decoupler's weights, or None.
        exact_sensor: the readings are the true state (not stored).
    """
    _, widths = _layout(plant)
    width = widths["state"] + (0 if exact_sensor else widths["meas"])
    if weights is not None:
        width += weights.size / _weight_stride(weights)
    return 8.0 * width


class Recorder:
    """The log of one run, filled step by step.

    Args:
        plant: the plant (for the sizes and joint names).
        capacity: rows allocated at first (grows as needed).
        dt: control period [s].
        weights: the decoupler's weights array (read at every sample), or
            None.
        meta: metadata for the log.
        exact_sensor: the readings are the true state (not stored twice).
    """

    def __init__(
        self,
        plant: Plant,
        capacity: int,
        dt: float,
        weights: np.ndarray | None,
        meta,
        exact_sensor: bool,
    ):
        self.plant = plant
        self.exact_sensor = exact_sensor
        self.dt = dt
        self.weights = weights
        self.meta = dict(meta or {})
        self._slices, self._widths = _layout(plant)
        capacity = max(int(capacity), 1)
        self.stride = _weight_stride(weights)
        try:
            self._state = np.full((capacity, self._widths["state"]), np.nan)
            self._meas = np.full(
                (capacity if not exact_sensor else 0, self._widths["meas"]), np.nan
            )
            if weights is not None:
                n_samples = (capacity + self.stride - 1) // self.stride
                self._weights = np.full((n_samples, *weights.shape), np.nan)
        except MemoryError as err:
            raise InvalidParameter(
                "duration",
                capacity * dt,
                f"its log of {capacity} steps needs "
                f"{self.bytes_per_step * capacity / 2**30:.3g} GiB, which cannot "
                "be allocated",
            ) from err
        self._condition_column = self._slices["condition"].start

    @property
    def bytes_per_step(self) -> float:
        """Memory the log takes per control step [bytes]."""
        return log_bytes_per_step(self.plant, self.weights, self.exact_sensor)

    def record(
        self,
        k: int,
        q: np.ndarray,
        v: np.ndarray,
        a: np.ndarray,
        x: np.ndarray,
        xd: np.ndarray,
        x_r: np.ndarray,
        meas,
        tau: np.ndarray,
        tau_dist: np.ndarray,
        command: MiniCommand,
        passive: np.ndarray,
    ) -> None:
        """Store step ``k`` (an exact sensor's readings are not copied).

        ``passive`` is the passive joints' positions and velocities at the
        start of the step; their acceleration is read from the plant.
        """
        if k >= self._state.shape[0]:
            self._grow()
        corr, filtered = command.correction, command.filtered_error
        plant = self.plant
        if not _write_row(
            self._state[k],
            q,
            v,
            a,
            x,
            xd,
            x_r,
            tau,
            plant.tau_applied,
            tau_dist,
            corr,
            filtered,
            command.condition_number,
            passive,
            plant.passive_accel,
        ):
            m = self.plant.task_dim
            raise ShapeMismatch(
                "mini controller correction and filtered error",
                (m, m),
                (np.size(corr), np.size(filtered)),
            )
        if not self.exact_sensor:
            self._meas[k] = np.concatenate((meas.q, meas.v, meas.x, meas.xd))
        if self.weights is not None and k % self.stride == 0:
            self._weights[k // self.stride] = self.weights

    def _grow(self) -> None:
        rows = self._state.shape[0]

        def doubled(table: np.ndarray) -> np.ndarray:
            more = np.full((table.shape[0], *table.shape[1:]), np.nan)
            return np.concatenate((table, more))

        self._state = doubled(self._state)
        if not self.exact_sensor:
            self._meas = doubled(self._meas)
        if self.weights is not None:
            needed = (2 * rows + self.stride - 1) // self.stride
            while self._weights.shape[0] < needed:
                self._weights = doubled(self._weights)

    def worst_condition(self, steps: int) -> tuple[float, float] | None:
        """Largest Jacobian condition number in the first ``steps`` rows, and when."""
        if steps == 0:
            return None
        column = self._state[:steps, self._condition_column]
        k = int(np.nanargmax(column)) if np.any(np.isfinite(column)) else 0
        return float(column[k]), k * self.dt

    def build(self, steps: int) -> SimulationLog:
        """The log of the first ``steps`` rows (copies)."""
        plant, m = self.plant, self.plant.task_dim
        arrays = {
            name: self._state[:steps, self._slices[name]].copy() for name in _PACKED
        }
        arrays["condition"] = arrays["condition"][:, 0]
        arrays["t"] = np.arange(steps) * self.dt
        if self.exact_sensor:  # the readings are the true state
            for meas, true in (
                ("q_meas", "q"),
                ("v_meas", "v"),
                ("x_meas", "x"),
                ("xd_meas", "xd"),
            ):
                arrays[meas] = arrays[true].copy()
        else:
            for name in _PACKED_MEAS:
                arrays[name] = self._meas[:steps, self._slices[name]].copy()
        log = SimulationLog(
            self.dt,
            plant.joint_names,
            plant.n_macro,
            ("x", "y", "z")[:m],
            arrays,
            steps,
        )
        log.meta = dict(self.meta)
        if self.weights is None:
            arrays["weights_norm"] = np.zeros((steps, m))
            return log
        n_samples = (steps + self.stride - 1) // self.stride
        log.weights = self._weights[:n_samples].copy()
        log.weights_t = np.arange(n_samples) * self.stride * self.dt
        norms = np.sqrt(np.einsum("kij,kij->kj", log.weights, log.weights))
        # each row holds the norm of the latest sample (every step for small nets)
        arrays["weights_norm"] = norms[np.arange(steps) // self.stride]
        return log


@kernel
def squared_distance(a, b):  # pragma: no cover - compiled
    """Squared Euclidean distance of two vectors (inf or NaN propagate)."""
    total = 0.0
    for i in range(a.size):
        d = a[i] - b[i]
        total += d * d
    return total


@kernel
def _put(row, start, values):  # pragma: no cover - compiled
    for i in range(values.size):
        row[start + i] = values[i]
    return start + values.size


@kernel
def _write_row(
    row,
    q,
    v,
    a,
    x,
    xd,
    x_r,
    tau,
    tau_applied,
    tau_dist,
    correction,
    filtered,
    condition,
    passive,
    passive_accel,
):  # pragma: no cover - compiled
    """Copy one step's vectors into ``row``, in the order of ``_PACKED``.

    Returns False, writing nothing, if their sizes do not add up to the row's.
    """
    total = q.size + v.size + a.size + x.size + xd.size + x_r.size + tau.size
    total += tau_applied.size + tau_dist.size + correction.size + filtered.size
    if total + 1 + passive.size + passive_accel.size != row.size:
        return False
    start = _put(row, 0, q)
    start = _put(row, start, v)
    start = _put(row, start, a)
    start = _put(row, start, x)
    start = _put(row, start, xd)
    start = _put(row, start, x_r)
    start = _put(row, start, tau)
    start = _put(row, start, tau_applied)
    start = _put(row, start, tau_dist)
    start = _put(row, start, correction)
    start = _put(row, start, filtered)
    row[start] = condition
    start = _put(row, start + 1, passive)
    _put(row, start, passive_accel)
    return True
