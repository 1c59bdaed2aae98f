"""One progress bar per command, on stderr (tqdm).

The commands' work reports progress through two callback shapes: a run's
steps (``factory(label) -> callback(step, n_steps)``, as
:func:`mmnn.experiments.run_scenario` takes it) and runs done
(``callback(done, total)``, as :func:`mmnn.studies.parallel.map_runs` and
the sweeps take it). :class:`ProgressBar` gives both, feeding one bar: its
elapsed time and ETA include everything the command does, the first-use
compilation of the loop's kernels (during the first steps) included.

Every public ``progress=`` (:func:`mmnn.experiments.run_scenario`,
:func:`mmnn.experiments.run_paper`, :func:`mmnn.experiments.frequency_sweep`,
:func:`mmnn.study` and the workflows) takes the same values, read by
:func:`progress_bar`: True (a bar on stderr), False or None (nothing), a
tqdm bar of the caller's, or a ``callback(done, total)``.
"""

from __future__ import annotations

import inspect
import sys
import time

from tqdm import tqdm


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class _LineBar:
    """The bar where stderr is not a terminal: one line when it ends.

    A log file or a pipe would otherwise collect every carriage-return redraw.
    """

    def __init__(self, total: int, unit: str, description: str, stream):
        self.total, self.n = total, 0
        self._unit, self._description, self._stream = unit, description, stream
        self._start = time.perf_counter()
        self._closed = False

    def update(self, n: int = 1) -> None:
        """Count ``n`` more units."""
        self.n += n

    def set_description_str(self, text: str) -> None:
        """The label of the final line."""
        self._description = text

    def close(self, quiet: bool = False) -> None:
        """Write the one line: what was done, in how long (not if ``quiet``)."""
        if self._closed:
            return
        self._closed = True
        if quiet:
            return
        elapsed = time.perf_counter() - self._start
        print(
            f"{self._description}: {self.n}/{self.total} {self._unit}s in "
            f"{elapsed:.1f} s",
            file=self._stream,
        )


class ProgressBar:
    """A tqdm bar on stderr, or nothing when disabled.

    Where stderr is not a terminal (a log file, a pipe, CI), the bar is one
    line written when it ends, without carriage-return updates.

    Args:
        total: units of work (steps or runs).
        unit: what a unit is (``"step"``, ``"run"``).
        description: the bar's label.
        enabled: False for no bar at all (``--no-progress``, ``--quiet``).
    """

    def __init__(self, total: int, unit: str, description: str, enabled: bool = True):
        self._owned = True
        self._bar = None

        # drawn at the first report, not here: a command refused while it
        # builds its runs prints its one error line and no empty bar
        def make():
            if not _is_terminal(sys.stderr):  # a log file: no \r updates
                return _LineBar(total, unit, description, sys.stderr)
            return tqdm(
                total=total,
                unit=unit,
                desc=description,
                file=sys.stderr,
                dynamic_ncols=True,
                smoothing=0.1,
                leave=True,
            )

        self._make = make if enabled else None

    @classmethod
    def wrapping(cls, bar) -> ProgressBar:
        """A bar feeding the caller's own tqdm ``bar`` (left open when done)."""
        out = cls(0, "", "", enabled=False)
        out._bar, out._owned = bar, False
        return out

    def _drawn(self):
        """The tqdm bar, drawn now if it was not yet (None when disabled)."""
        if self._bar is None and self._make is not None:
            self._bar = self._make()
        return self._bar

    def runs(self, done: int, total: int) -> None:
        """``callback(done, total)``: that many runs are done."""
        bar = self._drawn()
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)

    def steps(self, label: str):
        """``factory(label)``: a ``callback(step, n_steps)`` for one run's steps.

        The runs of a command follow each other on the bar: each callback
        counts from where the previous run ended.
        """
        bar = self._drawn()
        if bar is None:
            return lambda step, n_steps: None
        base = bar.n
        bar.set_description_str(label)

        def report(step: int, n_steps: int) -> None:
            if not bar.total or bar.total < base + n_steps:
                bar.total = base + n_steps  # a bar made before the runs' size
            bar.update(base + step - bar.n)

        return report

    def close(self) -> None:
        """End the bar (its line stays); a caller's own bar is left open."""
        if self._bar is not None and self._owned:
            self._bar.close()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is not None and self._owned:
            # the error's own line says what happened: no bar left above it
            if isinstance(self._bar, _LineBar):
                self._bar.close(quiet=True)
            elif self._bar is not None:
                self._bar.leave = False
        self.close()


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
            :class:`ProgressBar` (left open), a tqdm bar (left open), or a
            ``callback(done, total)``.
        total: units of work.
        unit: what a unit is.
        description: the bar's label.
    """
    if isinstance(progress, ProgressBar | _Callback | _Borrowed):
        return _Borrowed(progress)
    if progress is True:
        return ProgressBar(total, unit, description, True)
    if progress is None or progress is False:  # not bool(): a tqdm bar of 0 is False
        return ProgressBar(total, unit, description, False)
    if hasattr(progress, "update") and hasattr(progress, "n"):  # a tqdm bar
        return ProgressBar.wrapping(progress)
    return _Callback(progress)


class _Borrowed:
    """A caller's reporter, used as it is and left open."""

    def __init__(self, reporter):
        self._reporter = reporter
        self.runs = reporter.runs
        self.steps = reporter.steps

    def close(self) -> None:
        """The caller closes its own."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def step_factory(progress):
    """A run's ``factory(label) -> callback(step, n_steps)`` from ``progress=``.

    Accepts what :func:`progress_bar` does, and a factory itself (a callable
    of one argument, the older form of :func:`mmnn.experiments.run_scenario`).

    Returns:
        ``(factory or None, reporter to close)``.
    """
    if callable(progress) and not hasattr(progress, "update"):
        try:
            params = inspect.signature(progress).parameters.values()
        except (TypeError, ValueError):
            params = ()
        positional = [
            p
            for p in params
            if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)
            and p.default is p.empty
        ]
        if len(positional) == 1:
            return progress, None
    if progress is None or progress is False:
        return None, None
    reporter = progress_bar(progress, 0, "step", "run")
    return reporter.steps, reporter
