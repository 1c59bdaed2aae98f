"""``mmnn tune``: the league's tuning for any scenarios, and its files."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..outputs import OutputDirectory, check_output_directory
from ._progress import progress_bar


@dataclass
class TuneRunOutcome:
    """What :func:`tune` did.

    Attributes:
        outcome: the tuning (:class:`~mmnn.tuning.TuneOutcome`).
        out: the output directory.
        paths: the files written, by name.
    """

    outcome: object
    out: Path
    paths: dict

    def summary_lines(self) -> list[str]:
        """What the command prints: the table, the runs, the files."""
        tomls = [p for name, p in self.paths.items() if name.endswith(".toml")]
        return [
            *self.outcome.summary_lines(),
            f"tuned scenario(s): {', '.join(str(p) for p in tomls)}; every run in "
            f"{self.paths['tuning.json']}",
        ]


def tune(
    scenarios,
    out: str | Path,
    *,
    decouplers: Sequence[str] | None = None,
    budget: int = 30,
    workers: int | None = None,
    scheduler: str | None = None,
    tuning_seed: int | None = None,
    progress=False,
) -> TuneRunOutcome:
    """Tune decouplers on scenarios; write the tuned scenario, record and table.

    Args:
        scenarios: a scenario (shipped name or file) or several (one setting
            shared by all; then one ``tuned_<name>.toml`` each).
        out: the output directory (replaced as a whole, atomically).
        decouplers: the types to tune (default: every tunable one).
        budget: runs per decoupler per scenario.
        workers: local Dask worker processes (default: the core count).
        scheduler: the address of a running Dask scheduler instead.
        tuning_seed: the tuning runs' seed (default: each scenario's + 1).
        progress: True for a bar, a tqdm bar, or a callback ``(done, total)``.

    See :func:`mmnn.tuning.tune` for the procedure and its errors.
    """
    from ..tuning import tune as run_tuning
    from ..tuning.request import check_request

    out = check_output_directory(out)
    scenarios = check_request(
        scenarios, decouplers, budget, workers, tuning_seed, scheduler
    )[0]
    with progress_bar(progress, 0, "run", "tuning") as bar:
        outcome = run_tuning(
            scenarios,
            decouplers,
            budget,
            workers,
            scheduler,
            bar.runs,
            tuning_seed=tuning_seed,
        )
    settings = {
        "command": "tune",
        "scenarios": [s.source for s in outcome.scenarios],
        "budget": budget,
        "decouplers": list(outcome.tunings),
    }
    with OutputDirectory(out, settings) as staged:
        written = outcome.write(staged.staging)
    return TuneRunOutcome(outcome, out, {name: out / name for name in written})
