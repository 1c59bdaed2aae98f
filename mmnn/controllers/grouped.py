"""Decouplers of different kinds in one controller, each over its own environments.

A batch of runs that differ only in their decoupler shares everything else
of the mini's controller: its processing of the readings and its law are
stepped once for every environment, and :class:`GroupedDecoupler` hands each
group of environments (consecutive rows) to its own stacked decoupler.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..interfaces import TaskErrors
from ..signals import Measurement
from ..stacking import stack_key, stack_pieces


def group_decouplers(decouplers: Sequence):
    """One decoupler for every environment of ``decouplers`` (one each), in order.

    Consecutive decouplers of one structure are stacked; several such
    groups go behind a :class:`GroupedDecoupler`.
    """
    groups: list[list] = []
    keys: list = []
    for decoupler in decouplers:
        key = stack_key(decoupler)
        if keys and keys[-1] == key:
            groups[-1].append(decoupler)
        else:
            groups.append([decoupler])
            keys.append(key)
    stacked = [stack_pieces(group) for group in groups]
    return stacked[0] if len(stacked) == 1 else GroupedDecoupler(stacked)


class GroupedDecoupler:
    """Stacked decouplers side by side, each stepping consecutive environments.

    Args:
        groups: the decouplers, in the environments' order; each steps as
            many environments as it has.

    Attributes:
        weights: None (the groups' weights differ in shape: see
            :meth:`weight_groups`).
    """

    weights = None

    def __init__(self, groups: Sequence):
        self.groups = list(groups)
        self.task_dim = self.groups[0].task_dim
        self._layout()

    def _layout(self) -> None:
        self.spans, start = [], 0
        for group in self.groups:
            self.spans.append((start, start + group.n_env))
            start += group.n_env
        self.n_env = start
        self._out = np.zeros((start, self.task_dim))
        self._views = None  # each group's rows of the measurement and task

    def weight_groups(self) -> list[tuple[int, int, np.ndarray | None]]:
        """``(start, stop, weights)`` per group; weights (n, features, m) or None."""
        return [
            (start, stop, group.weights)
            for (start, stop), group in zip(self.spans, self.groups, strict=True)
        ]

    def report(self, e: int = 0) -> dict | None:
        """Environment ``e``'s group's record (its ``report``), or None."""
        for (start, stop), group in zip(self.spans, self.groups, strict=True):
            if start <= e < stop:
                report = getattr(group, "report", None)
                return None if report is None else report(e - start)
        return None

    def reset(self) -> None:
        """Reset every group."""
        for group in self.groups:
            group.reset()

    def compute_correction(
        self, measurement: Measurement, task: TaskErrors
    ) -> np.ndarray:
        """Every group's NN for its environments, (N, m) [m/s^2]."""
        views = self._views
        if views is None or views[0] is not measurement or views[1] is not task:
            views = self._views = (
                measurement,
                task,
                [(measurement.rows(a, b), task.rows(a, b)) for a, b in self.spans],
            )
        out = self._out
        for (start, stop), group, (rows, task_rows) in zip(
            self.spans, self.groups, views[2], strict=True
        ):
            # the reference's arrays may be new at every tick (a moving one)
            task_rows.t = task.t
            task_rows.x_r = task.x_r[start:stop]
            task_rows.xd_r = task.xd_r[start:stop]
            task_rows.xdd_r = task.xdd_r[start:stop]
            out[start:stop] = group.compute_correction(rows, task_rows)
        return out

    def keep(self, rows) -> None:
        """Keep the environments ``rows`` (in order)."""
        rows = np.asarray(rows, dtype=np.int64)
        groups = []
        for (start, stop), group in zip(self.spans, self.groups, strict=True):
            own = rows[(rows >= start) & (rows < stop)] - start
            if own.size:
                group.keep(own)
                groups.append(group)
        self.groups = groups
        self._layout()
