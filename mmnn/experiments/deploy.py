"""The controller of a scenario, to deploy: :meth:`mmnn.Controller.from_scenario`.

Building it needs the scenario's full model, to cut the mini's knowledge out
of it; the controller itself holds only the mini's own model, and it is the
same object a simulation of the scenario runs.
"""

from __future__ import annotations

from pathlib import Path

from ..controllers import Controller
from ..decouplers import DECOUPLERS
from ..errors import ScenarioError
from .build import build_experiment
from .scenario import Scenario, load_scenario
from .sweep import patched


def controller_for(scenario: str | Path | Scenario, **changes) -> Controller:
    """The scenario's :class:`mmnn.Controller`, for one environment.

    Args:
        scenario: a shipped scenario's name, a scenario file, or a
            :class:`~mmnn.experiments.Scenario`.
        **changes: settings to change first, by dotted path (keyword
            arguments with ``__`` for the dots, e.g. ``decoupler__type="dob"``).

    Raises:
        ScenarioError: the scenario runs a privileged reference (the oracle,
            the floor), which no real cell can run.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if changes:
        scenario = patched(
            scenario, {key.replace("__", "."): value for key, value in changes.items()}
        )
    kind = scenario.decoupler.kind
    if DECOUPLERS[kind].privileged:
        raise ScenarioError(
            f"[decoupler] type: {kind!r} is a privileged reference (it needs the "
            "true plant); a controller to deploy runs one of "
            f"{', '.join(k for k, e in DECOUPLERS.items() if not e.privileged)}"
        )
    return build_experiment(scenario).controller
