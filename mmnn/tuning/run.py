"""``tune``: the league's tuning procedure for any scenarios, on Dask.

For each decoupler, on every scenario with its *tuning* seed (by default
the scenario's seed + 1; the scenario's own seed is the *reporting* seed):

1. a grid over the decoupler's own parameters (:mod:`.space`), sized to
   the budget less the margin checks it keeps, with the setting the first
   scenario starts from (its own table or the type's defaults) first;
2. for a decoupler with a log-scaled parameter and a budget of six runs or
   more, a third of the grid's runs refine around the best of the first
   stage, one parameter at a time;
3. the rule of :mod:`.select`: feasible (no divergence, the effort bound),
   ranked by the geometric mean of the reductions over the scenarios, the
   best stable with margin (its gain-like parameter doubled), checked one
   by one with what is left of the budget.

At most ``budget`` runs per decoupler per scenario go to its own settings
(grid, refinement, margin checks); the no-decoupler run of each scenario on
the tuning seed (the reductions' reference) is shared and not counted.
Then, on each scenario's reporting seed, ``none``, ``floor`` and per
decoupler its untuned defaults (no table), the scenario's own table where
it has one, and the tuned setting are run for the table
(:mod:`.report`). Every batch of runs goes to one Dask cluster (a local one
of ``workers`` processes, or the one at ``scheduler``) through
:func:`mmnn.studies.parallel.map_runs`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from ..config import json_safe, to_table
from ..errors import TuningError
from ..experiments import sweep
from ..experiments.scenario import Scenario, scenario_from_table
from .engine import engine
from .plan import Plan, plan
from .request import check_request
from .select import Score, Selection, score_of
from .space import refinements, search_space


@dataclass
class DecouplerTuning:
    """One decoupler's search and choice.

    Attributes:
        kind: the decoupler type.
        plan: how its budget was shared.
        scores: every setting's score (grid, then refinement).
        selection: the ranked candidates, margin checks and choice.
        runs_per_scenario: runs of its own settings on each scenario.
    """

    kind: str
    plan: Plan
    scores: list[Score] = field(default_factory=list)
    selection: Selection | None = None
    runs_per_scenario: int = 0

    @property
    def chosen(self) -> dict | None:
        """The chosen setting, or None."""
        chosen = self.selection.chosen if self.selection else None
        return None if chosen is None else chosen.setting

    def to_dict(self) -> dict:
        """Plain dict for ``tuning.json``."""
        selection = self.selection
        return json_safe(
            {
                "decoupler": self.kind,
                "gain_like": self.plan.space.gain,
                "axes": [to_table(a) for a in self.plan.space.axes],
                "grid_levels": self.plan.counts,
                "start": self.plan.coarse[0] if self.plan.coarse else None,
                "runs_per_scenario": self.runs_per_scenario,
                "chosen": self.chosen,
                "chosen_score": None
                if selection is None or selection.chosen is None
                else selection.chosen.to_dict(),
                "outcome": None if selection is None else selection.outcome,
                "margin_checks": [] if selection is None else selection.margins,
                "scores": [s.to_dict() for s in self.scores],
            }
        )


def variant(
    scenario: Scenario,
    kind: str,
    setting: dict,
    seed: int,
    table: bool = True,
) -> Scenario:
    """``scenario`` running ``kind`` at ``setting`` with ``seed``.

    Args:
        scenario: the scenario.
        kind: the decoupler type to run.
        setting: keys of ``[decoupler.<kind>]`` to set.
        seed: the run's seed.
        table: keep the scenario's own ``[decoupler.<kind>]`` table under
            the setting (False: start from the type's defaults).
    """
    if not table and kind in scenario.decoupler.tables:
        data = to_table(scenario)
        data["decoupler"].pop(kind)
        scenario = scenario_from_table(data, f"{scenario.name} (untuned {kind})")
    changes = {"decoupler.type": kind, "seed": seed}
    changes.update({f"decoupler.{kind}.{k}": v for k, v in setting.items()})
    return sweep.patched(scenario, changes)


def doubled(tuning: DecouplerTuning, setting: dict, scenario: Scenario) -> dict:
    """``setting`` with its gain-like parameter doubled (from its default if unset).

    The doubled value stays within the space's cap (below Nyquist for a
    cut-off).
    """
    space = tuning.plan.space
    base = scenario.decoupler.settings_of(tuning.kind)
    value = setting.get(space.gain, getattr(base, space.gain))
    if value is None:  # unset: the value in force (a default that depends)
        value = getattr(base, f"{space.gain}_in_force")
    value = 2.0 * value
    if space.gain_cap is not None:
        value = min(value, space.gain_cap)
    return {**setting, space.gain: float(f"{value:.4g}")}


def tune(
    scenarios,
    decouplers: Sequence[str] | None = None,
    budget: int = 30,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    tuning_seed: int | None = None,
):
    """Tune decouplers on scenarios by the league's rule; one setting shared by all.

    Args:
        scenarios: a scenario (shipped name, file or loaded) or several.
        decouplers: the types to tune (default: every tunable one,
            :data:`~mmnn.tuning.space.TUNABLE`).
        budget: runs of each decoupler's own settings per scenario
            (grid, refinement and margin checks), at least 2.
        workers: local Dask worker processes (default: the core count; 1:
            here, one after another).
        scheduler: the address of a running Dask scheduler to use instead.
        progress: ``progress(done, total)`` after each run.
        tuning_seed: the seed of every tuning run (default: each scenario's
            seed + 1); it must differ from every scenario's own seed, the
            reporting seed.

    Returns:
        A :class:`~mmnn.tuning.report.TuneOutcome`.

    Raises:
        TuningError: an unknown or untunable decoupler, no scenario, a
            tuning seed equal to a reporting seed, ``workers`` with a
            ``scheduler``.
        InvalidParameter: ``budget`` < 2 or ``workers`` < 1.
        StudyError: a scheduler that cannot be reached.
    """
    from .report import TuneOutcome

    loaded, kinds, seeds = check_request(
        scenarios, decouplers, budget, workers, tuning_seed, scheduler
    )
    dt = max(s.dt for s in loaded)  # the slowest loop bounds every cut-off
    tunings = {}
    for kind in kinds:
        space = search_space(kind, dt)
        own = loaded[0].decoupler.settings_of(kind)
        start = {axis.name: getattr(own, axis.name) for axis in space.axes}
        tunings[kind] = DecouplerTuning(kind, plan(space, budget, start))
    n = len(loaded)
    total = n + n * budget * len(kinds) + n * (2 + 3 * len(kinds))
    with engine(workers, scheduler, progress, total) as run:
        none = run(
            [
                variant(s, "none", {}, seed)
                for s, seed in zip(loaded, seeds, strict=True)
            ]
        )
        for scenario, seed, r in zip(loaded, seeds, none, strict=True):
            if r.get("diverged"):
                raise TuningError(
                    f"{scenario.name} diverges with no decoupler on the tuning seed "
                    f"{seed} (t = {r['t']:.3f} s: {r['reason']}): there is no "
                    "reference to tune against"
                )
        baselines = [r["rms_error_m"] for r in none]

        def evaluate(pairs: list[tuple[str, dict]]) -> list[Score]:
            items = [
                variant(s, kind, setting, seed)
                for kind, setting in pairs
                for s, seed in zip(loaded, seeds, strict=True)
            ]
            runs = run(items) if items else []
            for kind, _ in pairs:
                tunings[kind].runs_per_scenario += 1
            return [
                score_of(setting, runs[i * n : (i + 1) * n], baselines)
                for i, (_, setting) in enumerate(pairs)
            ]

        _search(tunings, evaluate)
        _check_margins(tunings, evaluate, loaded[0])
        report = _report(run, loaded, tunings)
    return TuneOutcome(loaded, seeds, budget, tunings, baselines, none, report)


def _search(tunings: dict, evaluate) -> None:
    """The first grid of every decoupler, then the refinements, two batches."""
    pairs = [(k, s) for k, t in tunings.items() for s in t.plan.coarse]
    for (kind, _), score in zip(pairs, evaluate(pairs), strict=True):
        tunings[kind].scores.append(score)
    pairs = []
    for kind, t in tunings.items():
        feasible = [s for s in t.scores if s.feasible]
        if t.plan.refine and feasible:
            best = max(feasible, key=lambda s: s.score)
            around = refinements(
                t.plan.space, best.setting, t.plan.counts, t.plan.refine
            )
            ran = [s.setting for s in t.scores]
            pairs += [(kind, s) for s in around if s not in ran]
    for (kind, _), score in zip(pairs, evaluate(pairs), strict=True):
        tunings[kind].scores.append(score)


def _check_margins(tunings: dict, evaluate, scenario: Scenario) -> None:
    """Margin checks, a round of one candidate per undecided decoupler at a time."""
    for t in tunings.values():
        margin = t.plan.space.gain is not None
        left = t.plan.budget - t.runs_per_scenario if margin else 0
        t.selection = Selection(t.scores, left, margin)
    while True:
        pending = [
            (kind, t) for kind, t in tunings.items() if t.selection.pending is not None
        ]
        if not pending:
            return
        known, pairs, waiting = [], [], []
        for kind, t in pending:
            setting = doubled(t, t.selection.pending.setting, scenario)
            ran = [s for s in t.scores if s.setting == setting]
            if ran:  # the doubled setting was a grid point: its run is reused
                known.append((t, ran[0]))
            else:
                pairs.append((kind, setting))
                waiting.append(t)
        for t, score in known:
            t.selection.record(score, ran=False)
        for t, score in zip(waiting, evaluate(pairs), strict=True):
            t.selection.record(score)


def _report(run, scenarios: list[Scenario], tunings: dict) -> list[dict]:
    """Every scenario on its reporting seed: none, floor and each decoupler.

    A column whose run would be another's (the tuned setting is the
    scenario's own, say) is that run, copied, not run again.
    """
    jobs = []  # (scenario index, kind, column, index of its run)
    items, keys = [], []
    for i, scenario in enumerate(scenarios):
        seed = scenario.seed
        cases = [("none", "none", {}, True), ("floor", "floor", {}, True)]
        for kind, t in tunings.items():
            cases.append((kind, "untuned", {}, False))
            if kind in scenario.decoupler.tables:
                cases.append((kind, "given", {}, True))
            if t.chosen is not None:
                cases.append((kind, "tuned", t.chosen, True))
        for kind, column, setting, table in cases:
            item = variant(scenario, kind, setting, seed, table)
            key = (i, kind, item.decoupler.settings_of(kind))
            if key not in keys:
                keys.append(key)
                items.append(item)
            jobs.append((i, kind, column, keys.index(key)))
    runs = run(items)
    report = [{"scenario": s.name, "seed": s.seed, "runs": {}} for s in scenarios]
    for i, kind, column, index in jobs:
        report[i]["runs"].setdefault(kind, {})[column] = json_safe(dict(runs[index]))
    for entry in report:
        none = entry["runs"]["none"]["none"]
        entry["none_rms_m"] = none.get("rms_error_m")
        for columns in entry["runs"].values():
            for metrics in columns.values():
                metrics["reduction"] = _reduction(entry["none_rms_m"], metrics)
    return report


def _reduction(none_rms: float | None, metrics: dict) -> float | None:
    """The no-decoupler RMS error over a run's (None if either diverged)."""
    if none_rms is None or metrics.get("diverged"):
        return None
    rms = metrics["rms_error_m"]
    return math.inf if rms == 0.0 else none_rms / rms
