"""Figures of a study (matplotlib, Agg): reduction along each grid axis, spreads.

:func:`plot_reduction_along_axes` draws, for each grid axis, the median
reduction RMS(none)/RMS(run) of each decoupler with its 5-95 % band over
the runs at each value; :func:`plot_distributions` the distribution of the
RMS error and of the reduction per decoupler over every run. Both take
plain numbers (:mod:`mmnn.studies.summary`), not runs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from ..studies.labels import parameter_label
from ..studies.summary import Spread
from .figures import scenario_title
from .files import FIGURE_DPI, save_figure
from .plots import STYLES, case_color, case_label, legend_below
from .ticks import plain_log_axis, plain_number

_UM = 1e6  # [m] -> [um]
_TITLE_SIZE = 10  # [pt], as the paper's figures


def _numeric(values: Sequence) -> bool:
    return bool(values) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
    )


def plot_reduction_along_axes(
    axes: Mapping[str, tuple[Sequence, Mapping[str, Sequence[Spread]]]],
    path: Path,
    title: str,
    dpi: int = FIGURE_DPI,
) -> Path:
    """Median reduction and its 5-95 % band vs each grid axis, per decoupler.

    Each axis is labelled by its display name and unit
    (:func:`~mmnn.studies.labels.parameter_label`), its values shown in that
    unit; numeric values are placed by value (on a log scale when they are
    positive and span a factor of 4 or more), ticked at the grid's values
    as plain numbers; other values side by side.

    Args:
        axes: ``axes[path] = (values, {decoupler: [Spread per value]})``.
        path: output PNG (its SVG, PDF and data beside it).
        title: figure title.
        dpi: the PNG's resolution [dots per inch].
    """
    n = len(axes)
    fig = Figure(figsize=(max(6.5, 4.2 * n), 4.0), layout="constrained")
    panels = np.atleast_1d(fig.subplots(1, n, squeeze=False, sharey=True)).ravel()
    for ax, (axis, (values, spreads)) in zip(panels, axes.items(), strict=True):
        label = parameter_label(axis)
        numeric = _numeric(values)
        if numeric:
            x = np.array(values, dtype=float) * label.scale
        else:
            x = np.arange(len(values), dtype=float)
        for i, (decoupler, series) in enumerate(spreads.items()):
            median = np.array([s.p50 for s in series])
            if np.all(np.isnan(median)):
                continue
            color = case_color(decoupler)
            linestyle, marker = STYLES.get(decoupler, ("-", "o"))
            ax.plot(
                x,
                median,
                linestyle=linestyle,
                marker=marker,
                ms=4,
                lw=1.0,
                color=color,
                label=case_label(decoupler),
                zorder=3 + i,
            )
            ax.fill_between(
                x,
                [s.p5 for s in series],
                [s.p95 for s in series],
                color=color,
                alpha=0.15,
                lw=0,
                zorder=2,
            )
        if numeric:
            if np.all(x > 0) and x.max() >= 4 * x.min():
                ax.set_xscale("log")
            ticks = np.unique(x)  # the grid's values, and only those
            ax.set_xticks(ticks, [plain_number(v) for v in ticks])
            ax.xaxis.set_minor_formatter(NullFormatter())
        else:
            ax.set_xticks(x, [str(v) for v in values], rotation=20, fontsize=7)
        ax.set_yscale("log")
        plain_log_axis(ax.yaxis)
        ax.set_xlabel(label.axis)
        ax.grid(alpha=0.3, which="both")
    panels[0].set_ylabel("RMS(none) / RMS(run)")
    fig.suptitle(title, fontsize=_TITLE_SIZE)
    legend_below(fig, panels[0])
    return save_figure(fig, path, dpi)


def plot_distributions(
    samples: Mapping[str, Mapping[str, Sequence[float]]],
    path: Path,
    title: str,
    dpi: int = FIGURE_DPI,
) -> Path:
    """RMS error and reduction per decoupler: boxes at 5/25/50/75/95 %, every run.

    Args:
        samples: ``samples[decoupler]`` with ``rms_error_m`` [m] and
            ``reduction_factor`` values (diverged runs left out).
        path: output PNG (its SVG, PDF and data beside it).
        title: figure title.
        dpi: the PNG's resolution [dots per inch].
    """
    names = list(samples)
    fig = Figure(figsize=(max(6.5, 1.1 * len(names) + 2.5), 6.4), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    rng = np.random.default_rng(0)  # jitter of the dots only
    for ax, key, scale, label in (
        (top, "rms_error_m", _UM, "RMS |x - x_r| [µm]"),
        (bottom, "reduction_factor", 1.0, "RMS(none) / RMS(run)"),
    ):
        data = [
            np.array([v for v in samples[n].get(key, ()) if v is not None], float)
            * scale
            for n in names
        ]
        data = [d[np.isfinite(d) & (d > 0)] for d in data]
        shown = [i for i, d in enumerate(data) if d.size]
        if shown:
            ax.boxplot(
                [data[i] for i in shown],
                positions=[i + 1 for i in shown],
                whis=(5, 95),
                showfliers=False,
                widths=0.5,
                medianprops={"color": "k"},
            )
        for i, d in enumerate(data):
            ax.plot(
                i + 1 + rng.uniform(-0.15, 0.15, d.size),
                d,
                linestyle="none",
                marker=STYLES.get(names[i], ("-", "."))[1],
                ms=2.5,
                alpha=0.5,
                color=case_color(names[i]),
                label=case_label(names[i]) if key == "rms_error_m" else "_",
            )
        ax.set_yscale("log")
        plain_log_axis(ax.yaxis)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, which="both", axis="y")
    bottom.set_xticks(
        range(1, len(names) + 1),
        [case_label(n) for n in names],
        rotation=20,
        ha="right",
        fontsize=8,
    )
    fig.suptitle(title, fontsize=_TITLE_SIZE)
    return save_figure(fig, path, dpi)


def study_figures(table, study, out_dir: Path) -> dict[str, Path]:
    """A study's figures in ``out_dir/figures``: what its grid and samples show.

    Args:
        table: the results (:func:`mmnn.study`).
        study: the :class:`~mmnn.studies.Study`.
        out_dir: the study's directory.

    Returns:
        ``{"axes": ..., "distributions": ...}``, the figures made (``axes``
        only with a grid).
    """
    from ..studies.summary import along_axis

    figures_dir = Path(out_dir) / "figures"
    name = study.scenario.name
    out = {}
    cases = [d for d in study.decouplers if d != "none"]
    if study.grid and cases and "none" in study.decouplers:
        axes = {
            axis: (list(values), along_axis(table, axis, values, cases))
            for axis, values in study.grid.items()
        }
        out["axes"] = plot_reduction_along_axes(
            axes,
            figures_dir / "reduction_along_axes.png",
            f"{scenario_title(name)[1]}: reduction, median and 5-95 % "
            f"({study.samples} sample{'s' * (study.samples != 1)} a point)",
        )
    rows = table.select(
        ["decoupler", "rms_error_m", "reduction_factor", "diverged"]
    ).to_pylist()
    samples = {
        d: {
            key: [r[key] for r in rows if r["decoupler"] == d and not r["diverged"]]
            for key in ("rms_error_m", "reduction_factor")
        }
        for d in study.decouplers
    }
    out["distributions"] = plot_distributions(
        samples,
        figures_dir / "distributions.png",
        f"{scenario_title(name)[1]}: {table.num_rows} runs",
    )
    return out
