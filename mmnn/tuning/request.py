"""A tuning request checked before any run: scenarios, types, budget, seeds."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ..decouplers import DECOUPLERS
from ..errors import InvalidParameter, TuningError
from ..experiments.scenario import Scenario, load_scenario
from .space import TUNABLE


def check_request(
    scenarios,
    decouplers: Sequence[str] | None = None,
    budget: int = 30,
    workers: int | None = None,
    tuning_seed: int | None = None,
    scheduler: str | None = None,
) -> tuple[list[Scenario], list[str], list[int]]:
    """:func:`tune`'s arguments checked: the scenarios, types and tuning seeds.

    Raises:
        TuningError: an unknown or untunable decoupler, no scenario, a
            tuning seed equal to a reporting seed, ``workers`` with a
            ``scheduler``.
        InvalidParameter: ``budget`` < 2 or ``workers`` < 1.
    """
    kinds = check_decouplers(decouplers)
    _check_count(
        "budget",
        budget,
        2,
        "runs per decoupler per scenario: a grid setting and its margin check",
    )
    if workers is not None:
        _check_count("workers", workers, 1, "worker processes")
        if scheduler is not None:
            raise TuningError(
                f"--workers applies to the local cluster; the cluster at "
                f"{scheduler} has its own"
            )
    loaded = _scenarios(scenarios)
    seeds = [s.seed + 1 if tuning_seed is None else tuning_seed for s in loaded]
    for scenario, seed in zip(loaded, seeds, strict=True):
        if seed == scenario.seed:
            raise TuningError(
                f"tuning seed {seed} is {scenario.name}'s own seed, its reporting "
                "seed; choose another"
            )
    return loaded, kinds, seeds


def _scenarios(scenarios) -> list[Scenario]:
    """The scenarios, loaded (a name, a path or a :class:`Scenario`, or several)."""
    if isinstance(scenarios, (str, Path, Scenario)):
        scenarios = [scenarios]
    loaded = [s if isinstance(s, Scenario) else load_scenario(s) for s in scenarios]
    if not loaded:
        raise TuningError("no scenario to tune on")
    return loaded


def check_decouplers(decouplers: Sequence[str] | None) -> list[str]:
    """The decoupler types to tune, checked (default: every tunable one).

    Raises:
        TuningError: a name that is not a tunable decoupler.
    """
    if decouplers is None:
        return list(TUNABLE)
    if isinstance(decouplers, str):
        decouplers = [decouplers]
    kinds = list(dict.fromkeys(decouplers))
    if not kinds:
        raise TuningError("no decoupler to tune; tunable: " + ", ".join(TUNABLE))
    for kind in kinds:
        if kind not in TUNABLE:
            what = (
                "has no parameters to tune"
                if kind in DECOUPLERS
                else "is not a decoupler"
            )
            raise TuningError(
                f"decoupler {kind!r} {what}; tunable: {', '.join(TUNABLE)}"
            )
    return kinds


def _check_count(name: str, value, least: int, what: str) -> None:
    """An integer >= ``least``, else :class:`InvalidParameter`."""
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        raise InvalidParameter(name, value, f"an integer >= {least} ({what})")
