"""What :func:`~mmnn.tuning.tune` found, and the files ``mmnn tune`` writes.

- ``tuned.toml`` (one scenario) or ``tuned_<name>.toml`` per scenario
  (several: the same shared tables in each, each extending its own
  scenario): ``extends`` the scenario (a shipped one by name, a file by its
  absolute path) and holds each tuned ``[decoupler.<type>]`` table, only
  the keys the tuning set (the rest merges from the scenario);
- ``tuning.json``: every run's scores, the margin checks, the chosen
  settings, the tuning and reporting seeds, and the reporting runs;
- ``tuning.md``: per scenario and decoupler, the reduction (RMS error of
  ``none`` over the decoupler's) on the reporting seed, untuned (the type's
  defaults), as the scenario gives it (its own table, where it has one),
  tuned, and the floor's, with the tuned share of the floor in decibels
  ``f = log(tuned) / log(floor)``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from .._version import __version__
from ..config import json_safe
from ..errors import ScenarioError
from ..resources import scenario_dir


@dataclass
class TuneOutcome:
    """The result of :func:`~mmnn.tuning.tune`.

    Attributes:
        scenarios: the scenarios, as given (their seeds are the reporting
            seeds).
        tuning_seeds: the seed each was tuned on.
        budget: runs per decoupler per scenario.
        tunings: per decoupler, its :class:`~mmnn.tuning.run.DecouplerTuning`.
        baselines: the no-decoupler RMS error per scenario on the tuning
            seed [m].
        baseline_runs: those runs' metrics.
        report: per scenario, the reporting seed's runs (see
            :mod:`mmnn.tuning.run`).
    """

    scenarios: list
    tuning_seeds: list[int]
    budget: int
    tunings: dict
    baselines: list[float]
    baseline_runs: list[dict]
    report: list[dict]

    @property
    def chosen(self) -> dict:
        """The chosen setting per decoupler (those with one)."""
        return {k: t.chosen for k, t in self.tunings.items() if t.chosen is not None}

    def toml_names(self) -> list[str]:
        """The tuned scenario files' names, in the scenarios' order."""
        if len(self.scenarios) == 1:
            return ["tuned.toml"]
        names, seen = [], set()
        for i, scenario in enumerate(self.scenarios):
            name = f"tuned_{_slug(scenario.name)}.toml"
            if name in seen:
                name = f"tuned_{_slug(scenario.name)}_{i}.toml"
            seen.add(name)
            names.append(name)
        return names

    def tuned_toml(self, index: int = 0) -> str:
        """The text of scenario ``index``'s tuned file.

        Raises:
            ScenarioError: the scenario was not read from a file (there is
                nothing to extend).
        """
        scenario = self.scenarios[index]
        others = [s.name for s in self.scenarios if s is not scenario]
        shared = f"; one setting shared with {', '.join(others)}" if others else ""
        lines = [
            f"# Tuned by `mmnn tune` (mmnn {__version__}) on seed "
            f"{self.tuning_seeds[index]}, reported on seed {scenario.seed}{shared}.",
            f"# At most {self.budget} runs per decoupler per scenario; tuning.json "
            "holds every run, tuning.md the table.",
            f"extends = {json.dumps(extends_of(scenario))}",
        ]
        for kind, tuning in self.tunings.items():
            lines.append("")
            if tuning.chosen is None:
                lines.append(
                    f"# [decoupler.{kind}]: not tuned ({tuning.selection.outcome})"
                )
                continue
            lines.append(f"[decoupler.{kind}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in tuning.chosen.items()]
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict:
        """Everything, for ``tuning.json``."""
        return json_safe(
            {
                "mmnn_version": __version__,
                "budget_runs_per_decoupler_per_scenario": self.budget,
                "scenarios": [
                    {
                        "name": s.name,
                        "source": s.source,
                        "reporting_seed": s.seed,
                        "tuning_seed": seed,
                        "tuning_none_rms_error_m": base,
                        "tuning_none_run": run,
                    }
                    for s, seed, base, run in zip(
                        self.scenarios,
                        self.tuning_seeds,
                        self.baselines,
                        self.baseline_runs,
                        strict=True,
                    )
                ],
                "chosen": self.chosen,
                "decouplers": [t.to_dict() for t in self.tunings.values()],
                "report": self.report,
            }
        )

    def table_rows(self) -> list[dict]:
        """One row per scenario and decoupler: the reporting seed's reductions."""
        rows = []
        for entry in self.report:
            floor = entry["runs"]["floor"]["floor"]["reduction"]
            for kind, tuning in self.tunings.items():
                runs = entry["runs"].get(kind, {})
                tuned = runs.get("tuned", {}).get("reduction")
                rows.append(
                    {
                        "scenario": entry["scenario"],
                        "seed": entry["seed"],
                        "decoupler": kind,
                        "none_rms_m": entry["none_rms_m"],
                        "untuned": runs.get("untuned", {}).get("reduction"),
                        "given": runs.get("given", {}).get("reduction"),
                        "tuned": tuned,
                        "floor": floor,
                        "f": _share(tuned, floor),
                        "setting": tuning.chosen,
                    }
                )
        return rows

    def table_markdown(self) -> str:
        """``tuning.md``'s table (reductions, ``x``; ``-``: not run or diverged)."""
        lines = [
            "| scenario (seed) | none [µm] | decoupler | untuned | scenario's table "
            "| tuned | floor | f tuned | tuned setting |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in self.table_rows():
            setting = (
                ", ".join(f"{k} = {_toml_value(v)}" for k, v in r["setting"].items())
                if r["setting"]
                else "(none chosen)"
            )
            none = r["none_rms_m"]
            lines.append(
                f"| {r['scenario']} ({r['seed']}) | "
                f"{'-' if none is None else format(none * 1e6, '.4g')} | "
                f"{r['decoupler']} | "
                f"{_x(r['untuned'])} | {_x(r['given'])} | {_x(r['tuned'])} | "
                f"{_x(r['floor'])} | "
                f"{'-' if r['f'] is None else format(r['f'], '.2f')} | {setting} |"
            )
        seeds = ", ".join(
            f"{s.name}: tuned on {seed}, reported on {s.seed}"
            for s, seed in zip(self.scenarios, self.tuning_seeds, strict=True)
        )
        return (
            "Reduction = RMS error of `none` / RMS error, on the reporting seed "
            f"({seeds}); f = log(tuned) / log(floor).\n\n" + "\n".join(lines) + "\n"
        )

    def summary_lines(self) -> list[str]:
        """What ``mmnn tune`` prints: the table and each decoupler's runs."""
        lines = [self.table_markdown()]
        for kind, t in self.tunings.items():
            lines.append(
                f"{kind}: {t.runs_per_scenario} runs per scenario, "
                f"{len(t.selection.margins)} margin check(s): {t.selection.outcome}"
            )
        return lines

    def write(self, directory: str | Path) -> dict:
        """Write the files into ``directory`` (a staging directory).

        Returns:
            The paths written, by name.
        """
        directory = Path(directory)
        paths = {}
        for i, name in enumerate(self.toml_names()):
            paths[name] = directory / name
            paths[name].write_text(self.tuned_toml(i), encoding="utf-8")
        paths["tuning.json"] = directory / "tuning.json"
        paths["tuning.json"].write_text(
            json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8"
        )
        paths["tuning.md"] = directory / "tuning.md"
        paths["tuning.md"].write_text(self.table_markdown(), encoding="utf-8")
        return paths


def extends_of(scenario) -> str:
    """What a file extending ``scenario`` names: a shipped name, or its path.

    A scenario changed after it was read (``Scenario.replace``, a sweep's
    patch) still names the file it was read from: the tuned file extends
    that file, without the changes.

    Raises:
        ScenarioError: the scenario was not read from a file.
    """
    if scenario.source is None:
        raise ScenarioError(
            f"scenario {scenario.name!r} was not read from a file; the tuned "
            "scenario extends a file (save it as TOML first)"
        )
    path = Path(scenario.source).resolve()
    if path.parent == scenario_dir().resolve():
        return path.stem
    return str(path)


def _toml_value(value) -> str:
    """A TOML literal of a table value (a number, a string, a boolean)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _share(tuned: float | None, floor: float | None) -> float | None:
    """``log(tuned) / log(floor)``, the share of the floor in decibels."""
    if tuned is None or floor is None or floor <= 1.0 or not math.isfinite(tuned):
        return None
    return math.log(tuned) / math.log(floor)


def _x(value: float | None) -> str:
    """A reduction as ``12.3x``; ``-`` when there is none."""
    return "-" if value is None else f"{value:.3g}x"


def _slug(name: str) -> str:
    """A file-name part of a scenario's name."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)
