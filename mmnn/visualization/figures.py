"""The paper's figures (Figs. 4-7 analogues) and the reproduction's extras."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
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


def paper_figures(results, out_dir: str | Path) -> dict[str, Path]:
    """Write the figures of ``mmnn paper`` (each as PNG and SVG), here.

    ``mmnn paper`` draws the same files on its cluster while it runs
    (:func:`scenario_drawings`).

    Args:
        results: :class:`mmnn.experiments.paper.PaperResults`.
        out_dir: output directory.

    Returns:
        PNG paths by key (``fig4`` ... ``fig7``, ``error_<scenario>``,
        ``network_<scenario>``, ``macro_<scenario>``, ``torques_<scenario>``).
    """
    out = Path(out_dir) / "figures"
    paths: dict[str, Path] = {}
    for name, runs in results.runs.items():
        window = results.scenarios[name].metrics_window
        paths.update(scenario_figures((name, runs, window, out)))
    return paths


def scenario_drawings(out_dir: str | Path) -> tuple[Callable, ...]:
    """``run_paper``'s ``after``: one function per figure of a scenario.

    Each is ``f(scenario, runs) -> {key: png path}``, drawn on the cluster
    as soon as the scenario's runs are done, as its own task (so that the
    last scenario's figures are shared by the workers too); together they
    write the same files as :func:`paper_figures`.

    Args:
        out_dir: output directory (the figures go to its ``figures/``).
    """
    return tuple(partial(draw_part, part, out_dir) for part in FIGURE_PARTS)


def draw_part(part: Callable, out_dir: str | Path, scenario, runs) -> dict[str, Path]:
    """One part of a scenario's figures (see :data:`FIGURE_PARTS`).

    Args:
        part: one of :data:`FIGURE_PARTS`.
        out_dir: output directory (the figures go to its ``figures/``).
        scenario: the scenario (:class:`mmnn.experiments.Scenario`).
        runs: its completed runs by case.
    """
    job = (scenario.name, runs, scenario.metrics_window, Path(out_dir) / "figures")
    return part(job)


def scenario_figures(job) -> dict[str, Path]:
    """One scenario's figures of :func:`paper_figures`.

    Args:
        job: ``(name, runs, metrics_window, figures_dir)``: the scenario's
            name, its completed runs by case, its metrics window [s] and
            where the figures go.
    """
    paths: dict[str, Path] = {}
    for part in FIGURE_PARTS:
        paths.update(part(job))
    return paths


def _paper_axes(job) -> dict[str, Path]:
    """Figs. 4-7: the ideal scenarios' x and y deviation, none and RBF."""
    name, runs, _, out = job
    kind, _ = scenario_title(name)
    experiment, variant = scenario_variant(name)
    paths: dict[str, Path] = {}
    if variant == "ideal" and experiment in _FIGURE_NUMBERS:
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
    return paths


def _error(job) -> dict[str, Path]:
    """Every case's true end-point error."""
    name, runs, window, out = job
    logs = {case: run.log for case, run in runs.items()}
    title = scenario_title(name)[1]
    path = plots.plot_error_norm(
        logs, out / f"error_{name}.png", f"{title}: true error", window
    )
    return {f"error_{name}": path}


def _macro(job) -> dict[str, Path]:
    """Every case's macro angle."""
    name, runs, _, out = job
    logs = {case: run.log for case, run in runs.items()}
    title = scenario_title(name)[1]
    path = plots.plot_macro_angle(
        logs, out / f"macro_{name}.png", f"{title}: macro angle"
    )
    return {f"macro_{name}": path}


def _network(job) -> dict[str, Path]:
    """The paper's RBF: its weights and output against the true coupling."""
    name, runs, _, out = job
    if "rbf" not in runs:
        return {}
    rbf, title = runs["rbf"], scenario_title(name)[1]
    path = plots.plot_network(
        rbf.log,
        rbf.coupling,
        out / f"network_{name}.png",
        f"{title}: paper's RBF, weights and output vs true coupling",
    )
    return {f"network_{name}": path}


def _torques(job) -> dict[str, Path]:
    """The paper's RBF: the mini's joint torques."""
    name, runs, _, out = job
    if "rbf" not in runs:
        return {}
    title = scenario_title(name)[1]
    path = plots.plot_mini_torques(
        runs["rbf"].log,
        out / f"torques_{name}.png",
        f"{title}: mini torques, paper's RBF",
    )
    return {f"torques_{name}": path}


#: A scenario's figures, part by part, in the order of their keys.
FIGURE_PARTS = (_paper_axes, _error, _macro, _network, _torques)
