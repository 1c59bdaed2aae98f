"""The paper's figures (Figs. 4-7 analogues) and the reproduction's extras."""

from __future__ import annotations

from pathlib import Path

from ..experiments.tables import scenario_variant, variant_label
from . import plots

#: The disturbance of each experiment.
DISTURBANCES = {"A": "sinusoidal", "B": "random"}
#: The paper's figure number of each experiment's x axis (y is the next).
_FIGURE_NUMBERS = {"A": 4, "B": 6}


def scenario_title(name: str) -> tuple[str, str]:
    """``(disturbance, title)`` of a scenario, from its name.

    ``paper_b_robust`` gives ``("random", "B, robust: model error, payload,
    friction")``; a name outside the paper's pattern is its own title.
    """
    experiment, variant = scenario_variant(name)
    if experiment is None:
        return name, name
    kind = DISTURBANCES.get(experiment, experiment)
    return kind, f"{experiment} ({kind}), {variant_label(variant)}"


def paper_figures(
    results, out_dir: str | Path, workers: int | None = 1
) -> dict[str, Path]:
    """Write the figures of ``mmnn paper`` (each as PNG and SVG).

    Args:
        results: :class:`mmnn.experiments.paper.PaperResults`.
        out_dir: output directory.
        workers: processes the scenarios' figures are drawn on, each
            scenario's on one (1: here, one after another; None: the core
            count; :func:`mmnn.studies.parallel.map_runs`); the same files
            either way.

    Returns:
        PNG paths by key (``fig4`` ... ``fig7``, ``error_<scenario>``,
        ``network_<scenario>``, ``macro_<scenario>``, ``torques_<scenario>``).
    """
    from ..studies.parallel import map_runs

    out = Path(out_dir) / "figures"
    jobs = [
        (name, runs, results.scenarios[name].metrics_window, out)
        for name, runs in results.runs.items()
    ]
    paths: dict[str, Path] = {}
    for drawn in map_runs(scenario_figures, jobs, workers):
        paths.update(drawn)
    return paths


def scenario_figures(job) -> dict[str, Path]:
    """One scenario's figures of :func:`paper_figures`.

    Args:
        job: ``(name, runs, metrics_window, figures_dir)``: the scenario's
            name, its completed runs by case, its metrics window [s] and
            where the figures go.
    """
    name, runs, window, out = job
    paths: dict[str, Path] = {}
    kind, title = scenario_title(name)
    experiment, variant = scenario_variant(name)
    if variant == "ideal" and experiment in _FIGURE_NUMBERS:  # Figs. 4-7
        pair = {case: runs[case].log for case in ("none", "rbf") if case in runs}
        for axis, label in enumerate(("x", "y")):
            number = _FIGURE_NUMBERS[experiment] + axis
            paths[f"fig{number}"] = plots.plot_axis_vs_time(
                pair,
                axis,
                out / f"fig{number}_{label}_{kind}.png",
                f"Fig. {number}: end-point {label} deviation, {kind} "
                "disturbance, with and without the network",
            )
    logs = {case: run.log for case, run in runs.items()}
    paths[f"error_{name}"] = plots.plot_error_norm(
        logs, out / f"error_{name}.png", f"{title}: true error", window
    )
    paths[f"macro_{name}"] = plots.plot_macro_angle(
        logs, out / f"macro_{name}.png", f"{title}: macro angle"
    )
    if "rbf" in runs:
        rbf = runs["rbf"]
        paths[f"network_{name}"] = plots.plot_network(
            rbf.log,
            rbf.coupling,
            out / f"network_{name}.png",
            f"{title}: paper's RBF, weights and output vs true coupling",
        )
        paths[f"torques_{name}"] = plots.plot_mini_torques(
            rbf.log,
            out / f"torques_{name}.png",
            f"{title}: mini torques, paper's RBF",
        )
    return paths
