"""Study files: one scenario, a grid, Monte Carlo draws, the decouplers.

A study file (TOML) holds::

    scenario = "paper_a_realistic"      # a shipped name or a path
    decouplers = ["none", "rbf"]        # optional (default: the scenario's own)
    timeseries = true                   # optional: keep every run's log too
    [set]                               # optional: the same change for every run
    "duration" = 4.0
    [grid]                              # full factorial over dotted paths
    "disturbance.0.frequency" = [1.0, 2.0]
    [random]                            # Monte Carlo: `samples` draws per point
    samples = 2
    seed = 7
    [random.draw]                       # dotted path = distribution
    "seed" = { integers = [0, 1000] }

See ``docs/studies.md``. Everything is checked here, before any run: the
keys, each path against the scenario's fields, each draw against its
field's type.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..config import coerce, read_toml
from ..decouplers import DECOUPLERS
from ..errors import ScenarioError
from ..experiments.scenario import Scenario, load_scenario
from ..experiments.sweep import patched
from .draws import Distribution, read_distribution
from .errors import StudyError
from .paths import field_hint

#: Top-level keys of a study file.
KEYS = (
    "scenario",
    "description",
    "decouplers",
    "set",
    "grid",
    "random",
    "timeseries",
)
#: Keys of ``[random]``.
RANDOM_KEYS = ("samples", "seed", "draw")


@dataclass(frozen=True)
class Study:
    """A study as its file gives it, checked.

    Attributes:
        scenario: the base scenario (``extends`` resolved).
        decouplers: the decoupler types every point runs with.
        fixed: dotted-path changes made to every run (``[set]``).
        grid: per dotted path, the values of the full factorial (``[grid]``),
            in file order.
        samples: Monte Carlo samples per grid point (1 without ``[random]``).
        seed: the draws' seed (None without ``[random]``).
        draws: the ``[random.draw]`` distributions, in file order.
        description: free text for the report.
        timeseries: keep every run's log (``DIR/timeseries/<run_id>.npz``),
            not only its row.
        table: the file's content as parsed (what identifies the study).
        source: the file it was read from.
    """

    scenario: Scenario
    decouplers: tuple[str, ...]
    fixed: dict[str, object] = field(default_factory=dict)
    grid: dict[str, tuple] = field(default_factory=dict)
    samples: int = 1
    seed: int | None = None
    draws: tuple[Distribution, ...] = ()
    description: str = ""
    timeseries: bool = False
    table: dict = field(default_factory=dict)
    source: str | None = None

    @property
    def paths(self) -> tuple[str, ...]:
        """Every dotted path the study sets: fixed, grid, then drawn."""
        return (*self.fixed, *self.grid, *(d.path for d in self.draws))

    @property
    def n_points(self) -> int:
        """Number of grid points (1 without ``[grid]``)."""
        n = 1
        for values in self.grid.values():
            n *= len(values)
        return n

    @property
    def n_runs(self) -> int:
        """Grid points x samples x decouplers."""
        return self.n_points * self.samples * len(self.decouplers)

    def identity(self) -> str:
        """Canonical JSON of what the rows depend on: the file and its scenario."""
        from ..config import json_safe, to_table

        scenario = to_table(self.scenario)
        scenario.pop("source", None)
        content = {"study": self.table, "scenario": scenario}
        return json.dumps(json_safe(content), sort_keys=True)


def load_study(path: str | Path) -> Study:
    """Read and check a study file (a path, or the name of a shipped study).

    Shipped studies live beside this module (``robustness``).

    Raises:
        StudyError: a missing file, an unknown key, an unknown dotted path or
            decoupler, an empty grid or axis, ``samples`` <= 0, an unknown
            distribution, or a draw that does not fit its field.
    """
    path = Path(path)
    shipped = Path(__file__).resolve().parent / f"{path.name}.toml"
    if not path.is_file() and path.parent == Path() and shipped.is_file():
        path = shipped
    try:
        table = read_toml(path)
    except ScenarioError as err:
        raise StudyError(str(err).replace("scenario file", "study file")) from err
    base = path.parent / str(table.get("scenario", ""))
    return study_from_table(table, base if base.is_file() else None, str(path))


def study_from_table(table: Mapping, scenario_path=None, source=None) -> Study:
    """Check a parsed study file and build the :class:`Study`.

    Args:
        table: the parsed file.
        scenario_path: the scenario file, when ``table["scenario"]`` names
            one relative to the study file.
        source: where the table came from, for messages.
    """
    table = dict(table)
    where = source or "study"
    unknown = [k for k in table if k not in KEYS]
    if unknown:
        raise StudyError(
            f"{where}: unknown key {unknown[0]!r}; a study file takes {', '.join(KEYS)}"
        )
    if not isinstance(table.get("scenario"), str):
        raise StudyError(f'{where}: scenario = "NAME_OR_PATH" is required')
    try:
        scenario = load_scenario(scenario_path or table["scenario"])
    except ScenarioError as err:
        raise StudyError(f"{where}: scenario: {err}") from err
    decouplers = _decouplers(table.get("decouplers"), scenario, where)
    fixed = _changes(table.get("set", {}), "[set]")
    grid = _grid(table.get("grid"), where)
    samples, seed, draws = _random(table.get("random"))
    timeseries = table.get("timeseries", False)
    if not isinstance(timeseries, bool):
        raise StudyError(
            f"{where}: timeseries: expected true or false, got {timeseries!r}"
        )
    study = Study(
        scenario=scenario,
        decouplers=decouplers,
        fixed=fixed,
        grid=grid,
        samples=samples,
        seed=seed,
        draws=draws,
        description=str(table.get("description", "")),
        timeseries=timeseries,
        table=table,
        source=source,
    )
    _check_paths(study)
    _check_against_scenario(study)
    return study


def _decouplers(value, scenario: Scenario, where: str) -> tuple[str, ...]:
    if value is None:
        return (scenario.decoupler.kind,)
    if not isinstance(value, list) or not value:
        raise StudyError(f"{where}: decouplers must be a non-empty list of types")
    for name in value:
        if name not in DECOUPLERS:
            raise StudyError(
                f"{where}: decouplers: {name!r} is not one of {', '.join(DECOUPLERS)}"
            )
    if len(set(value)) != len(value):
        raise StudyError(f"{where}: decouplers: {value} names a type twice")
    return tuple(value)


def _changes(table, where: str) -> dict[str, object]:
    if not isinstance(table, Mapping):
        raise StudyError(f'{where}: expected a table of "dotted.path" = value')
    out = {}
    for path, value in table.items():
        out[path] = _typed(path, value, where)
    return out


def _grid(table, where: str) -> dict[str, tuple]:
    if table is None:
        return {}
    if not isinstance(table, Mapping) or not table:
        raise StudyError(
            f'{where}: [grid] is empty; give at least one "dotted.path" = [values]'
        )
    out = {}
    for path, values in table.items():
        if not isinstance(values, list) or not values:
            raise StudyError(
                f"[grid] {path}: expected a non-empty list of values, got {values!r}"
            )
        out[path] = tuple(_typed(path, v, f"[grid] {path}") for v in values)
    return out


def _random(table) -> tuple[int, int | None, tuple[Distribution, ...]]:
    if table is None:
        return 1, None, ()
    if not isinstance(table, Mapping):
        raise StudyError("[random]: expected a table with samples, seed and draw")
    unknown = [k for k in table if k not in RANDOM_KEYS]
    if unknown:
        raise StudyError(
            f"[random] {unknown[0]}: unknown key; [random] takes "
            f"{', '.join(RANDOM_KEYS)}"
        )
    samples = table.get("samples")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples <= 0:
        raise StudyError(f"[random] samples: expected an integer > 0, got {samples!r}")
    seed = table.get("seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise StudyError(
            f"[random] seed: required, an integer >= 0 (the draws' seed); got {seed!r}"
        )
    draw = table.get("draw")
    if not isinstance(draw, Mapping) or not draw:
        raise StudyError(
            '[random.draw]: give at least one "dotted.path" = { distribution = [...] }'
        )
    draws = tuple(
        read_distribution(path, entry, field_hint(path)) for path, entry in draw.items()
    )
    return samples, seed, draws


def _typed(path: str, value, where: str):
    """``value`` as the field at ``path`` holds it (3 -> 3.0 on a float field)."""
    _reserved(path)
    try:
        return coerce(value, field_hint(path), f"{where}:")
    except StudyError:
        raise
    except ScenarioError as err:
        raise StudyError(str(err)) from err


def _reserved(path: str) -> None:
    if path == "decoupler.type":
        raise StudyError(
            "decoupler.type: the decoupler of a run is set by decouplers = [...]"
        )


def _check_paths(study: Study) -> None:
    """Each path once; a type's path only if a run has that type."""
    seen: dict[str, str] = {}
    groups = {"[set]": study.fixed, "[grid]": study.grid}
    groups["[random.draw]"] = {d.path: None for d in study.draws}
    for group, paths in groups.items():
        for path in paths:
            _reserved(path)
            if path in seen:
                raise StudyError(f"{path}: set in both {seen[path]} and {group}")
            seen[path] = group
            parts = path.split(".")
            if len(parts) > 2 and parts[0] == "decoupler" and parts[1] in DECOUPLERS:
                if parts[1] not in study.decouplers:
                    raise StudyError(
                        f"{path}: applies to {parts[1]} runs only, and the study "
                        f"runs {', '.join(study.decouplers)}"
                    )


def _check_against_scenario(study: Study) -> None:
    """The first run of each decoupler, applied to the scenario (paths it lacks).

    A path can name a real setting that this scenario does not have (a
    payload's mass when it has no ``[plant.payload]``); each value is then
    checked again, run by run, when the runs are built.
    """
    values = dict(study.fixed)
    values.update({path: options[0] for path, options in study.grid.items()})
    values.update({d.path: d.draw(study.seed or 0, 0) for d in study.draws})
    for decoupler in study.decouplers:
        try:
            patched(study.scenario, {**values, "decoupler.type": decoupler})
        except ScenarioError as err:
            raise StudyError(
                f"{study.source or 'study'}: on scenario {study.scenario.name}: {err}"
            ) from err
