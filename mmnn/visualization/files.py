"""Figures written whole or not at all (PNG + SVG + PDF + the data drawn).

Each file is written to a temporary name in its own directory and moved
onto its final name (:func:`mmnn.outputs.write_atomic`), so an interrupted
command leaves the previous file or the new one, never a truncated one;
pages go through :func:`mmnn.outputs.write_text_atomic`.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from matplotlib.figure import Figure

from ..outputs import write_atomic

#: Resolution of every PNG figure [dots per inch].
FIGURE_DPI = 200


def save_figure(fig: Figure, path: str | Path, dpi: int = FIGURE_DPI) -> Path:
    """Save ``fig`` as ``path`` (PNG, ``dpi``), SVG, PDF and its data (Parquet).

    The SVG, the PDF and the table are the files of the same stem. The SVG
    keeps its text as text (editable, searchable), the PDF is for a paper's
    LaTeX (its fonts embedded as TrueType, not bitmaps); the table
    (:func:`figure_data`) lets a figure be redrawn or read without the
    runs' full time series. Each file is written atomically.

    Returns:
        The PNG's path.
    """
    path = Path(path)

    def svg(tmp: Path) -> None:
        with matplotlib.rc_context({"svg.fonttype": "none"}):
            fig.savefig(tmp, format="svg")

    def pdf(tmp: Path) -> None:
        with matplotlib.rc_context({"pdf.fonttype": 42}):
            fig.savefig(tmp, format="pdf")

    table = figure_data(fig)
    write_atomic(path.with_suffix(".svg"), svg)
    write_atomic(path.with_suffix(".pdf"), pdf)
    write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi))
    write_atomic(
        path.with_suffix(".parquet"),
        lambda tmp: pq.write_table(table, tmp, compression="zstd"),
    )
    return path


def figure_data(fig: Figure) -> pa.Table:
    """Every labelled curve of ``fig`` as drawn: one row per point.

    Columns ``panel`` (the axes' index in the figure), ``curve`` (its
    legend label), ``x`` and ``y`` in the axes' units (after any envelope,
    so exactly the points on the page). The schema's metadata key
    ``axes`` holds each panel's title and axis labels.
    """
    panels, curves, xs, ys, axes = [], [], [], [], []
    for index, ax in enumerate(fig.axes):
        axes.append(
            {"title": ax.get_title(), "x": ax.get_xlabel(), "y": ax.get_ylabel()}
        )
        for line in ax.get_lines():
            label = str(line.get_label())
            if label.startswith("_"):  # reference lines, not data
                continue
            x = np.asarray(line.get_xdata(), dtype=float)
            y = np.asarray(line.get_ydata(), dtype=float)
            panels.append(np.full(x.size, index, dtype=np.int16))
            curves.append([label] * x.size)
            xs.append(x)
            ys.append(y)
    table = pa.table(
        {
            "panel": pa.array(np.concatenate(panels) if panels else [], pa.int16()),
            "curve": pa.array(
                [c for part in curves for c in part], pa.string()
            ).dictionary_encode(),
            "x": pa.array(np.concatenate(xs) if xs else [], pa.float64()),
            "y": pa.array(np.concatenate(ys) if ys else [], pa.float64()),
        }
    )
    return table.replace_schema_metadata({"axes": json.dumps(axes)})
