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

from ..outputs import write_atomic
from ..studies.summary import Spread
from .plots import case_color

_UM = 1e6  # [m] -> [um]


def _save(fig: Figure, path: Path, dpi: int) -> Path:
    """``fig`` as a PNG at ``path``, written atomically."""
    return write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi))


def plot_reduction_along_axes(
    axes: Mapping[str, tuple[Sequence, Mapping[str, Sequence[Spread]]]],
    path: Path,
    title: str,
    dpi: int = 90,
) -> Path:
    """Median reduction and its 5-95 % band vs each grid axis, per decoupler.

    Args:
        axes: ``axes[path] = (values, {decoupler: [Spread per value]})``;
            numeric values are placed by value, others side by side.
        path: output PNG.
        title: figure title.
        dpi: resolution.
    """
    n = len(axes)
    fig = Figure(figsize=(max(6.5, 5.0 * n), 3.8), layout="constrained")
    panels = np.atleast_1d(fig.subplots(1, n, squeeze=False)).ravel()
    for ax, (axis, (values, spreads)) in zip(panels, axes.items(), strict=True):
        numeric = all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
        )
        x = np.array(values, dtype=float) if numeric else np.arange(len(values))
        for decoupler, series in spreads.items():
            median = np.array([s.p50 for s in series])
            if np.all(np.isnan(median)):
                continue
            color = case_color(decoupler)
            ax.plot(x, median, "-o", ms=3, lw=1.0, color=color, label=decoupler)
            ax.fill_between(
                x,
                [s.p5 for s in series],
                [s.p95 for s in series],
                color=color,
                alpha=0.15,
                lw=0,
            )
        if not numeric:
            ax.set_xticks(x, [str(v) for v in values], rotation=20, fontsize=7)
        ax.set_yscale("log")
        ax.set_xlabel(axis)
        ax.set_ylabel("RMS(none) / RMS(run)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path, dpi)


def plot_distributions(
    samples: Mapping[str, Mapping[str, Sequence[float]]],
    path: Path,
    title: str,
    dpi: int = 90,
) -> Path:
    """RMS error and reduction per decoupler: boxes at 5/25/50/75/95 %, every run.

    Args:
        samples: ``samples[decoupler]`` with ``rms_error_m`` [m] and
            ``reduction_factor`` values (diverged runs left out).
        path: output PNG.
        title: figure title.
        dpi: resolution.
    """
    names = list(samples)
    fig = Figure(figsize=(max(6.0, 1.2 * len(names) + 2.0), 6.4), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    rng = np.random.default_rng(0)  # jitter of the dots only
    for ax, key, scale, label in (
        (top, "rms_error_m", _UM, "RMS |e| [um]"),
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
            )
        for i, d in enumerate(data):
            ax.plot(
                i + 1 + rng.uniform(-0.15, 0.15, d.size),
                d,
                ".",
                ms=2.5,
                alpha=0.5,
                color=case_color(names[i]),
            )
        ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, which="both", axis="y")
    bottom.set_xticks(range(1, len(names) + 1), names, rotation=20, fontsize=8)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path, dpi)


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
            f"{name}: reduction, median and 5-95 % ({study.samples} sample(s))",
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
        f"{name}: {table.num_rows} runs",
    )
    return out
