"""Writes each control step into preallocated tables; builds the logs.

One table per quantity group, one row per step and environment; a step's
vectors are written for every environment by one compiled call. The
tables grow (doubling) when a step-by-step run goes past its planned
length. A recorder may keep only a window of rows (a study's metrics
window): the steps outside it are not stored.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..errors import InvalidParameter, ShapeMismatch
from ..interfaces import Plant, PlantTruth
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


def _layout(
    plant: Plant, truth: PlantTruth | None
) -> tuple[dict[str, slice], dict[str, int]]:
    """Where each packed column sits in its table, and the tables' widths."""
    sizes = {
        "": 1,
        "nv": plant.nv,
        "m": plant.task_dim,
        "passive": 0 if truth is None else len(truth.passive_names),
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


def weight_stride(weights_shape: tuple | None) -> int:
    """Small networks' weights are logged every step, large ones every 10th.

    Args:
        weights_shape: one environment's weights' shape, or None.
    """
    size = 0 if weights_shape is None else int(np.prod(weights_shape))
    return 1 if size <= 256 else 10


def log_bytes_per_step(
    plant: Plant,
    weights_shape: tuple | None,
    exact_sensor: bool,
    truth: PlantTruth | None = None,
) -> float:
    """Memory one environment's log takes per control step [bytes].

    Args:
        plant: the plant (its sizes).
        weights_shape: one environment's weights' shape, or None.
        exact_sensor: the readings are the true state (not stored).
        truth: its truth (the passive joints), or None.
    """
    _, widths = _layout(plant, truth)
    width = widths["state"] + (0 if exact_sensor else widths["meas"])
    if weights_shape is not None:
        width += np.prod(weights_shape) / weight_stride(weights_shape)
    return 8.0 * width


class Recorder:
    """The logs of N environments, filled step by step.

    Args:
        plant: the plant (for the sizes and joint names).
        truth: its truth (the passive joints' names), or None.
        capacity: steps allocated at first (grows as needed), or the run's
            length when only a window is kept.
        dt: control period [s].
        weights_shape: per environment, the shape of its weights, or None.
        meta: per environment, metadata for its log.
        exact_sensor: the readings are the true state (not stored twice).
        window: ``(first, stop)`` steps to keep, or None for every step.
    """

    def __init__(
        self,
        plant: Plant,
        truth: PlantTruth | None,
        capacity: int,
        dt: float,
        weights_shape: list,
        meta: list[dict],
        exact_sensor: bool,
        window: tuple[int, int] | None = None,
    ):
        self.plant, self.truth = plant, truth
        self.n_env = plant.n_env
        self.exact_sensor = exact_sensor
        self.dt = dt
        self.shapes = [None if w is None else tuple(w) for w in weights_shape]
        self.strides = [weight_stride(w) for w in self.shapes]
        self.meta = [dict(m or {}) for m in meta]
        self.joint_names = plant.joint_names
        self.n_macro, self.task_dim = plant.n_macro, plant.task_dim
        self._slices, self._widths = _layout(plant, truth)
        self.first = 0 if window is None else int(window[0])
        rows = (
            max(int(capacity), 1) if window is None else max(window[1] - window[0], 0)
        )
        self.growing = window is None
        n = self.n_env
        try:
            self._state = np.full((n, max(rows, 1), self._widths["state"]), np.nan)
            self._meas = np.full(
                (n, max(rows, 1) if not exact_sensor else 0, self._widths["meas"]),
                np.nan,
            )
            self._weights = [
                np.full(((max(rows, 1) + stride - 1) // stride, *shape), np.nan)
                if shape is not None and self.growing
                else None
                for shape, stride in zip(self.shapes, self.strides, strict=True)
            ]
        except MemoryError as err:
            raise InvalidParameter(
                "duration",
                rows * dt,
                f"its logs of {rows} steps need "
                f"{self.bytes_per_step * rows / 2**30:.3g} GiB, which cannot "
                "be allocated",
            ) from err
        self.rows = 0 if self.growing else rows  # rows a window keeps
        self.worst = np.full(n, -np.inf)  # the largest condition number so far
        self.worst_k = np.zeros(n, dtype=np.int64)
        self.weights_max = np.zeros(n)  # the largest weights norm sampled

    @property
    def bytes_per_step(self) -> float:
        """Memory the logs take per control step [bytes], all environments."""
        return sum(
            log_bytes_per_step(self.plant, shape, self.exact_sensor, self.truth)
            for shape in self.shapes
        )

    def record(
        self,
        k: int,
        ids: np.ndarray,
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
        side,
        rows: np.ndarray | None = None,
    ) -> None:
        """Store step ``k`` of the environments ``ids`` (rows of the arrays, in order).

        ``side`` is the mini's side that stepped them (its measurement,
        correction, filtered error, condition numbers and weights), of which
        ``rows`` are these environments (None: all). ``passive`` is the
        passive joints' positions and velocities at the start of the step,
        ``passive_accel`` their acceleration then.
        """
        condition = side.condition
        correction, filtered = side.correction, side.filtered_error
        if rows is not None:
            condition, correction, filtered = (
                condition[rows],
                correction[rows],
                filtered[rows],
            )
        sampled = []  # (environments, their weights) sampled this step
        for start, stop, weights in side.weight_groups():
            if weights is None:
                continue
            if rows is None:
                group_ids = ids[start:stop]
            else:
                inside = (rows >= start) & (rows < stop)
                if not inside.any():
                    continue
                group_ids, weights = ids[inside], weights[rows[inside] - start]
            if k % self.strides[group_ids[0]] == 0:
                batch_norms(weights, group_ids, self.weights_max)
                sampled.append((group_ids, weights))
        row = k - self.first
        if self.growing:
            if row >= self._state.shape[1]:
                self._grow()
            self.rows = max(self.rows, row + 1)
        elif not 0 <= row < self.rows:
            row = -1  # outside the window: the condition numbers only
        if not _write_rows(
            self._state,
            ids,
            row,
            k,
            self.worst,
            self.worst_k,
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
        ):
            m = self.task_dim
            raise ShapeMismatch(
                "mini controller correction and filtered error",
                (m, m),
                (correction.shape[-1], filtered.shape[-1]),
            )
        if row < 0:
            return
        if not self.exact_sensor:
            meas = side.measurement
            _write_measurements(
                self._meas,
                ids,
                row,
                _pick(meas.q, rows),
                _pick(meas.v, rows),
                _pick(meas.x, rows),
                _pick(meas.xd, rows),
            )
        if self.growing:
            for group_ids, weights in sampled:
                stride = self.strides[group_ids[0]]
                for e, ident in enumerate(group_ids):
                    table = self._weights[ident]
                    if k // stride >= table.shape[0]:
                        table = np.concatenate((table, np.full(table.shape, np.nan)))
                        self._weights[ident] = table
                    table[k // stride] = weights[e]

    def _grow(self) -> None:
        def doubled(table: np.ndarray) -> np.ndarray:
            more = np.full(table.shape, np.nan)
            return np.concatenate((table, more), axis=1)

        self._state = doubled(self._state)
        if not self.exact_sensor:
            self._meas = doubled(self._meas)

    def worst_condition(self, e: int) -> tuple[float, float] | None:
        """Largest Jacobian condition number of environment ``e`` so far, and when."""
        if not np.isfinite(self.worst[e]) and self.worst[e] < 0:
            return None
        return float(self.worst[e]), int(self.worst_k[e]) * self.dt

    def build(self, e: int, steps: int) -> SimulationLog:
        """Environment ``e``'s log of its first ``steps`` steps (copies).

        With a window, the rows of the window the run reached, their times
        in ``t``; ``weights_norm`` then holds the run's largest norm.
        """
        m = self.task_dim
        rows = min(steps - self.first, self.rows) if not self.growing else steps
        rows = max(rows, 0)
        arrays = {
            name: self._state[e, :rows, self._slices[name]].copy() for name in _PACKED
        }
        arrays["condition"] = arrays["condition"][:, 0]
        arrays["t"] = (self.first + np.arange(rows)) * self.dt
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
                arrays[name] = self._meas[e, :rows, self._slices[name]].copy()
        log = SimulationLog(
            self.dt,
            self.joint_names,
            self.n_macro,
            ("x", "y", "z")[:m],
            arrays,
            rows,
        )
        log.meta = dict(self.meta[e])
        passive = () if self.truth is None else tuple(self.truth.passive_names)
        if passive:  # the names of the deflection columns
            log.meta["passive_names"] = list(passive)
        log.meta["weights_norm_max"] = float(self.weights_max[e])
        if not self.growing:
            log.meta["run_steps"] = int(steps)
        if self.shapes[e] is None or not self.growing:
            arrays["weights_norm"] = np.zeros((rows, m))
            return log
        stride = self.strides[e]
        n_samples = (steps + stride - 1) // stride
        log.weights = self._weights[e][:n_samples].copy()
        log.weights_t = np.arange(n_samples) * stride * self.dt
        norms = np.sqrt(np.einsum("kij,kij->kj", log.weights, log.weights))
        # each row holds the norm of the latest sample (every step for small nets)
        arrays["weights_norm"] = norms[np.arange(steps) // stride]
        return log


def _pick(array: np.ndarray, rows: np.ndarray | None) -> np.ndarray:
    """``array`` or its ``rows`` (None: all of them)."""
    return array if rows is None else array[rows]


@kernel
def batch_norms(weights, ids, largest):  # pragma: no cover - compiled
    """The largest Frobenius norm of each environment's weights so far, in place.

    ``largest[ids[e]]`` becomes the larger of itself and the norm of
    ``weights[e]`` (N, n, m): the norm over the axes of each axis' weight
    norm, in the order the metrics reduce a full log's ``weights_norm``
    (each axis' norm rounded first), so a window log's maximum is the
    full log's to the last bit.
    """
    for e in range(weights.shape[0]):
        total = 0.0
        for k in range(weights.shape[2]):
            axis = 0.0
            for j in range(weights.shape[1]):
                axis += weights[e, j, k] * weights[e, j, k]
            axis = np.sqrt(axis)
            total += axis * axis
        norm = np.sqrt(total)
        if norm > largest[ids[e]]:
            largest[ids[e]] = norm


@kernel
def beyond(a, b, bound2, distance):  # pragma: no cover - compiled
    """How many rows of (N, n) ``a`` and ``b`` are further apart than allowed.

    ``distance[e]`` is the squared Euclidean distance of row e; it is beyond
    unless it is at most ``bound2[e]`` (so NaN is beyond).
    """
    count = 0
    for e in range(a.shape[0]):
        total = 0.0
        for i in range(a.shape[1]):
            d = a[e, i] - b[e, i]
            total += d * d
        distance[e] = total
        if not total <= bound2[e]:
            count += 1
    return count


@kernel
def not_finite(v, bad):  # pragma: no cover - compiled
    """How many rows of ``v`` (N, n) hold a non-finite value; ``bad[e]`` says which."""
    count = 0
    for e in range(v.shape[0]):
        total = 0.0
        for i in range(v.shape[1]):
            total += v[e, i] * v[e, i]
        bad[e] = not np.isfinite(total)
        if bad[e]:
            count += 1
    return count


@kernel
def _put(row, start, values):  # pragma: no cover - compiled
    for i in range(values.size):
        row[start + i] = values[i]
    return start + values.size


@kernel
def _write_rows(
    table,
    ids,
    row_index,
    k,
    worst,
    worst_k,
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
    """Copy step ``k``'s vectors of each environment into its table row.

    Row ``row_index`` of ``table[ids[e]]``, in the order of ``_PACKED``
    (none for a negative index); the largest condition number so far and
    its step are kept in ``worst``, ``worst_k``. Returns False, writing
    nothing, if their sizes do not add up to the row's.
    """
    width = q.shape[1] + v.shape[1] + a.shape[1] + x.shape[1] + xd.shape[1]
    width += x_r.shape[1] + tau.shape[1] + tau_applied.shape[1] + tau_dist.shape[1]
    width += correction.shape[1] + filtered.shape[1] + 1
    width += passive.shape[1] + passive_accel.shape[1]
    if width != table.shape[2]:
        return False
    for e in range(ids.size):
        ident = ids[e]
        if condition[e] > worst[ident]:
            worst[ident] = condition[e]
            worst_k[ident] = k
        if row_index < 0:
            continue
        row = table[ident, row_index]
        start = _put(row, 0, q[e])
        start = _put(row, start, v[e])
        start = _put(row, start, a[e])
        start = _put(row, start, x[e])
        start = _put(row, start, xd[e])
        start = _put(row, start, x_r[e])
        start = _put(row, start, tau[e])
        start = _put(row, start, tau_applied[e])
        start = _put(row, start, tau_dist[e])
        start = _put(row, start, correction[e])
        start = _put(row, start, filtered[e])
        row[start] = condition[e]
        start = _put(row, start + 1, passive[e])
        _put(row, start, passive_accel[e])
    return True


@kernel
def _write_measurements(table, ids, k, q, v, x, xd):  # pragma: no cover - compiled
    """Copy step ``k``'s readings of each environment into its table row."""
    for e in range(ids.size):
        row = table[ids[e], k]
        start = _put(row, 0, q[e])
        start = _put(row, start, v[e])
        start = _put(row, start, x[e])
        _put(row, start, xd[e])
