"""The ``progress=`` every workflow takes: a bool, a tqdm bar, or a callback."""

from __future__ import annotations

from ..progress import ProgressBar


class _Callback:
    """A ``callback(done, total)`` seen through :class:`ProgressBar`'s two shapes."""

    def __init__(self, callback):
        self._callback = callback
        self._base = 0

    def runs(self, done: int, total: int) -> None:
        self._callback(done, total)

    def steps(self, label: str):
        base = self._base

        def report(step: int, n_steps: int) -> None:
            self._base = base + step
            self._callback(base + step, base + n_steps)

        return report

    def close(self) -> None:
        """Nothing to close."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def progress_bar(progress, total: int, unit: str, description: str):
    """What reports a workflow's progress, from its ``progress`` argument.

    Args:
        progress: True (a bar on stderr), False or None (nothing), a
            :class:`~mmnn.progress.ProgressBar`, or a ``callback(done,
            total)``.
        total: units of work.
        unit: what a unit is.
        description: the bar's label.
    """
    if isinstance(progress, ProgressBar):
        return progress
    if progress is True:
        return ProgressBar(total, unit, description, True)
    if not progress:
        return ProgressBar(total, unit, description, False)
    if hasattr(progress, "update") and hasattr(progress, "n"):  # a tqdm bar
        return ProgressBar.wrapping(progress)
    return _Callback(progress)
