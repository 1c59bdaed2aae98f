"""``mmnn study``: a study file's runs on Dask, then its figures and index page."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path


@dataclass
class StudyOutcome:
    """What :func:`study_report` did.

    Attributes:
        table: the results (a ``pyarrow.Table``, one row per run).
        summaries: the percentile table per decoupler.
        out: the results directory.
        index: the index page.
        wall_time_s: the whole command's time [s].
    """

    table: object
    summaries: object
    out: Path
    index: Path
    wall_time_s: float

    def summary_lines(self) -> list[str]:
        """What the command prints: the percentiles, the files, the time."""
        from ..studies.summary import percentile_markdown

        return [
            percentile_markdown(self.summaries),
            f"{self.table.num_rows} runs in {self.out / 'results.parquet'}; report: "
            f"{self.index}",
            f"total {self.wall_time_s:.1f} s",
        ]


def study_report(
    study_file,
    out: str | Path | None = None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    restart: bool = False,
    dashboard: str | None = None,
    progress=True,
    force: bool = False,
) -> StudyOutcome:
    """Run a study (what is missing of it), then write its figures and index.

    Args:
        study_file: the study file, or a loaded :class:`~mmnn.studies.Study`.
        out: the results directory; ``results/study/<name>`` by default.
        workers: local worker processes (default: the core count).
        scheduler: run on the Dask cluster at this address instead.
        restart: discard the results of a different study in ``out``.
        dashboard: the local cluster's dashboard address.
        progress: True for a bar on stderr, False, a tqdm bar, or a
            callback ``(done, total)`` of the runs.
        force: run a study past the limits of :mod:`mmnn.studies.limits`.

    Raises:
        StudyError: see :func:`mmnn.study`; also while another study runs
            into ``out`` (its figures and index are written under the same
            claim).
    """
    from ..outputs import check_output_directory
    from ..studies import load_study
    from ..studies.cluster import check_addresses
    from ..studies.engine import checked_study, claim_results
    from ..studies.index import study_index_html, write_index
    from ..studies.limits import check_study_size, check_workers, warn_short_window
    from ..studies.summary import percentile_table
    from ..visualization.study_figures import study_figures
    from ._run import default_out

    start = time.perf_counter()
    spec = load_study(study_file) if not hasattr(study_file, "identity") else study_file
    name = Path(spec.source or str(study_file)).stem
    out = Path(out) if out is not None else default_out("study", name)
    check_workers(workers, scheduler)
    check_addresses(scheduler, dashboard)
    check_study_size(spec, force)
    check_output_directory(out)
    warn_short_window(spec)
    with claim_results(out):
        table = checked_study(
            spec, out, workers, scheduler, restart, dashboard, progress
        )
        wall = time.perf_counter() - start
        summaries = percentile_table(table, spec.decouplers)
        figures = study_figures(table, spec, out)
        page = study_index_html(spec, summaries, figures, out, table.num_rows, wall)
        index = write_index(out, page)
    return StudyOutcome(table, summaries, out, index, wall)
