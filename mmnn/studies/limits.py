"""Sanity limits: a study's size, and the worker count, checked before any work.

A study's size is estimated from its file alone (grid points x samples x
decouplers, each run's steps), before a run is planned or a cluster
started, so that a typing slip (``samples = 1000000000``) costs nothing:

- runs: at most :data:`MAX_RUNS`;
- compute: at most :data:`MAX_CORE_HOURS` core-hours, at
  :data:`STEP_COST_S` per run-step (the batched loop's measured cost, a
  little above it);
- disk: at most :data:`MAX_DISK_BYTES`, at :data:`ROW_BYTES` per run's
  part and, with ``timeseries = true``, :data:`LOG_STEP_BYTES` per step of
  its log.

Past any of them the study is refused unless ``force`` (``--force``) is
given. A local cluster takes at most :data:`WORKERS_PER_CORE` workers per
core (more only thrash); a larger one is an existing cluster
(``--scheduler``).
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass

from ..errors import MmnnError
from .cluster import default_workers
from .errors import StudyError
from .spec import Study

logger = logging.getLogger(__name__)

#: Most runs a study may have without ``--force``.
MAX_RUNS = 200_000
#: Most estimated compute without ``--force`` [core-hours].
MAX_CORE_HOURS = 48.0
#: Most estimated disk without ``--force`` [bytes].
MAX_DISK_BYTES = 20e9
#: Estimated cost of one run-step on one core [s] (measured 34-39 us batched).
STEP_COST_S = 50e-6
#: Estimated size of one run's part in ``results.parquet`` [bytes].
ROW_BYTES = 16_000
#: Estimated size of one step of a kept log (``timeseries = true``) [bytes].
LOG_STEP_BYTES = 400
#: Most local workers per core.
WORKERS_PER_CORE = 4


@dataclass(frozen=True)
class StudySize:
    """What a study will cost, estimated from its file.

    Attributes:
        runs: grid points x samples x decouplers.
        steps: control steps of the longest run.
        core_hours: estimated compute [core-hours].
        disk_bytes: estimated results size [bytes].
    """

    runs: int
    steps: int
    core_hours: float
    disk_bytes: float

    def describe(self) -> str:
        """``1,000 runs of 2,000 steps, about 0.03 core-hours and 16 MB``."""
        return (
            f"{self.runs:,} runs of {self.steps:,} steps, about "
            f"{self.core_hours:.3g} core-hours and {_bytes(self.disk_bytes)}"
        )


def study_size(spec: Study) -> StudySize:
    """Estimate a study's runs, compute and disk from its file alone."""
    duration = _largest(spec, "duration", spec.scenario.duration)
    dt = _smallest(spec, "dt", spec.scenario.dt)
    steps = math.ceil(duration / dt) if dt > 0 else 0
    runs = spec.n_runs
    core_hours = runs * steps * STEP_COST_S / 3600.0
    disk = runs * ROW_BYTES
    if spec.timeseries:
        disk += runs * steps * LOG_STEP_BYTES
    return StudySize(runs, steps, core_hours, float(disk))


def check_study_size(spec: Study, force: bool = False) -> StudySize:
    """Refuse a study past the limits of this module, unless ``force``.

    Returns:
        The estimate.

    Raises:
        StudyError: past a limit and not ``force``; names the limit.
    """
    size = study_size(spec)
    over = []
    if size.runs > MAX_RUNS:
        over.append(f"more than {MAX_RUNS:,} runs")
    if size.core_hours > MAX_CORE_HOURS:
        over.append(f"more than {MAX_CORE_HOURS:g} core-hours")
    if size.disk_bytes > MAX_DISK_BYTES:
        over.append(f"more than {_bytes(MAX_DISK_BYTES)} of results")
    if over and not force:
        raise StudyError(
            f"{spec.source or 'study'}: {size.describe()}: {' and '.join(over)} "
            "(mmnn.studies.limits); check its grid and samples, or pass --force"
        )
    return size


def check_workers(
    workers, scheduler: str | None = None, option: str = "--workers"
) -> None:
    """Refuse a worker count below 1, or above the cores' share of a local cluster.

    Args:
        workers: the count asked for (None: the default).
        scheduler: an existing cluster's address (its workers are its own).
        option: the option's name, for the message.

    Raises:
        StudyError: not an integer >= 1, or more than :data:`WORKERS_PER_CORE`
            per core on a local cluster.
    """
    if workers is None:
        return
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise StudyError(f"{option}: expected an integer >= 1, got {workers!r}")
    cores = default_workers()
    if scheduler is None and workers > WORKERS_PER_CORE * cores:
        raise StudyError(
            f"{option} {workers}: more than {WORKERS_PER_CORE} per core on this "
            f"machine ({cores} cores); for a larger cluster start one and pass "
            "--scheduler"
        )


def warn_short_window(spec: Study) -> str | None:
    """Warn (one line) if a run's window holds under 3 periods of its sinusoid.

    The study's shortest metrics window against its lowest sinusoid
    frequency: the scenario's (with ``[set]``), a grid's values, a draw's
    lower bound (:mod:`mmnn.experiments.window`).
    """
    from ..experiments.sweep import patched
    from ..experiments.window import short_window

    try:
        scenario = patched(spec.scenario, spec.fixed) if spec.fixed else spec.scenario
    except MmnnError:
        return None  # refused later, with its own message
    # per sinusoid entry, the values its runs take: a grid's or a draw's
    # replace the scenario's own
    taken = {
        i: [d.frequency]
        for i, d in enumerate(scenario.disturbance)
        if d.type == "sinusoid"
    }
    for path, values in spec.grid.items():
        if _FREQUENCY.fullmatch(path):
            taken[_entry(path)] = [v for v in values if isinstance(v, int | float)]
    for draw in spec.draws:
        if _FREQUENCY.fullmatch(draw.path) and draw.kind in ("uniform", "choice"):
            low = min(draw.args[:2] if draw.kind == "uniform" else draw.args)
            taken[_entry(draw.path)] = [low]
    frequencies = [f for values in taken.values() for f in values]
    windows = [scenario.metrics_window, *spec.grid.get("metrics_window", ())]
    window = min(windows, key=lambda w: float(w[1]) - float(w[0]))
    text = short_window(window, frequencies)
    if text is not None:
        logger.warning("%s", text)
    return text


_FREQUENCY = re.compile(r"disturbance\.(\d+)\.frequency")


def _entry(path: str) -> int:
    return int(_FREQUENCY.fullmatch(path).group(1))


def _values(spec: Study, path: str) -> list:
    values = list(spec.grid.get(path, ()))
    if path in spec.fixed:
        values.append(spec.fixed[path])
    return [float(v) for v in values if isinstance(v, int | float)]


def _largest(spec: Study, path: str, default: float) -> float:
    drawn = any(d.path == path for d in spec.draws)
    values = _values(spec, path) or [default]
    return max(values) if not drawn else max(*values, default)


def _smallest(spec: Study, path: str, default: float) -> float:
    values = _values(spec, path) or [default]
    return min(values)


def _bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"
