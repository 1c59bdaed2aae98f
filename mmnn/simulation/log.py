"""The record of a run: one row per control step, saved as ``.npz``."""

from __future__ import annotations

import json
import zipfile
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import MmnnError
from ..outputs import write_atomic
from ..signals import Measurement

#: Per-step arrays: name -> (column count key, unit, meaning).
COLUMNS: dict[str, tuple[str, str, str]] = {
    "t": ("", "s", "time at the start of the step"),
    "q": ("nv", "rad", "true joint positions"),
    "v": ("nv", "rad/s", "true joint velocities"),
    "a": ("nv", "rad/s^2", "joint accelerations at the start of the step"),
    "x": ("m", "m", "true end-point position (task axes)"),
    "xd": ("m", "m/s", "true end-point velocity"),
    "x_ref": ("m", "m", "task reference"),
    "q_meas": ("nv", "rad", "joint positions as measured"),
    "v_meas": ("nv", "rad/s", "joint velocities as measured"),
    "x_meas": ("m", "m", "end-point position as measured"),
    "xd_meas": ("m", "m/s", "end-point velocity as measured"),
    "tau": ("nv", "N m", "controller torques (macro and mini), as commanded"),
    "tau_applied": (
        "nv",
        "N m",
        "torques the actuators applied, mean over the step (after saturation and lag)",
    ),
    "tau_dist": ("nv", "N m", "disturbance torque"),
    "correction": ("m", "m/s^2", "decoupler output NN (eq. 17)"),
    "filtered_error": ("m", "m/s", "filtered error e_v from the measurements"),
    "weights_norm": ("m", "1", "norm of each axis' weight vector"),
    "condition": ("", "1", "condition number of the mini task Jacobian"),
    "deflection": ("passive", "rad", "passive joints' deflection (flexible macro)"),
    "deflection_rate": ("passive", "rad/s", "passive joints' velocity"),
    "deflection_accel": (
        "passive",
        "rad/s^2",
        "passive joints' acceleration at the start of the step",
    ),
}


def window_mask(t: np.ndarray, dt: float, start: float, stop: float) -> np.ndarray:
    """Boolean mask of the times ``start <= t < stop`` [s] (small tolerance)."""
    eps = 1e-9 * max(dt, 1.0)
    return (t >= start - eps) & (t < stop - eps)


class _Column:
    """A per-step column of :data:`COLUMNS`, read from ``log.arrays``.

    ``log.q`` is ``log.arrays["q"]``; a column the log does not hold raises
    AttributeError (so ``hasattr(log, "deflection")`` says whether it does).
    """

    def __set_name__(self, owner, name: str) -> None:
        self.name = name
        count, unit, meaning = COLUMNS[name]
        shape = "(steps,)" if not count else f"(steps, {count})"
        self.__doc__ = f"{meaning.capitalize()}, {shape} [{unit}]."

    def __get__(self, log, owner=None) -> np.ndarray:
        if log is None:
            return self  # the class attribute: its documentation
        try:
            return log.__dict__["arrays"][self.name]
        except KeyError:
            raise AttributeError(
                f"this log holds no {self.name!r} column "
                f"(it holds {', '.join(log.__dict__.get('arrays', {}))})"
            ) from None


@dataclass
class SimulationLog:
    """Arrays of a run, row k for the step starting at ``t[k]``.

    Attributes:
        dt: control period [s].
        joint_names: joint names, state order.
        n_macro: number of macro joints.
        task_axes: task axis names (``"x"``, ``"y"``, ...).
        steps: number of rows filled.
        q_final: state after the last step [rad].
        v_final: velocity after the last step [rad/s].
        meta: free-form metadata (seed, scenario, ...), JSON-serialisable.
        arrays: the per-step columns of :data:`COLUMNS`, each with
            ``steps`` rows; also readable as attributes (``log.q``).
        weights: decoupler weights sampled every few steps,
            (n_samples, n_units, m), or None.
        weights_t: times of those samples [s].
        extra: further per-step arrays stored with the log (e.g. the true
            coupling ``extra["coupling"]``).
    """

    dt: float
    joint_names: tuple[str, ...]
    n_macro: int
    task_axes: tuple[str, ...]
    arrays: dict[str, np.ndarray]
    steps: int = 0
    q_final: np.ndarray | None = None
    v_final: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    weights: np.ndarray | None = None
    weights_t: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    # the per-step columns, typed so that editors and checkers see them
    t = _Column()
    q = _Column()
    v = _Column()
    a = _Column()
    x = _Column()
    xd = _Column()
    x_ref = _Column()
    q_meas = _Column()
    v_meas = _Column()
    x_meas = _Column()
    xd_meas = _Column()
    tau = _Column()
    tau_applied = _Column()
    tau_dist = _Column()
    correction = _Column()
    filtered_error = _Column()
    weights_norm = _Column()
    condition = _Column()
    deflection = _Column()
    deflection_rate = _Column()
    deflection_accel = _Column()

    @property
    def duration(self) -> float:
        """Simulated time covered [s]."""
        return self.steps * self.dt

    @property
    def error(self) -> np.ndarray:
        """True task error e = x_r - x, (steps, m) [m]."""
        return self.x_ref - self.x

    @property
    def error_norm(self) -> np.ndarray:
        """Euclidean norm of the true task error, (steps,) [m]."""
        return np.linalg.norm(self.error, axis=1)

    def window(self, start: float, stop: float) -> np.ndarray:
        """Boolean mask of rows with ``start <= t < stop`` (small tolerance)."""
        return window_mask(self.t, self.dt, start, stop)

    def measurements(self) -> Iterator[tuple[Measurement, np.ndarray]]:
        """Replay the logged signals: ``(measurement, x_ref)`` per step.

        One environment each: the measurement's arrays are (1, n), the
        reference (1, m); the measurement is refreshed in place from step to
        step.
        """
        n_mini = len(self.joint_names) - self.n_macro
        meas = Measurement(self.n_macro, n_mini, len(self.task_axes))
        for k in range(self.steps):
            meas.t[0] = self.t[k]
            meas.q[0], meas.v[0] = self.q_meas[k], self.v_meas[k]
            meas.x[0], meas.xd[0] = self.x_meas[k], self.xd_meas[k]
            meas.fresh[:] = True
            yield meas, self.x_ref[k : k + 1]

    # -- as data -----------------------------------------------------------------

    def column_names(self, name: str) -> tuple[str, ...]:
        """The names of a column's components: joints, task axes or passive joints.

        ``("shoulder_lift_joint", ...)`` for a per-joint column,
        ``("x", "y")`` for a task-space one, ``()`` for a scalar per step.
        """
        count = COLUMNS[name][0]
        array = self.arrays[name]
        width = 1 if array.ndim == 1 else array.shape[1]
        if array.ndim == 1:
            return ()
        names = {
            "nv": tuple(self.joint_names),
            "m": tuple(self.task_axes),
            "passive": tuple(self.meta.get("passive_names", ())),
        }.get(count, ())
        return names if len(names) == width else tuple(str(i) for i in range(width))

    def to_pandas(self):
        """The log as a DataFrame: one row per step, one column per component.

        The index is ``t`` [s] (float64, the step's start time). Columns are
        ``<quantity>/<joint or axis>`` (``q/macro_joint``, ``error/x``), or
        ``<quantity>`` for a quantity of one value per step (``condition``),
        for every column of :data:`COLUMNS` the log holds, in that order,
        then the true task error ``error`` = x_r - x. ``df.attrs["units"]``
        maps every column name, and ``t``, to its unit.

        Returns:
            ``pandas.DataFrame``.
        """
        import pandas as pd

        data, units = {}, {"t": COLUMNS["t"][1]}
        for name, array, unit in self._quantities():
            parts = self.column_names(name) if name in COLUMNS else self.task_axes
            if array.ndim == 1:
                data[name] = array
                units[name] = unit
                continue
            for j, part in enumerate(parts):
                data[f"{name}/{part}"] = array[:, j]
                units[f"{name}/{part}"] = unit
        index = pd.Index(np.asarray(self.t, dtype=np.float64), name="t")
        frame = pd.DataFrame(data, index=index)
        frame.attrs["units"] = units
        return frame

    def to_xarray(self):
        """The log as an ``xarray.Dataset`` with named dimensions and units.

        Dimensions: ``t`` [s], ``joint`` (every joint, state order),
        ``axis`` (the task axes), ``passive`` (passive joints); each
        variable's ``attrs`` hold its ``units`` and ``long_name``.

        Raises:
            MmnnError: xarray is not installed (it is optional).
        """
        try:
            import xarray as xr
        except ImportError as err:
            raise MmnnError(
                "SimulationLog.to_xarray needs xarray, an optional dependency: "
                "pip install xarray (or use to_pandas)"
            ) from err
        dims = {"nv": "joint", "m": "axis", "passive": "passive"}
        variables = {}
        for name, array, unit in self._quantities():
            count = COLUMNS[name][0] if name in COLUMNS else "m"
            meaning = COLUMNS[name][2] if name in COLUMNS else "true task error x_r - x"
            shape = ("t",) if array.ndim == 1 else ("t", dims.get(count, f"{name}_i"))
            variables[name] = xr.Variable(
                shape, array, {"units": unit, "long_name": meaning}
            )
        coords = {
            "t": ("t", np.asarray(self.t, dtype=np.float64), {"units": "s"}),
            "joint": list(self.joint_names),
            "axis": list(self.task_axes),
        }
        if "deflection" in self.arrays:
            coords["passive"] = list(self.column_names("deflection"))
        return xr.Dataset(variables, coords=coords, attrs={"dt": self.dt})

    def _quantities(self):
        """``(name, array, unit)`` of each column held (``t`` aside), then error."""
        for name, (_, unit, _) in COLUMNS.items():
            if name != "t" and name in self.arrays:
                yield name, self.arrays[name], unit
        if "x" in self.arrays and "x_ref" in self.arrays:
            yield "error", self.error, "m"

    # -- persistence -----------------------------------------------------------

    def save(
        self, path: str | Path, extra: dict[str, np.ndarray] | None = None
    ) -> Path:
        """Write the log to a compressed ``.npz`` (metadata as JSON inside).

        Written by temporary name and rename: the file is complete or absent.

        Args:
            path: output file.
            extra: more per-step arrays to store beside the log's own (e.g.
                the true coupling); read back into :attr:`extra`.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        header = {
            "dt": self.dt,
            "joint_names": list(self.joint_names),
            "n_macro": self.n_macro,
            "task_axes": list(self.task_axes),
            "steps": self.steps,
            "meta": self.meta,
            "units": {name: unit for name, (_, unit, _) in COLUMNS.items()},
        }
        payload = dict(self.arrays)
        if self.q_final is not None:
            payload["q_final"] = self.q_final
            payload["v_final"] = self.v_final
        if self.weights is not None:
            payload["weights"] = self.weights
            payload["weights_t"] = self.weights_t
        for name, array in (extra or {}).items():
            payload[f"extra_{name}"] = np.asarray(array)

        def write(temporary: Path) -> None:
            with temporary.open("wb") as handle:  # a handle: no ".npz" appended
                np.savez_compressed(handle, header=json.dumps(header), **payload)

        return write_atomic(path, write)

    @classmethod
    def load(cls, path: str | Path) -> SimulationLog:
        """Read a log written by :meth:`save`.

        Raises:
            MmnnError: the file is missing or not an mmnn log.
        """
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                return cls._from_npz(data)
        except FileNotFoundError as err:
            raise MmnnError(f"time-series file {path} does not exist") from err
        except (
            OSError,
            EOFError,
            KeyError,
            ValueError,
            TypeError,
            zipfile.BadZipFile,
            zlib.error,
        ) as err:
            raise MmnnError(
                f"{path} is not a complete mmnn time-series file "
                f"({type(err).__name__}: {err}); run it again"
            ) from err

    @classmethod
    def _from_npz(cls, data) -> SimulationLog:
        """The log held by an open ``.npz`` archive (every array read now)."""
        header = json.loads(str(data["header"]))
        arrays = {name: data[name] for name in COLUMNS if name in data}
        log = cls(
            float(header["dt"]),
            tuple(header["joint_names"]),
            int(header["n_macro"]),
            tuple(header["task_axes"]),
            arrays,
            int(header["steps"]),
        )
        log.meta = header.get("meta", {})
        if "q_final" in data:
            log.q_final = data["q_final"]
            log.v_final = data["v_final"]
        if "weights" in data:
            log.weights = data["weights"]
            log.weights_t = data["weights_t"]
        log.extra = {
            name[len("extra_") :]: data[name]
            for name in data.files
            if name.startswith("extra_")
        }
        return log
