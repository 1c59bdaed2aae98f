"""Many independent runs on the study engine's cluster, results in order.

For commands that keep every result in memory (``mmnn paper`` keeps each
run's full log for its figures, ``mmnn sweep-frequency`` its metrics):
``map_runs(function, items, workers)`` is ``[function(item) for item in
items]``, computed on a local Dask cluster of ``workers`` processes (one
thread each, 127.0.0.1 only). Each item is a run's complete description, so
a run gives the same result on any worker; with one worker the items run
here, one after another, through the same function.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from .cluster import default_workers, study_client
from .errors import StudyError


def map_runs(
    function: Callable,
    items: Iterable,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list:
    """``function(item)`` for each item, on ``workers`` processes.

    Args:
        function: a module-level function (workers import it by name).
        items: its arguments, one per run.
        workers: processes (default: the core count; 1 runs here).
        progress: called as ``progress(done, total)`` after each run.

    Returns:
        The results, in the items' order.

    Raises:
        StudyError: ``workers`` < 1.
        Exception: the first run that raised, as it raised (the others are
            cancelled).
    """
    items = list(items)
    workers = default_workers() if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise StudyError(f"workers: expected an integer >= 1, got {workers!r}")
    total = len(items)
    if workers == 1 or total <= 1:
        results = []
        for item in items:
            results.append(function(item))
            if progress is not None:
                progress(len(results), total)
        return results
    from distributed import as_completed

    results: list = [None] * total
    with study_client(min(workers, total)) as client:
        # the items go to the workers as data, not inside the task graph
        # (mmnn paper's figures take every run's full log)
        scattered = client.scatter(items, hash=False)
        futures = client.map(function, scattered, pure=False)
        index = {future.key: i for i, future in enumerate(futures)}
        for done, future in enumerate(as_completed(futures), start=1):
            results[index[future.key]] = future.result()
            future.release()
            if progress is not None:
                progress(done, total)
    return results
