"""Files written whole or not at all: figures (PNG + SVG) and pages.

Each file is written to a temporary name in its own directory and moved
onto its final name with :func:`os.replace` (atomic on POSIX and Windows),
so an interrupted command leaves the previous file or the new one, never a
truncated one.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import matplotlib
from matplotlib.figure import Figure

#: Resolution of every PNG figure [dots per inch].
FIGURE_DPI = 200


@contextlib.contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path``, moved onto it when the block succeeds.

    The directory is created if needed; on an exception (or an interrupt)
    the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide the file from a server
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``path``."""
    path = Path(path)
    with replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def save_figure(fig: Figure, path: str | Path, dpi: int = FIGURE_DPI) -> Path:
    """Save ``fig`` as ``path`` (PNG, ``dpi``) and as the SVG of the same stem.

    The SVG keeps its text as text (editable, searchable); both files are
    written atomically.

    Returns:
        The PNG's path.
    """
    path = Path(path)
    with replacing(path.with_suffix(".svg")) as tmp:
        with matplotlib.rc_context({"svg.fonttype": "none"}):
            fig.savefig(tmp, format="svg")
    with replacing(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    return path
