"""The ``progress=`` every workflow takes: see :func:`mmnn.progress.progress_bar`."""

from __future__ import annotations

from ..progress import progress_bar

__all__ = ["progress_bar"]
