"""Figures of the two studies of what the network learns (matplotlib, Agg).

:func:`plot_learning_curves` draws the RMS error per time window of several
decouplers; :func:`plot_gain_sweep` the RMS error against the adaptation gain
under several sensor conditions, measured and predicted. Both use the object
API (no pyplot state) and take plain numbers, not runs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .files import FIGURE_DPI, save_figure

_UM = 1e6  # [m] -> [µm]

#: Line colours by curve name, shared by the two figures.
STUDY_COLORS = {
    "none": "#d62728",
    "rbf": "#1f77b4",
    "single_unit": "#ff7f0e",
    "prediction": "#000000",
    "prediction_error": "#9467bd",
    "realistic": "#1f77b4",
    "noise_only": "#2ca02c",
    "latency_only": "#ff7f0e",
    "estimator_only": "#8c564b",
    "ideal": "#7f7f7f",
    "stress": "#17becf",
    "stress_no_noise": "#e377c2",
}
_MARKERS = "osd^v<>ph"


def _save(fig: Figure, path: Path, dpi: int) -> Path:
    return save_figure(fig, Path(path), dpi)


def plot_learning_curves(
    panels: Mapping[str, Mapping[str, tuple[Sequence[float], Sequence[float]]]],
    path: Path,
    title: str,
    dpi: int = FIGURE_DPI,
) -> Path:
    """RMS true error per time window, one panel per case, log scale.

    Args:
        panels: ``panels[panel_title][curve] = (window_mid_times [s],
            rms [m])``; a curve named ``prediction`` is drawn dashed.
        path: output PNG (an SVG of the same stem is written beside it).
        title: figure title.
        dpi: the PNG's resolution [dots per inch].
    """
    n = len(panels)
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    fig = Figure(figsize=(4.6 * cols, 3.0 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax, (name, curves) in zip(axes, panels.items(), strict=False):
        for curve, (t, rms) in curves.items():
            style = "--" if curve == "prediction" else "-"
            ax.semilogy(
                t,
                np.asarray(rms) * _UM,
                style,
                marker="" if curve == "prediction" else ".",
                ms=3,
                lw=1.0,
                color=STUDY_COLORS.get(curve, "#17becf"),
                label=curve.replace("_", " "),
            )
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("RMS |e| per window [µm]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="upper right")
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path, dpi)


def plot_gain_sweep(
    panels: Mapping[str, Mapping[str, Mapping[str, Sequence[float]]]],
    path: Path,
    title: str,
    baselines: Mapping[str, Mapping[str, float]] | None = None,
    markers: Mapping[str, Sequence[float]] | None = None,
    dpi: int = FIGURE_DPI,
) -> Path:
    """RMS true error vs adaptation gain, log-log, one panel per experiment.

    Args:
        panels: ``panels[panel][condition]`` with keys ``gain``, ``rms``
            (measured; NaN where the run diverged) and optionally
            ``predicted`` (NaN where the linear loop is unstable).
        path: output PNG (an SVG of the same stem is written beside it).
        title: figure title.
        baselines: ``baselines[panel][condition]``: RMS without decoupler,
            drawn as a dotted horizontal line.
        markers: ``markers[panel]``: gains to mark with vertical lines (the
            scenario files' choices).
        dpi: the PNG's resolution [dots per inch].
    """
    n = len(panels)
    fig = Figure(figsize=(5.0 * n, 4.0), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, n, squeeze=False)).ravel()
    for ax, (name, conditions) in zip(axes, panels.items(), strict=True):
        for i, (condition, data) in enumerate(conditions.items()):
            color = STUDY_COLORS.get(condition, "#bcbd22")
            gain = np.asarray(data["gain"], dtype=float)
            rms = np.asarray(data["rms"], dtype=float)
            ax.loglog(
                gain,
                rms * _UM,
                "-",
                marker=_MARKERS[i % len(_MARKERS)],
                ms=3.5,
                mfc="none",
                lw=0.9,
                color=color,
                label=condition.replace("_", " "),
            )
            if "predicted" in data:
                pred = np.asarray(data["predicted"], dtype=float)
                ax.loglog(gain, pred * _UM, "--", lw=0.9, color=color)
            if baselines and condition in baselines.get(name, {}):
                ax.axhline(
                    baselines[name][condition] * _UM, ls=":", lw=0.8, color=color
                )
        for gain in (markers or {}).get(name, ()):
            ax.axvline(gain, color="0.6", lw=0.6)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("adaptation gain Gamma [1/s^2]")
        ax.set_ylabel("RMS |e| [µm]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(title, fontsize=10)
    return _save(fig, path, dpi)
