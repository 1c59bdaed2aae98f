"""Files written whole or not at all: figures (PNG + SVG) and pages.

Each file is written to a temporary name in its own directory and moved
onto its final name (:func:`mmnn.outputs.write_atomic`), so an interrupted
command leaves the previous file or the new one, never a truncated one.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import matplotlib
from matplotlib.figure import Figure

from ..outputs import write_atomic

#: Resolution of every PNG figure [dots per inch].
FIGURE_DPI = 200


#: Mode of a written file: readable by all, like a file written in place
#: (the temporary file's own 0600 would hide a report from a web server).
_MODE = 0o644


def _readable(write: Callable[[Path], None]) -> Callable[[Path], None]:
    def run(tmp: Path) -> None:
        write(tmp)
        os.chmod(tmp, _MODE)

    return run


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``path``."""
    return write_atomic(path, _readable(lambda p: p.write_text(text, encoding="utf-8")))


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

    write_atomic(path.with_suffix(".svg"), _readable(svg))
    write_atomic(path, _readable(lambda tmp: fig.savefig(tmp, format="png", dpi=dpi)))
    return path
