"""Figures of a run and of the paper's reproduction (matplotlib, Agg).

A leaf module: it reads logs and results, and nothing in the core imports
it. Figures use matplotlib's object API (no pyplot state, no display).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..simulation import SimulationLog

#: Line colours per decoupler, fixed so every figure reads the same way.
COLORS = {
    "none": "#d62728",
    "rbf": "#1f77b4",
    "oracle": "#2ca02c",
    "prediction_error": "#9467bd",
    "floor": "#7f7f7f",
}
_MM = 1e3  # [m] -> [mm]


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _finish(fig: Figure, ax, path: Path, ylabel: str, title: str, which="major"):
    """Label a time plot, add its legend and grid, and save it."""
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3, which=which)
    return _save(fig, path)


def case_color(case: str) -> str:
    """The colour of a case (decoupler) in every figure and animation."""
    return COLORS.get(case, "#8c564b")


def plot_axis_vs_time(
    logs: Mapping[str, SimulationLog], axis: int, path: Path, title: str
) -> Path:
    """End-point coordinate ``axis`` vs time for several cases (Figs. 4-7)."""
    fig = Figure(figsize=(7.5, 3.6), layout="constrained")
    ax = fig.add_subplot()
    name = "xyz"[axis]
    for case, log in logs.items():
        ax.plot(log.t, log.x[:, axis], color=case_color(case), lw=1.0, label=case)
    first = next(iter(logs.values()))
    ax.plot(first.t, first.x_ref[:, axis], "k--", lw=0.8, label="reference")
    return _finish(fig, ax, path, f"{name} [m]", title)


def plot_error_norm(
    logs: Mapping[str, SimulationLog], path: Path, title: str, window=None
) -> Path:
    """True end-point error norm on a log scale for several cases."""
    fig = Figure(figsize=(7.5, 3.6), layout="constrained")
    ax = fig.add_subplot()
    for case, log in logs.items():
        err = np.maximum(log.error_norm, 1e-12)
        ax.semilogy(
            log.t,
            err * _MM,
            color=case_color(case),
            lw=0.8,
            label=case,
            zorder=1 if case == "floor" else 2,  # the floor is the backdrop
        )
    if window is not None:
        ax.axvspan(*window, color="0.9", zorder=0, label="metrics window")
    return _finish(fig, ax, path, "|x_r - x| [mm]", title, which="both")


def plot_macro_angle(logs: Mapping[str, SimulationLog], path: Path, title: str) -> Path:
    """The macro joint angles vs time."""
    fig = Figure(figsize=(7.5, 3.2), layout="constrained")
    ax = fig.add_subplot()
    for case, log in logs.items():
        for j in range(log.n_macro):
            label = case if log.n_macro == 1 else f"{case}: {log.joint_names[j]}"
            ax.plot(log.t, log.q[:, j], color=case_color(case), lw=0.8, label=label)
    return _finish(fig, ax, path, "macro angle [rad]", title)


def plot_mini_torques(log: SimulationLog, path: Path, title: str) -> Path:
    """The mini's joint torques vs time."""
    fig = Figure(figsize=(7.5, 3.2), layout="constrained")
    ax = fig.add_subplot()
    for j in range(log.n_macro, len(log.joint_names)):
        ax.plot(log.t, log.tau[:, j], lw=0.8, label=log.joint_names[j])
    return _finish(fig, ax, path, "torque [N m]", title)


def plot_network(
    log: SimulationLog, coupling: np.ndarray | None, path: Path, title: str
) -> Path:
    """Weight norms, and the network output against the true coupling."""
    fig = Figure(figsize=(7.5, 5.6), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    for k, axis in enumerate(log.task_axes):
        top.plot(log.t, log.weights_norm[:, k], lw=0.8, label=f"|w_{axis}|")
    top.set_ylabel("weight norm")
    top.set_title(title)
    top.legend(loc="upper left", fontsize=8)
    top.grid(alpha=0.3)
    for k, axis in enumerate(log.task_axes):
        line = bottom.plot(log.t, log.correction[:, k], lw=0.8, label=f"NN_{axis}")
        if coupling is not None:
            bottom.plot(
                log.t,
                coupling[:, k],
                "--",
                lw=0.8,
                color=line[0].get_color(),
                alpha=0.7,
                label=f"true coupling r_{axis}",
            )
    bottom.set_xlabel("time [s]")
    bottom.set_ylabel("[m/s^2]")
    bottom.legend(loc="upper left", fontsize=8, ncol=2)
    bottom.grid(alpha=0.3)
    return _save(fig, path)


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
        plot_axis_vs_time(logs, k, out / f"{axis}_vs_time.png", f"end-point {axis}")
        for k, axis in enumerate(log.task_axes)
    ]
    paths.append(
        plot_error_norm(logs, out / "error_norm.png", "true end-point error", window)
    )
    paths.append(plot_macro_angle(logs, out / "macro_angle.png", "macro joint angle"))
    paths.append(
        plot_mini_torques(log, out / "mini_torques.png", f"mini torques ({case})")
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
    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    for case, values in attenuation.items():
        ax.loglog(frequencies, values, "o-", color=case_color(case), ms=3, label=case)
    ax.axhline(1.0, color="k", lw=0.6)
    ax.set_xlabel("disturbance frequency [Hz]")
    ax.set_ylabel("RMS(none) / RMS(case)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    return _save(fig, path)
