"""Figures of merit of a run, always on the *true* end-point error."""

from __future__ import annotations

import numpy as np

from ..simulation import SimulationLog


def compute_metrics(log: SimulationLog, window: tuple[float, float]) -> dict:
    """Error, macro motion and network statistics over the metrics window.

    Args:
        log: a run's log.
        window: ``(start, stop)`` [s].

    Returns:
        A JSON-serialisable dict: ``rms_error_m`` (RMS of the error norm),
        ``max_error_m``, per-axis ``rms_error_axis_m``, ``mean_error_axis_m``,
        ``window_s``, ``macro_amplitude_rad`` (half the peak-to-peak of each
        macro joint; the largest), ``macro_amplitude_axis_rad``,
        ``weights_norm_max`` (largest Frobenius norm of the weights over the
        whole run), ``steps``, ``wall_time_s``, ``seed``.
    """
    mask = log.window(*window)
    if not np.any(mask):
        raise ValueError(f"metrics window {window} holds no step of the run")
    error = log.error[mask]
    norm = np.linalg.norm(error, axis=1)
    macro = log.q[mask, : log.n_macro]
    amplitude = 0.5 * (macro.max(axis=0) - macro.min(axis=0))
    weights_norm = (
        np.linalg.norm(log.weights_norm, axis=1) if log.steps else np.zeros(0)
    )
    return {
        "rms_error_m": float(np.sqrt(np.mean(norm**2))),
        "max_error_m": float(norm.max()),
        "rms_error_axis_m": np.sqrt(np.mean(error**2, axis=0)).tolist(),
        "mean_error_axis_m": error.mean(axis=0).tolist(),
        "window_s": [float(window[0]), float(window[1])],
        "macro_amplitude_rad": float(amplitude.max()),
        "macro_amplitude_axis_rad": amplitude.tolist(),
        "weights_norm_max": float(weights_norm.max()) if weights_norm.size else 0.0,
        "steps": int(log.steps),
        "wall_time_s": float(log.meta.get("wall_time_s", float("nan"))),
        "seed": log.meta.get("seed"),
    }


def reduction_factor(baseline_rms: float, case_rms: float) -> float:
    """RMS(none) / RMS(case): how many times smaller the error is."""
    return float(baseline_rms / case_rms) if case_rms > 0 else float("inf")
