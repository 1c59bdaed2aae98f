"""The league's rule, as pure functions of the runs' scores.

A setting's :class:`Score` holds, per scenario, its error, its reduction
(the no-decoupler run's RMS error over its own) and its effort (the
correction's RMS over the true coupling's). A setting is *feasible* when it
diverged on no scenario and kept :data:`EFFORT_BOUND` on every one; the
feasible settings are ranked by the geometric mean of their reductions
(one setting shared by every scenario). The best is chosen if it is stable
with margin: with its gain-like parameter doubled it diverges on no
scenario and does not double its error on any (:func:`margin_verdict`);
else the next, while the budget has checks left (:class:`Selection`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

#: The effort bound: the correction's RMS over the true coupling's, at most.
EFFORT_BOUND = 4.0
#: The margin check: the doubled gain's error over the setting's, at most.
MARGIN_ERROR_RATIO = 2.0


@dataclass
class Score:
    """One setting over every scenario, on the tuning seed.

    Attributes:
        setting: the ``[decoupler.<type>]`` keys changed.
        diverged: it diverged on some scenario.
        rms_error_m: the RMS error per scenario [m] (None where it diverged).
        reductions: the no-decoupler RMS error over it, per scenario.
        efforts: the correction's RMS over the coupling's, per scenario
            (None where unknown).
        reason: why it diverged, where it did.
        runs: each scenario's metrics as the run returned them.
    """

    setting: dict
    diverged: bool
    rms_error_m: list = field(default_factory=list)
    reductions: list = field(default_factory=list)
    efforts: list = field(default_factory=list)
    reason: str = ""
    runs: list = field(default_factory=list)

    @property
    def within_effort(self) -> bool:
        """Its correction kept the effort bound on every scenario."""
        return bool(self.efforts) and all(
            e is not None and e <= EFFORT_BOUND for e in self.efforts
        )

    @property
    def feasible(self) -> bool:
        """It did not diverge and kept the effort bound."""
        return not self.diverged and self.within_effort

    @property
    def score(self) -> float | None:
        """The geometric mean of its reductions (None if it diverged)."""
        if self.diverged or not self.reductions:
            return None
        return math.exp(
            sum(math.log(r) for r in self.reductions) / len(self.reductions)
        )

    def to_dict(self) -> dict:
        """Plain dict for ``tuning.json``."""
        return {
            "setting": self.setting,
            "diverged": self.diverged,
            "reason": self.reason,
            "rms_error_m": self.rms_error_m,
            "reductions": self.reductions,
            "efforts": self.efforts,
            "within_effort": self.within_effort,
            "score": self.score,
            "runs": self.runs,
        }


def score_of(setting: dict, runs: Sequence[dict], baselines: Sequence[float]) -> Score:
    """A setting's :class:`Score` from its run per scenario.

    Args:
        setting: the keys changed.
        runs: :func:`~mmnn.experiments.sweep.run_point`'s metrics, one per
            scenario.
        baselines: the no-decoupler RMS error per scenario [m].
    """
    if any(r.get("diverged") for r in runs):
        reasons = [
            f"t = {r['t']:.3f} s: {r['reason']}" for r in runs if r.get("diverged")
        ]
        return Score(dict(setting), True, reason="; ".join(reasons), runs=list(runs))
    errors = [float(r["rms_error_m"]) for r in runs]
    efforts = [
        None
        if not r.get("coupling_rms_m_s2")
        else float(r["correction_rms_m_s2"]) / float(r["coupling_rms_m_s2"])
        for r in runs
    ]
    reductions = [
        b / e if e > 0.0 else math.inf for b, e in zip(baselines, errors, strict=True)
    ]
    return Score(dict(setting), False, errors, reductions, efforts, runs=list(runs))


def rank(scores: Sequence[Score]) -> list[Score]:
    """The feasible scores, best geometric mean first (ties: the grid's order)."""
    feasible = [s for s in scores if s.feasible]
    return sorted(feasible, key=lambda s: -s.score)


def margin_verdict(candidate: Score, doubled: Score) -> tuple[bool, str]:
    """Is ``candidate`` stable with margin, from its run at the doubled gain?

    Returns:
        ``(stable, reason)``: stable when the doubled run diverged on no
        scenario and its error is at most :data:`MARGIN_ERROR_RATIO` times
        the candidate's on every one.
    """
    if doubled.diverged:
        return False, f"diverged with the gain doubled ({doubled.reason})"
    for i, (d, c) in enumerate(
        zip(doubled.rms_error_m, candidate.rms_error_m, strict=True)
    ):
        if d > MARGIN_ERROR_RATIO * c:
            return False, (
                f"scenario {i}: the doubled gain's error {d:.3g} m is more than "
                f"{MARGIN_ERROR_RATIO:g}x the setting's {c:.3g} m"
            )
    return True, "stable with the gain doubled"


class Selection:
    """One decoupler's choice: ranked candidates, checked one by one.

    Args:
        scores: every setting's score.
        checks: margin checks the budget allows (each is one run per
            scenario).
        margin: the decoupler has a gain-like parameter (False: the best
            feasible setting is chosen unchecked).

    Attributes:
        chosen: the chosen score, or None.
        margins: each check made: ``{"setting", "doubled", "stable",
            "reason"}``.
        checks_left: checks the budget still allows.
        outcome: why it ended (``"chosen"``, ``"none feasible"``, ``"no
            stable candidate within the budget"``), None while checking.
    """

    def __init__(self, scores: Sequence[Score], checks: int, margin: bool = True):
        self.ranked = rank(scores)
        self.checks_left = checks
        self.margins: list[dict] = []
        self.chosen: Score | None = None
        self.outcome: str | None = None
        self._next = 0
        if not self.ranked:
            self.outcome = "none feasible"
        elif not margin:
            self.chosen, self.outcome = self.ranked[0], "chosen"

    @property
    def pending(self) -> Score | None:
        """The candidate to check next, or None when the choice is made."""
        if self.outcome is not None:
            return None
        if self._next >= len(self.ranked) or self.checks_left < 1:
            self.outcome = "no stable candidate within the budget"
            return None
        return self.ranked[self._next]

    def record(self, doubled: Score, ran: bool = True) -> None:
        """The pending candidate's run with its gain doubled.

        Args:
            doubled: its score.
            ran: it was run for this check (False: a setting already run,
                reused; the budget is not charged).
        """
        candidate = self.pending
        if candidate is None:
            raise RuntimeError("no candidate is waiting for its margin check")
        stable, reason = margin_verdict(candidate, doubled)
        self.checks_left -= int(ran)
        self._next += 1
        self.margins.append(
            {
                "setting": candidate.setting,
                "doubled": doubled.to_dict(),
                "stable": stable,
                "reason": reason,
                "reused": not ran,
            }
        )
        if stable:
            self.chosen, self.outcome = candidate, "chosen"


def choose(
    scores: Sequence[Score],
    check: Callable[[Score], Score],
    checks: int,
    margin: bool = True,
) -> Selection:
    """:class:`Selection` run to its end with ``check(candidate) -> doubled``."""
    selection = Selection(scores, checks, margin)
    while (candidate := selection.pending) is not None:
        selection.record(check(candidate))
    return selection
