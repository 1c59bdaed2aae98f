"""Figures of merit of a run, always on the *true* end-point error."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidParameter
from ..simulation import SimulationLog


@dataclass(frozen=True)
class Metrics:
    """What a run achieved over its metrics window.

    Attributes:
        rms_error_m: RMS of the true end-point error norm [m].
        max_error_m: largest error norm [m].
        rms_error_axis_m: RMS error per task axis [m].
        mean_error_axis_m: mean error per task axis [m].
        window_s: the window ``[start, stop]`` [s].
        macro_amplitude_rad: half the peak-to-peak of the macro joint that
            moves most [rad].
        macro_amplitude_axis_rad: the same per macro joint [rad].
        weights_norm_max: largest Frobenius norm of the decoupler's weights
            over the whole run (0 for a decoupler without weights).
        correction_rms_m_s2: RMS of the decoupler's output NN (its effort)
            [m/s^2].
        mini_torque_rms_nm: RMS of the mini's joint torque norm [N m].
        steps: number of control steps run.
        wall_time_s: wall-clock time of the simulation [s].
        seed: the scenario's seed.
        decoupler: the decoupler type that ran.
        coupling_rms_m_s2: RMS of the true coupling r over the window
            [m/s^2] (what an ideal decoupler's output would be).
        flange_peak_to_peak_m: peak-to-peak motion of the flange, the
            largest over the world axes [m].
        flange_peak_to_peak_axis_m: the same per world axis [m].
    """

    rms_error_m: float
    max_error_m: float
    rms_error_axis_m: list[float]
    mean_error_axis_m: list[float]
    window_s: list[float]
    macro_amplitude_rad: float
    macro_amplitude_axis_rad: list[float]
    weights_norm_max: float
    correction_rms_m_s2: float
    mini_torque_rms_nm: float
    steps: int
    wall_time_s: float
    seed: int | None
    decoupler: str | None = None
    coupling_rms_m_s2: float | None = None
    flange_peak_to_peak_m: float | None = None
    flange_peak_to_peak_axis_m: list[float] | None = None

    def to_dict(self) -> dict:
        """JSON-ready dict (the keys of ``metrics.json``)."""
        return dataclasses.asdict(self)

    def to_pandas(self, task_axes=None, macro_joints=None):
        """The metrics as a one-row DataFrame.

        Scalar fields are columns of their own; list fields are spread as
        ``<field>/<axis>``: ``window_s/start``, ``window_s/stop``,
        ``rms_error_axis_m/x``, ``flange_peak_to_peak_axis_m/z``,
        ``macro_amplitude_axis_rad/<joint>``.

        Args:
            task_axes: the task axes' names (default: x, y, z in order, as
                mmnn's logs name them).
            macro_joints: the macro joints' names (default: 0, 1, ...).

        Returns:
            ``pandas.DataFrame`` of one row.
        """
        import pandas as pd

        names = {
            "window_s": ("start", "stop"),
            "flange_peak_to_peak_axis_m": ("x", "y", "z"),
            "rms_error_axis_m": task_axes,
            "mean_error_axis_m": task_axes,
            "macro_amplitude_axis_rad": macro_joints,
        }
        row = {}
        for key, value in self.to_dict().items():
            if not isinstance(value, list):
                row[key] = value
                continue
            parts = names.get(key)
            if parts is None or len(parts) != len(value):
                parts = (
                    ("x", "y", "z")[: len(value)]
                    if key.endswith("error_axis_m") and len(value) <= 3
                    else [str(i) for i in range(len(value))]
                )
            for part, item in zip(parts, value, strict=True):
                row[f"{key}/{part}"] = item
        return pd.DataFrame([row])


def compute_metrics(
    log: SimulationLog,
    window: tuple[float, float],
    coupling: np.ndarray | None = None,
    flange: np.ndarray | None = None,
) -> Metrics:
    """Error, macro motion, effort and network statistics over the window.

    Args:
        log: a run's log.
        window: ``(start, stop)`` [s].
        coupling: the true coupling per step, (steps, m) [m/s^2], if known.
        flange: the flange position per step, (steps, 3) [m], if known.

    Raises:
        InvalidParameter: the window holds no step of the run.
    """
    mask = log.window(*window)
    if not np.any(mask):
        raise InvalidParameter(
            "metrics_window",
            list(window),
            f"holds no step of the run (0 to {log.duration:g} s)",
        )
    if "weights_norm_max" in log.meta:  # as recorded over the whole run
        weights_max = float(log.meta["weights_norm_max"])
    else:  # a log read back from its arrays
        weights_norm = (
            np.linalg.norm(log.weights_norm, axis=1) if log.steps else np.zeros(0)
        )
        weights_max = float(weights_norm.max()) if weights_norm.size else 0.0
    return window_metrics_from_rows(
        log.error[mask],
        log.q[mask, : log.n_macro],
        log.correction[mask],
        log.tau[mask, log.n_macro :],
        window,
        weights_max,
        int(log.meta.get("run_steps", log.steps)),
        log.meta,
        None if coupling is None else coupling[mask],
        None if flange is None else flange[mask],
    )


def window_metrics_from_rows(
    error: np.ndarray,
    q_macro: np.ndarray,
    correction: np.ndarray,
    mini_tau: np.ndarray,
    window: tuple[float, float],
    weights_norm_max: float,
    steps: int,
    meta: dict,
    coupling: np.ndarray | None = None,
    flange: np.ndarray | None = None,
) -> Metrics:
    """:func:`compute_metrics` from the window's rows alone.

    Args:
        error: true task error e = x_r - x, (T, m) [m].
        q_macro: macro joint positions, (T, n_macro) [rad].
        correction: decoupler output NN, (T, m) [m/s^2].
        mini_tau: mini joint torques as commanded, (T, n_mini) [N m].
        window: ``(start, stop)`` [s].
        weights_norm_max: largest norm of the weights over the whole run.
        steps: steps of the whole run.
        meta: the run's metadata (``wall_time_s``, ``seed``, ``decoupler``).
        coupling: the true coupling, (T, m) [m/s^2], if known.
        flange: the flange position, (T, 3) [m], if known.
    """
    norm = np.linalg.norm(error, axis=1)
    amplitude = 0.5 * (q_macro.max(axis=0) - q_macro.min(axis=0))
    return Metrics(
        rms_error_m=float(np.sqrt(np.mean(norm**2))),
        max_error_m=float(norm.max()),
        rms_error_axis_m=np.sqrt(np.mean(error**2, axis=0)).tolist(),
        mean_error_axis_m=error.mean(axis=0).tolist(),
        window_s=[float(window[0]), float(window[1])],
        macro_amplitude_rad=float(amplitude.max()),
        macro_amplitude_axis_rad=amplitude.tolist(),
        weights_norm_max=float(weights_norm_max),
        correction_rms_m_s2=_rms_norm(correction),
        mini_torque_rms_nm=_rms_norm(mini_tau),
        steps=int(steps),
        wall_time_s=float(meta.get("wall_time_s", float("nan"))),
        seed=meta.get("seed"),
        decoupler=meta.get("decoupler"),
        coupling_rms_m_s2=None if coupling is None else _rms_norm(coupling),
        flange_peak_to_peak_m=None if flange is None else float(_span(flange).max()),
        flange_peak_to_peak_axis_m=None if flange is None else _span(flange).tolist(),
    )


def _span(rows: np.ndarray) -> np.ndarray:
    """Peak-to-peak of each column."""
    return rows.max(axis=0) - rows.min(axis=0)


def _rms_norm(rows: np.ndarray) -> float:
    """RMS of the row norms of a (T, k) array."""
    return float(np.sqrt(np.mean(np.sum(rows * rows, axis=1))))


def reduction_factor(baseline_rms: float, case_rms: float) -> float:
    """RMS(none) / RMS(case): how many times smaller the error is."""
    return float(baseline_rms / case_rms) if case_rms > 0 else float("inf")
