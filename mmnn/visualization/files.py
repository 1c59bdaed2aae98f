"""Figures written whole or not at all (PNG + SVG).

Each file is written to a temporary name in its own directory and moved
onto its final name (:func:`mmnn.outputs.write_atomic`), so an interrupted
command leaves the previous file or the new one, never a truncated one;
pages go through :func:`mmnn.outputs.write_text_atomic`.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
from matplotlib.figure import Figure

from ..outputs import write_atomic

#: Resolution of every PNG figure [dots per inch].
FIGURE_DPI = 200


def save_figure(fig: Figure, path: str | Path, dpi: int = FIGURE_DPI) -> Path:
    """Save ``fig`` as ``path`` (PNG, ``dpi``) and as the SVG of the same stem.

    The SVG keeps its text as text (editable, searchable); both files are
    written atomically.

    Returns:
        The PNG's path.
    """
    path = Path(path)

    def svg(tmp: Path) -> None:
        with matplotlib.rc_context({"svg.fonttype": "none"}):
            fig.savefig(tmp, format="svg")

    write_atomic(path.with_suffix(".svg"), svg)
    write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi))
    return path
