"""Read back what ``mmnn run --out DIR`` wrote: the run, its twin, its arm.

The arm is rebuilt from ``DIR/metrics.json``: its ``settings`` with the
scenario file it was read from (``scenario_file``, so that relative URDF
paths resolve where they did), and the URDF files it was built from
(``model_files``) are checked first: each one must still exist and have the
sha256 recorded with the run. A file that has changed since would draw
another arm under the run's joint angles; it is refused, naming the file
and both hashes. The arm is then built from exactly those files.
"""

from __future__ import annotations

import dataclasses
import json
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import MmnnError
from ..outputs import sha256_of
from ..simulation import SimulationLog

if TYPE_CHECKING:
    from ..experiments.scenario import Scenario

__all__ = [
    "ModelFileChanged",
    "ResultDir",
    "TwinMismatch",
    "read_result_dir",
    "result_scenario",
    "verify_model_files",
]


class ModelFileChanged(MmnnError):
    """A file a run's arm was built from is missing or differs from the run's.

    Attributes:
        role: its key in ``model_files`` (``"urdf"``, ``"macro"``, ``"mini"``).
        path: the file.
        recorded: its sha256 when the run was made.
        actual: its sha256 now, or None when it is missing.
    """

    def __init__(self, role: str, path: str, recorded: str, actual: str | None):
        self.role = role
        self.path = path
        self.recorded = recorded
        self.actual = actual
        now = "is missing" if actual is None else f"now has sha256 {actual}"
        super().__init__(
            f"the {role} file {path} {now}, but the run was computed with "
            f"sha256 {recorded}; refusing to draw the run on another arm "
            "(restore the file, or run the scenario again)"
        )


class TwinMismatch(MmnnError):
    """The twin run was computed on another arm than the run."""


@dataclass(frozen=True)
class ResultDir:
    """A run read back from its output directory.

    Attributes:
        folder: the directory.
        log: the run.
        twin: the run to show beside it (the baseline, or the one asked
            for), or None.
        scenario: the run's settings, with its files resolved.
        verified: True when the arm's files were recorded and match.
    """

    folder: Path
    log: SimulationLog
    twin: SimulationLog | None
    scenario: Scenario
    verified: bool


def verify_model_files(recorded: Mapping[str, Mapping]) -> None:
    """Require every recorded file to exist with its recorded sha256.

    Args:
        recorded: ``metrics.json["model_files"]``: role -> ``{"path",
            "sha256"}``; a library robot (``"sha256": None``) is not a file
            and is skipped.

    Raises:
        ModelFileChanged: a file is missing or its content changed.
        MmnnError: the record is malformed.
    """
    for role, entry in recorded.items():
        if not isinstance(entry, Mapping) or "path" not in entry:
            raise MmnnError(f"model_files[{role!r}] = {entry!r} has no 'path'")
        expected = entry.get("sha256")
        if expected is None:
            continue
        path = Path(entry["path"])
        actual = sha256_of(path) if path.is_file() else None
        if actual != expected:
            raise ModelFileChanged(role, str(path), expected, actual)


def result_scenario(metrics_path: str | Path):
    """The scenario a run was made with, rebuilt from its ``metrics.json``.

    The recorded model files are verified (:func:`verify_model_files`) and
    the arm's paths point at them.

    Returns:
        ``(scenario, verified)``; ``verified`` is False for an older
        ``metrics.json`` that records no model files (a warning says so).

    Raises:
        ModelFileChanged: a model file changed since the run.
        MmnnError: the file is unreadable or records no settings.
        ScenarioError: the settings are not a valid scenario.
    """
    from ..experiments.scenario import scenario_from_table

    metrics_path = Path(metrics_path)
    try:
        data = json.loads(metrics_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise MmnnError(f"cannot read {metrics_path}: {err}") from err
    settings = data.get("settings") if isinstance(data, dict) else None
    if not isinstance(settings, dict):
        raise MmnnError(f"{metrics_path} has no 'settings' to rebuild the arm from")
    recorded = data.get("model_files")
    if recorded is not None:
        if not isinstance(recorded, Mapping):
            raise MmnnError(f"{metrics_path}: 'model_files' is not a table")
        verify_model_files(recorded)
    table = dict(settings)
    table["source"] = data.get("scenario_file")
    scenario = scenario_from_table(table, str(metrics_path))
    if recorded is None:
        warnings.warn(
            f"{metrics_path} records no model files: the arm is rebuilt from its "
            "settings without checking that its URDF is the run's",
            stacklevel=2,
        )
        return scenario, False
    files = {
        role: str(entry["path"])
        for role, entry in recorded.items()
        if entry.get("sha256") is not None
        and role in {f.name for f in dataclasses.fields(scenario.model)}
    }
    model = dataclasses.replace(scenario.model, **files)
    return dataclasses.replace(scenario, model=model), True


def _twin_files(path: Path) -> Mapping | None:
    """``model_files`` of the run beside a twin's time series, if recorded."""
    metrics = path.parent / "metrics.json"
    try:
        return json.loads(metrics.read_text(encoding="utf-8")).get("model_files")
    except (OSError, ValueError, AttributeError):
        return None


def read_result_dir(
    result_dir: str | Path, twin: str | Path | None = None
) -> ResultDir:
    """Read the run an ``mmnn run --out DIR`` wrote, and its arm's settings.

    Reads ``DIR/timeseries.npz`` (or ``timeseries_partial.npz`` of a run that
    diverged), the twin from ``DIR/baseline_timeseries.npz`` when present,
    and the settings from ``DIR/metrics.json`` (see :func:`result_scenario`;
    when that is missing, from the shipped scenario the log names).

    Args:
        result_dir: the run's output directory.
        twin: another run to show as the twin: a directory holding
            ``timeseries.npz`` or an ``.npz`` file (e.g. the ``none`` case
            of ``mmnn paper``); overrides the baseline.

    Raises:
        MmnnError: no time series in the directory, or no way to know the arm.
        ModelFileChanged: the arm's URDF changed since the run.
        TwinMismatch: the twin was computed on other model files.
    """
    from ..experiments import load_scenario

    folder = Path(result_dir)
    candidates = [folder / "timeseries.npz", folder / "timeseries_partial.npz"]
    found = next((c for c in candidates if c.is_file()), None)
    if found is None:
        raise MmnnError(
            f"{folder} holds no timeseries.npz (is it the --out directory of "
            "`mmnn run`, or a case of `mmnn paper --timeseries`?)"
        )
    log = SimulationLog.load(found)
    metrics = folder / "metrics.json"
    if metrics.is_file():
        scenario, verified = result_scenario(metrics)
    elif "scenario" in log.meta:
        scenario, verified = load_scenario(log.meta["scenario"]), False
    else:
        raise MmnnError(f"{folder}: no metrics.json and the log names no scenario")
    twin_log = None
    if twin is not None:
        twin_path = Path(twin)
        if twin_path.is_dir():
            twin_path = twin_path / "timeseries.npz"
        if not twin_path.is_file():
            raise MmnnError(f"twin {twin}: no such time series ({twin_path})")
        mine, theirs = _twin_files(found), _twin_files(twin_path)
        if mine is not None and theirs is not None and _hashes(mine) != _hashes(theirs):
            raise TwinMismatch(
                f"twin {twin_path} was computed on {_hashes(theirs)}, the run on "
                f"{_hashes(mine)}: not the same arm"
            )
        twin_log = SimulationLog.load(twin_path)
    elif (folder / "baseline_timeseries.npz").is_file():
        twin_log = SimulationLog.load(folder / "baseline_timeseries.npz")
    return ResultDir(folder, log, twin_log, scenario, verified)


def _hashes(files: Mapping) -> dict:
    return {
        role: entry.get("sha256") or entry.get("path")
        for role, entry in files.items()
        if isinstance(entry, Mapping)
    }
