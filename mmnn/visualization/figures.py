"""The paper's figures (Figs. 4-7 analogues) and the reproduction's extras."""

from __future__ import annotations

from pathlib import Path

from . import plots

_TITLES = {
    "paper_a": ("sinusoidal", "Figs. 4-5: macro under a 1 Hz sinusoidal disturbance"),
    "paper_b": ("random", "Figs. 6-7: macro under a random disturbance"),
    "paper_a_realistic": ("sinusoidal, realistic sensor", "A, 10 um / 2 ms / 1 kHz"),
    "paper_b_realistic": ("random, realistic sensor", "B, 10 um / 2 ms / 1 kHz"),
    "paper_a_stress": ("sinusoidal, stress sensor", "A, 50 um / 5 ms / 250 Hz"),
    "paper_b_stress": ("random, stress sensor", "B, 50 um / 5 ms / 250 Hz"),
}
_FIGURE_NUMBERS = {"paper_a": 4, "paper_b": 6}


def paper_figures(results, out_dir: str | Path) -> dict[str, Path]:
    """Write the figures of ``mmnn paper``.

    Args:
        results: :class:`mmnn.experiments.paper.PaperResults`.
        out_dir: output directory.

    Returns:
        Figure paths by key (``fig4`` ... ``fig7``, ``error_<scenario>``,
        ``network_<scenario>``, ``macro_<scenario>``, ``torques_<scenario>``).
    """
    out = Path(out_dir) / "figures"
    paths: dict[str, Path] = {}
    for name, runs in results.runs.items():
        kind, title = _TITLES.get(name, (name, name))
        if name in _FIGURE_NUMBERS:  # the paper's own experiments: Figs. 4-7
            pair = {case: runs[case].log for case in ("none", "rbf") if case in runs}
            for axis, label in enumerate(("x", "y")):
                number = _FIGURE_NUMBERS[name] + axis
                paths[f"fig{number}"] = plots.plot_axis_vs_time(
                    pair,
                    axis,
                    out / f"fig{number}_{label}_{kind}.png",
                    f"end-point {label}, {kind} disturbance, with and without the "
                    "network",
                )
        logs = {case: run.log for case, run in runs.items()}
        window = results.scenarios[name].metrics_window
        paths[f"error_{name}"] = plots.plot_error_norm(
            logs, out / f"error_{name}.png", f"{title}: true error", window
        )
        paths[f"macro_{name}"] = plots.plot_macro_angle(
            logs, out / f"macro_{name}.png", f"{kind} disturbance: macro angle"
        )
        if "rbf" in runs:
            rbf = runs["rbf"]
            paths[f"network_{name}"] = plots.plot_network(
                rbf.log,
                rbf.coupling,
                out / f"network_{name}.png",
                f"{kind} disturbance: weights and network output vs true coupling",
            )
            paths[f"torques_{name}"] = plots.plot_mini_torques(
                rbf.log,
                out / f"torques_{name}.png",
                f"{kind} disturbance: mini torques",
            )
    return paths
