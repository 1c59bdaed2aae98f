"""``mmnn paper``: the paper's experiments with every decoupler, on one cluster.

Everything is written into a staging directory and moved into the output
when complete, ``summary.json`` and ``index.html`` last; an interrupted
command leaves the previous output as it was. With more than one worker
the cluster is started first: its workers start (and import their tasks'
modules) while this process loads the scenarios.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path

from .. import terminal
from ..experiments import paper as experiments
from ..experiments import paper_summary, run_paper, write_paper
from ..experiments.paper import paper_summary_markdown, supervised_runs
from ..experiments.tables import headline_lines, notes_line
from ..outputs import OutputDirectory, check_output_directory
from ._progress import progress_bar

#: Where :func:`paper` writes when no output directory is given.
DEFAULT_OUT = Path("results/paper")

#: What ``mmnn paper``'s workers import as they start: the modules of their
#: tasks (the runs, and the figures).
WORKER_MODULES = ("mmnn.experiments.paper", "mmnn.visualization.figures")


@dataclass
class PaperOutcome:
    """What :func:`paper` did.

    Attributes:
        out: the output directory.
        summary: the content of ``summary.json``.
        figures: the figures by key.
        report: the report (:class:`~mmnn.visualization.report.PaperReport`).
        wall_time_s: the whole command's time [s].
        notes: the supervisor's actions, the divergences and the warnings
            not printed, in one line (their list is in ``summary.md``), or
            None.
    """

    out: Path
    summary: dict
    figures: dict
    report: object
    wall_time_s: float
    notes: str | None = None

    def summary_lines(self, tables: bool = False) -> list[str]:
        """What the command prints: the headline, the files, the time.

        Args:
            tables: every table of ``summary.md`` instead of the headline
                (experiments A and B under realistic sensors:
                :func:`~mmnn.experiments.tables.headline_lines`).
        """
        if tables:
            lines = [paper_summary_markdown(self.summary).rstrip("\n")]
        else:
            lines = headline_lines(self.summary)
        if self.notes is not None:
            lines.append(self.notes)
        lines.append(
            f"every table: {self.out / 'summary.md'}"
            + ("" if tables else " (or --tables)")
        )
        lines.append(f"report: {self.out / self.report.index.name}")
        animation = self.report.animation
        if animation is not None:
            lines.append(
                f"beside it: {len(self.figures)} figures in figures/, "
                f"{animation.path.name} ({animation.size_mb:.2f} MB)"
            )
        else:
            lines.append(f"{len(self.figures)} figures in {self.out / 'figures'}/")
        lines.append(f"total {self.wall_time_s:.1f} s")
        return lines


def paper(
    out: str | Path | None = None,
    *,
    duration: float | None = None,
    workers: int | None = None,
    timeseries: bool = False,
    scenarios=None,
    cases=None,
    progress=False,
) -> PaperOutcome:
    """Reproduce the paper's experiments A and B with every decoupler.

    Args:
        out: the output directory (default: :data:`DEFAULT_OUT`).
        duration: shorter runs for a quick look [s] (not the reported
            numbers).
        workers: processes (default: the core count; 1: here).
        timeseries: also write every run's ``timeseries.npz``.
        scenarios: scenario names or files (default: the paper's,
            :data:`~mmnn.experiments.paper.PAPER_SCENARIOS`).
        cases: decoupler types (default:
            :data:`~mmnn.experiments.paper.PAPER_CASES`).
        progress: True for a bar on stderr, a tqdm bar, or a callback
            ``(done, total)`` of the scenarios.
    """
    from ..studies.cluster import default_workers, study_client
    from ..studies.limits import check_workers

    check_workers(workers)
    out = check_output_directory(DEFAULT_OUT if out is None else out)
    start = time.perf_counter()
    workers = default_workers() if workers is None else workers
    settings = {"command": "paper", "duration": duration}
    with contextlib.ExitStack() as stack:
        # entered first, left last: on a failure or Ctrl-C the workers are
        # stopped before what they staged is discarded, so none writes after
        staged = stack.enter_context(
            OutputDirectory(out, settings, last=("summary.json", "index.html"))
        )
        client = None
        if workers > 1:  # its workers start while this process loads the scenarios
            client = stack.enter_context(
                study_client(workers, preload=WORKER_MODULES, wait=False)
            )
        summary, figures, report, notes = _write(
            staged.staging,
            duration,
            client,
            timeseries,
            tuple(experiments.PAPER_SCENARIOS if scenarios is None else scenarios),
            tuple(experiments.PAPER_CASES if cases is None else cases),
            progress,
        )
    wall = time.perf_counter() - start
    return PaperOutcome(out, summary, figures, report, wall, notes)


def _write(staging: Path, duration, client, timeseries, scenarios, cases, progress):
    """The runs, files, figures and report into the staging directory."""
    from ..visualization.figures import scenario_drawings
    from ..visualization.report import ANIMATION, animation_part, write_paper_report

    # each run's files and each scenario's figures are written into the
    # staging directory by the worker that ran them, as they are done
    with progress_bar(progress, len(scenarios), "scenario", "mmnn paper") as bar:
        results = run_paper(
            progress=bar.runs,
            duration=duration,
            scenarios=scenarios,
            cases=cases,
            workers=1 if client is None else None,
            out_dir=staging,
            after=(*scenario_drawings(staging), partial(animation_part, staging)),
            client=client,
            timeseries=timeseries,
            keep_logs=False,
        )
    drawn = {
        key: path
        for parts in results.after.values()
        for part in parts
        for key, path in part.items()
    }
    recording = drawn.pop(ANIMATION, None)
    summary = paper_summary(results)
    digest = terminal.active_digest()
    warnings = digest.details() if digest is not None else ()
    write_paper(results, staging, runs=False, warnings=warnings)
    report = write_paper_report(results, staging, drawn, summary, animation=recording)
    repeated = digest.repeated() if digest is not None else 0
    notes = notes_line(summary, supervised_runs(results), repeated)
    return summary, drawn, report, notes
