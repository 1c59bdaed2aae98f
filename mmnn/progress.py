"""One progress bar per command, on stderr (tqdm).

The commands' work reports progress through two callback shapes: a run's
steps (``factory(label) -> callback(step, n_steps)``, as
:func:`mmnn.experiments.run_scenario` takes it) and runs done
(``callback(done, total)``, as :func:`mmnn.studies.parallel.map_runs` and
the sweeps take it). :class:`ProgressBar` gives both, feeding one bar: its
elapsed time and ETA include everything the command does, the first-use
compilation of the loop's kernels (during the first steps) included.
"""

from __future__ import annotations

import sys

from tqdm import tqdm


class ProgressBar:
    """A tqdm bar on stderr, or nothing when disabled.

    Args:
        total: units of work (steps or runs).
        unit: what a unit is (``"step"``, ``"run"``).
        description: the bar's label.
        enabled: False for no bar at all (``--no-progress``, ``--quiet``).
    """

    def __init__(self, total: int, unit: str, description: str, enabled: bool = True):
        self._owned = True
        self._bar = (
            tqdm(
                total=total,
                unit=unit,
                desc=description,
                file=sys.stderr,
                dynamic_ncols=True,
                smoothing=0.1,
                leave=True,
            )
            if enabled
            else None
        )

    @classmethod
    def wrapping(cls, bar) -> ProgressBar:
        """A bar feeding the caller's own tqdm ``bar`` (left open when done)."""
        out = cls(0, "", "", enabled=False)
        out._bar, out._owned = bar, False
        return out

    def runs(self, done: int, total: int) -> None:
        """``callback(done, total)``: that many runs are done."""
        if self._bar is not None:
            self._bar.total = total
            self._bar.update(done - self._bar.n)

    def steps(self, label: str):
        """``factory(label)``: a ``callback(step, n_steps)`` for one run's steps.

        The runs of a command follow each other on the bar: each callback
        counts from where the previous run ended.
        """
        if self._bar is None:
            return lambda step, n_steps: None
        bar, base = self._bar, self._bar.n
        bar.set_description_str(label)

        def report(step: int, n_steps: int) -> None:
            bar.update(base + step - bar.n)

        return report

    def close(self) -> None:
        """End the bar (its line stays); a caller's own bar is left open."""
        if self._bar is not None and self._owned:
            self._bar.close()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
