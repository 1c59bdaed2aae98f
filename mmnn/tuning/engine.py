"""The runs of a tuning: every batch on one Dask cluster, or here."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from ..experiments import sweep
from ..experiments.scenario import Scenario


def _run(scenario: Scenario) -> dict:
    """One run's metrics (a worker's task; see :func:`.sweep.run_point`)."""
    return sweep.run_point(scenario)


@contextmanager
def engine(
    workers: int | None,
    scheduler: str | None,
    progress: Callable[[int, int], None] | None,
    total: int,
) -> Iterator[Callable[[list], list]]:
    """``run(scenarios) -> metrics`` on one Dask cluster for every batch.

    Args:
        workers: local processes (1 without a scheduler: here, in order).
        scheduler: the address of a running Dask scheduler.
        progress: ``progress(done, total)`` over every batch.
        total: the runs planned (an upper bound: the bar's length).
    """
    from ..studies.cluster import study_client
    from ..studies.parallel import map_runs

    done = [0]

    def batch(client) -> Callable[[list], list]:
        def run(scenarios: list) -> list:
            base = done[0]

            def step(n: int, _: int) -> None:
                done[0] = base + n
                if progress is not None:
                    progress(done[0], max(total, done[0]))

            return map_runs(
                _run, scenarios, 1 if client is None else None, step, client=client
            )

        return run

    if scheduler is None and workers == 1:
        yield batch(None)
        return
    with study_client(workers, scheduler) as client:
        yield batch(client)
