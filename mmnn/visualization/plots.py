"""Figures of a run and of the paper's reproduction (matplotlib, Agg).

A leaf module: it reads logs and results, and nothing in the core imports
it. Figures use matplotlib's object API (no pyplot state, no display); each
is written as PNG (200 dpi) and SVG of the same stem, atomically
(:func:`~mmnn.visualization.files.save_figure`).

Conventions: errors and end-point deviations in micrometres; each case
named as in the tables (:data:`~mmnn.experiments.tables.CASE_LABELS`) with
its own colour, line style and marker, so curves that overlap stay
distinguishable (and readable in greyscale); the curve with the largest
values is drawn first, under the others; legends sit outside the axes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..experiments.tables import CASE_LABELS
from ..simulation import SimulationLog
from .files import save_figure
from .ticks import plain_log_axis

#: Line colours per decoupler, fixed so every figure reads the same way.
COLORS = {
    "none": "#d62728",
    "rbf": "#1f77b4",
    "prediction_error": "#9467bd",
    "dob": "#ff7f0e",
    "tde": "#17becf",
    "eso": "#bcbd22",
    "feedforward": "#e377c2",
    "oracle": "#2ca02c",
    "floor": "#7f7f7f",
}
#: Line style and marker per decoupler.
STYLES = {
    "none": ("-", "o"),
    "rbf": ("-", "s"),
    "prediction_error": ("-", "D"),
    "dob": ("--", "^"),
    "tde": ("-.", "v"),
    "eso": (":", "<"),
    "feedforward": ((0, (5, 1, 1, 1)), ">"),
    "oracle": ("--", "P"),
    "floor": (":", "X"),
}
_UM = 1e6  # [m] -> [um]
_MARKS = 12  # markers per curve, staggered between curves
_TITLE_SIZE = 10  # [pt]: a scenario's long title fits a 7.5 in figure
_BINS = 2000  # time bins of a drawn series (see envelope)


def envelope(t: np.ndarray, y: np.ndarray, bins: int = _BINS):
    """A long series as drawn: each of ``bins`` time bins by its min and max.

    A line through each bin's lowest and highest sample, in time order,
    covers the same pixels as the full series when a bin is no wider than a
    pixel column (a 7.5 in figure at 200 dpi has some 1500); series of at
    most ``2 bins`` samples are returned as they are.

    Returns:
        ``(t, y)`` of at most ``2 bins`` samples.
    """
    t, y = np.asarray(t), np.asarray(y)
    if y.size <= 2 * bins:
        return t, y
    edges = np.linspace(0, y.size, bins + 1).astype(int)  # >= 2 samples each
    sample_bin = np.repeat(np.arange(bins), np.diff(edges))
    order = np.lexsort((y, sample_bin))  # by bin, then by value
    low, high = order[edges[:-1]], order[edges[1:] - 1]
    index = np.unique(np.concatenate([low, high]))  # in time order
    return t[index], y[index]


def case_color(case: str) -> str:
    """The colour of a case (decoupler) in every figure and animation."""
    return COLORS.get(case, "#8c564b")


def case_label(case: str) -> str:
    """The name of a case in legends (as in the tables)."""
    return CASE_LABELS.get(case, case)


def _style(case: str, index: int, count: int, samples: int) -> dict:
    """Line keywords of a case: colour, dashes, a few markers offset per curve.

    Markers are spaced by sample (equal steps in time), not by the line's
    length, which a noisy series makes huge.
    """
    linestyle, marker = STYLES.get(case, ("-", "."))
    step = max(1, samples // _MARKS)
    start = int((index + 0.5) / max(count, 1) * step)
    return {
        "color": case_color(case),
        "linestyle": linestyle,
        "marker": marker,
        "markevery": (min(start, max(samples - 1, 0)), step),
        "markersize": 3.5,
        "label": case_label(case),
    }


def _curve(ax, t, y, case: str, index: int, count: int, **keywords):
    """Draw one case's series (through :func:`envelope`) in its style."""
    t, y = envelope(t, y)
    style = _style(case, index, count, y.size)
    style.update(keywords)
    return ax.plot(t, y, **style)


def _order(curves: Mapping[str, np.ndarray]) -> dict[str, int]:
    """Drawing order: the curve with the largest values first (lowest z)."""
    size = {
        k: float(np.nanmax(np.abs(v))) if v.size else 0.0 for k, v in curves.items()
    }
    ranked = sorted(curves, key=lambda k: -size[k])
    return {case: 2 + rank for rank, case in enumerate(ranked)}


def legend_below(fig: Figure, ax, columns: int = 3) -> None:
    """One legend under the axes (constrained layout makes room for it)."""
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(
        handles,
        labels,
        loc="outside lower center",
        ncols=min(columns, max(len(labels), 1)),
        fontsize=8,
        frameon=False,
    )


def _finish(fig: Figure, ax, path: Path, ylabel: str, title: str, which="major"):
    """Label a time plot, add its legend and grid, and save it."""
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=_TITLE_SIZE)
    ax.grid(alpha=0.3, which=which)
    legend_below(fig, ax)
    return save_figure(fig, path)


def deviation_figure(
    logs: Mapping[str, SimulationLog], axis: int, title: str
) -> Figure:
    """End-point deviation from the reference along ``axis`` [um], per case.

    The curve of each case is :math:`x - x_r` on that axis. When the cases
    with a decoupler stay within a twentieth of the largest deviation, a
    second panel shows them alone, at their own scale.
    """
    name = "xyz"[axis]
    deviation = {
        c: (log.x[:, axis] - log.x_ref[:, axis]) * _UM for c, log in logs.items()
    }
    order = _order(deviation)
    decoupled = {c: d for c, d in deviation.items() if c != "none"}
    largest = max((np.abs(d).max() for d in deviation.values() if d.size), default=0)
    small = max((np.abs(d).max() for d in decoupled.values() if d.size), default=0)
    zoom = "none" in deviation and decoupled and small < largest / 20
    fig = Figure(figsize=(7.5, 5.2 if zoom else 3.8), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True) if zoom else [fig.add_subplot()]
    panels = [(axes[0], deviation)] + ([(axes[1], decoupled)] if zoom else [])
    for ax, curves in panels:
        for i, (case, values) in enumerate(curves.items()):
            _curve(
                ax,
                logs[case].t,
                values,
                case,
                i,
                len(curves),
                lw=0.9,
                zorder=order[case],
            )
        ax.axhline(0.0, color="k", lw=0.6, zorder=1)
        ax.set_ylabel(f"{name} - {name}_r [µm]")
        ax.grid(alpha=0.3)
    axes[0].set_title(title, fontsize=_TITLE_SIZE)
    if zoom:
        axes[1].set_title("with decoupler, at its own scale", fontsize=9)
    axes[-1].set_xlabel("time [s]")
    legend_below(fig, axes[0])
    return fig


def plot_axis_vs_time(
    logs: Mapping[str, SimulationLog], axis: int, path: Path, title: str
) -> Path:
    """End-point deviation along ``axis`` vs time, several cases (Figs. 4-7)."""
    return save_figure(deviation_figure(logs, axis, title), path)


#: Most curves on one axes: beyond it a figure gets small multiples.
CURVES_PER_AXES = 4


def panels_of(cases: Sequence[str], per_axes: int = CURVES_PER_AXES) -> list[list]:
    """Cases split into panels of at most ``per_axes`` curves, in their order.

    ``none``, the reference every reduction is measured against, is in every
    panel (and counts toward its curves); the others fill the panels in turn.

    Raises:
        ValueError: ``per_axes`` leaves no room beside ``none``.
    """
    cases = list(cases)
    if len(cases) <= per_axes:
        return [cases]
    shared = ["none"] if "none" in cases else []
    room = per_axes - len(shared)
    if room < 1:
        raise ValueError(f"per_axes = {per_axes}: no room for a case beside none")
    rest = [c for c in cases if c not in shared]
    return [shared + rest[i : i + room] for i in range(0, len(rest), room)]


def plot_error_norm(
    logs: Mapping[str, SimulationLog], path: Path, title: str, window=None
) -> Path:
    """True end-point error norm [um] on a log scale for several cases.

    At most :data:`CURVES_PER_AXES` curves share an axes: more cases are
    drawn as small multiples (:func:`panels_of`) on a shared, log y axis.
    """
    errors = {c: np.maximum(log.error_norm, 1e-12) * _UM for c, log in logs.items()}
    order = _order(errors)
    panels = panels_of(list(errors))
    height = 4.2 if len(panels) == 1 else 1.0 + 2.1 * len(panels)
    fig = Figure(figsize=(7.5, height), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True, sharey=True))
    # the start (error exactly 0) would stretch the axis down to the clip value
    low = [np.percentile(e[e > 1e-6], 1) for e in errors.values() if np.any(e > 1e-6)]
    for ax, cases in zip(axes, panels, strict=True):
        ax.set_yscale("log")
        for i, case in enumerate(cases):
            err = errors[case]
            _curve(
                ax, logs[case].t, err, case, i, len(cases), lw=0.8, zorder=order[case]
            )
        if window is not None:
            ax.axvspan(*window, color="0.92", zorder=0, label="metrics window")
        if low:
            ax.set_ylim(bottom=0.3 * min(low))
        ax.grid(alpha=0.3, which="both")
        ax.set_ylabel("|x - x_r| [µm]")
        if len(panels) > 1:
            ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    if len(panels) == 1:
        return _finish(fig, axes[0], path, "|x - x_r| [µm]", title, which="both")
    axes[0].set_title(title, fontsize=_TITLE_SIZE)
    axes[-1].set_xlabel("time [s]")
    return save_figure(fig, path)


def plot_macro_angle(logs: Mapping[str, SimulationLog], path: Path, title: str) -> Path:
    """The macro joint angles vs time."""
    fig = Figure(figsize=(7.5, 3.8), layout="constrained")
    ax = fig.add_subplot()
    count = sum(log.n_macro for log in logs.values())
    i = 0
    for case, log in logs.items():
        for j in range(log.n_macro):
            label = case_label(case)
            if log.n_macro > 1:
                label = f"{label}: {log.joint_names[j]}"
            _curve(ax, log.t, log.q[:, j], case, i, count, lw=0.8, label=label)
            i += 1
    return _finish(fig, ax, path, "macro angle [rad]", title)


def plot_mini_torques(log: SimulationLog, path: Path, title: str) -> Path:
    """The mini's joint torques vs time."""
    fig = Figure(figsize=(7.5, 3.4), layout="constrained")
    ax = fig.add_subplot()
    styles = ("-", "--", "-.", ":")
    for k, j in enumerate(range(log.n_macro, len(log.joint_names))):
        ax.plot(
            *envelope(log.t, log.tau[:, j]),
            lw=0.8,
            linestyle=styles[k % len(styles)],
            label=log.joint_names[j],
        )
    return _finish(fig, ax, path, "torque [N m]", title)


def plot_network(
    log: SimulationLog, coupling: np.ndarray | None, path: Path, title: str
) -> Path:
    """Weight norms, and the network output against the true coupling."""
    fig = Figure(figsize=(7.5, 5.6), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    for k, axis in enumerate(log.task_axes):
        top.plot(*envelope(log.t, log.weights_norm[:, k]), lw=0.8, label=f"|w_{axis}|")
    top.set_ylabel("weight norm")
    fig.suptitle(title, fontsize=_TITLE_SIZE)
    top.grid(alpha=0.3)
    for k, axis in enumerate(log.task_axes):
        if coupling is not None:  # the truth under the estimate
            bottom.plot(
                *envelope(log.t, coupling[:, k]),
                "--",
                lw=1.4,
                color=f"C{k}",
                alpha=0.5,
                zorder=2,
                label=f"true coupling r_{axis}",
            )
        bottom.plot(
            *envelope(log.t, log.correction[:, k]),
            lw=0.7,
            color=f"C{k}",
            zorder=3,
            label=f"correction_{axis}",
        )
    bottom.set_xlabel("time [s]")
    bottom.set_ylabel("[m/s^2]")
    bottom.grid(alpha=0.3)
    for ax in (top, bottom):
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return save_figure(fig, path)


def plot_run(
    log: SimulationLog,
    out_dir: str | Path,
    baseline: SimulationLog | None = None,
    coupling: np.ndarray | None = None,
    case: str = "run",
    window=None,
) -> list[Path]:
    """The figures of one ``mmnn run``: coordinates, error, macro, torques, network."""
    out = Path(out_dir)
    logs = {"none": baseline} if baseline is not None else {}
    logs[case] = log
    paths = [
        plot_axis_vs_time(
            logs,
            k,
            out / f"{axis}_vs_time.png",
            f"end-point {axis}: deviation from the reference",
        )
        for k, axis in enumerate(log.task_axes)
    ]
    paths.append(
        plot_error_norm(logs, out / "error_norm.png", "true end-point error", window)
    )
    paths.append(plot_macro_angle(logs, out / "macro_angle.png", "macro joint angle"))
    paths.append(
        plot_mini_torques(
            log, out / "mini_torques.png", f"mini torques ({case_label(case)})"
        )
    )
    if log.weights is not None:
        paths.append(
            plot_network(log, coupling, out / "network.png", "decoupler network")
        )
    return paths


def plot_attenuation(
    frequencies: Sequence[float],
    attenuation: Mapping[str, Sequence[float]],
    path: Path,
    title: str,
) -> Path:
    """RMS(none) / RMS(case) vs disturbance frequency, log-log."""
    fig = Figure(figsize=(7.0, 4.6), layout="constrained")
    ax = fig.add_subplot()
    for i, (case, values) in enumerate(attenuation.items()):
        style = _style(case, i, len(attenuation), len(values))
        style.update(markevery=None, markersize=4)  # every point is a measurement
        ax.loglog(frequencies, values, **style)
    plain_log_axis(ax.xaxis)
    plain_log_axis(ax.yaxis)
    ax.axhline(1.0, color="k", lw=0.6)
    ax.set_xlabel("disturbance frequency [Hz]")
    ax.set_ylabel("RMS(none) / RMS(case)")
    ax.set_title(title, fontsize=_TITLE_SIZE)
    ax.grid(alpha=0.3, which="both")
    legend_below(fig, ax)
    return save_figure(fig, path)
