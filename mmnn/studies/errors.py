"""The error a bad study file or results directory raises."""

from __future__ import annotations

from ..errors import MmnnError, ScenarioError


class StudyError(ScenarioError):
    """A study file is malformed, or does not fit its scenario or its directory.

    Raised before any run: an unknown key or dotted path, an empty grid, a
    draw that does not fit its field, a results directory that holds another
    study. The message names the key and what was expected.
    """


class StudyRunsFailed(MmnnError):
    """Runs of a study failed on their workers (other than by diverging).

    The runs that finished are persisted; rerunning the study retries the
    others.

    Attributes:
        failures: ``(run_id, message)`` of each failed run.
    """

    def __init__(self, failures: list[tuple[str, str]]):
        self.failures = list(failures)
        first = "; ".join(f"{run}: {message}" for run, message in self.failures[:3])
        more = len(self.failures) - 3
        super().__init__(
            f"{len(self.failures)} run(s) failed ({first}"
            f"{f'; and {more} more' if more > 0 else ''}); the others are persisted"
        )
