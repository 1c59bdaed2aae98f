"""How a decoupler's budget is shared: grid, refinement and margin checks."""

from __future__ import annotations

from dataclasses import dataclass

from .space import SearchSpace, grid, grid_counts

#: Share of a budget kept for margin checks (at least one).
CHECK_SHARE = 0.2
#: Smallest grid (after the checks) that is refined in a second stage.
REFINE_FROM = 6


@dataclass
class Plan:
    """How one decoupler's budget is spent.

    Attributes:
        space: its search space.
        counts: levels per axis of the first grid.
        coarse: the first grid's settings.
        refine: runs per scenario kept for the second stage.
        checks: runs per scenario kept for margin checks (at least; what
            the refinement leaves goes to them too).
        budget: every run of its settings per scenario.
    """

    space: SearchSpace
    counts: list[int]
    coarse: list[dict]
    refine: int
    checks: int
    budget: int


def plan(space: SearchSpace, budget: int, start: dict | None = None) -> Plan:
    """Share ``budget`` runs (per scenario) between grid, refinement and checks.

    Args:
        space: the decoupler's search space.
        budget: runs per scenario.
        start: the setting the scenario starts from (its own table or the
            type's defaults, on the space's axes): the grid's first
            setting, so that the tuning never ends on a setting worse than
            it on the tuning seed unless the margin check refuses it.
    """
    checks = 0 if space.gain is None else max(1, int(CHECK_SHARE * budget))
    n = budget - checks
    has_log = any(axis.is_log for axis in space.axes)
    refine = n // 3 if has_log and n >= REFINE_FROM else 0
    size = n - refine - (start is not None)
    counts = grid_counts(space, max(size, 1))
    coarse = grid(space, size) if size > 0 else []
    if start is not None:
        coarse = [dict(start)] + [s for s in coarse if s != start]
    return Plan(space, counts, coarse, refine, checks, budget)
