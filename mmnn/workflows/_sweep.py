"""``mmnn sweep-frequency``: the attenuation of a sinusoid against its frequency."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..experiments.frequency import DEFAULT_CASES, frequency_sweep
from ..outputs import OutputDirectory, check_output_directory
from ._progress import progress_bar
from ._run import default_out, scenario_with


@dataclass
class SweepOutcome:
    """What :func:`sweep_frequency` did.

    Attributes:
        sweep: the sweep (:class:`~mmnn.experiments.frequency.FrequencySweep`).
        out: the output directory.
        paths: the files written by name (``csv``, ``json``, ``figure``).
    """

    sweep: object
    out: Path
    paths: dict

    def summary_lines(self) -> list[str]:
        """What the command prints: the table and the files."""
        return [
            self.sweep.table(),
            f"results in {self.out / self.paths['csv'].name}, "
            f"{self.out / self.paths['json'].name}; plot "
            f"{self.out / self.paths['figure'].name}",
        ]


def sweep_frequency(
    scenario,
    out: str | Path | None = None,
    *,
    frequencies=None,
    cases=DEFAULT_CASES,
    duration: float | None = None,
    workers: int | None = None,
    progress=False,
) -> SweepOutcome:
    """Sweep a sinusoidal disturbance's frequency; write the table and its plot.

    Args:
        scenario: a scenario with a sinusoidal disturbance (name, file or
            loaded).
        out: the output directory; ``results/sweep-frequency/<name>`` by
            default.
        frequencies: the frequencies [Hz] (default: the sweep's own).
        cases: decoupler types (``none`` is always run).
        duration: override the runs' duration [s].
        workers: processes (default: the core count).
        progress: True for a bar, a tqdm bar, or a callback ``(done, total)``.
    """
    from ..studies.limits import check_workers
    from ..visualization import plot_attenuation

    check_workers(workers)
    scenario = scenario_with(scenario)
    out = check_output_directory(
        out if out is not None else default_out("sweep-frequency", scenario.name)
    )
    with progress_bar(progress, 0, "run", f"{scenario.name} frequencies") as bar:
        sweep = frequency_sweep(
            scenario,
            frequencies,
            cases,
            duration=duration,
            workers=workers,
            progress=bar.runs,
        )
    settings = {"command": "sweep-frequency", "scenario": scenario.name}
    with OutputDirectory(out, settings) as staged:
        paths = dict(sweep.write(staged.staging))
        figure = plot_attenuation(
            sweep.frequencies,
            sweep.attenuation,
            staged.staging / "attenuation.png",
            f"{scenario.name}: disturbance rejection vs frequency",
        )
        paths["figure"] = figure
    return SweepOutcome(sweep, out, paths)
