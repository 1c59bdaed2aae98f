"""Many independent runs on the study engine's cluster, results in order.

For commands that keep every result in memory (``mmnn paper`` keeps each
run's full log for its figures, ``mmnn sweep-frequency`` its metrics):
``map_runs(function, items, workers)`` is ``[function(item) for item in
items]``, computed on a local Dask cluster of ``workers`` processes (one
thread each, 127.0.0.1 only). Each item is a run's complete description, so
a run gives the same result on any worker; with one worker the items run
here, one after another, through the same function.

``map_grouped`` adds a second stage on the same cluster: a function of a
group of runs (``mmnn paper``'s figures of one scenario), started as soon as
the group's runs are done, while the other runs go on.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

from ..progress import progress_bar
from .cluster import default_workers, study_client
from .errors import StudyError

#: Dask priority of a group's stage: ahead of the runs still waiting, so that
#: each group's results are used (and released) as soon as they are complete.
GROUP_PRIORITY = 1
#: How long a cluster's first worker may take to join [s].
WORKER_START_TIMEOUT = 120.0


def map_runs(
    function: Callable,
    items: Iterable,
    workers: int | None = None,
    progress=None,
    order: Sequence[int] | None = None,
    client=None,
) -> list:
    """``function(item)`` for each item, on ``workers`` processes.

    Args:
        function: a module-level function (workers import it by name).
        items: its arguments, one per run.
        workers: processes (default: the core count; 1 runs here).
        progress: True, False, a tqdm bar or ``progress(done, total)``
            after each run (:func:`mmnn.progress.progress_bar`).
        order: the order the items are given to the cluster in (see
            :func:`map_grouped`).
        client: a Dask client to run on (see :func:`map_grouped`).

    Returns:
        The results, in the items' order.

    Raises:
        StudyError: ``workers`` < 1.
        Exception: the first run that raised, as it raised (the others are
            cancelled).
    """
    results, _ = map_grouped(
        function, items, (), None, workers, progress, order=order, client=client
    )
    return results


def map_grouped(
    function: Callable,
    items: Iterable,
    groups: Sequence[tuple[object, Sequence[int]]],
    follow: Callable | None,
    workers: int | None = None,
    progress=None,
    order: Sequence[int] | None = None,
    client=None,
) -> tuple[list, list]:
    """``function(item)`` for each item, then ``follow(key, results)`` per group.

    Each group's ``follow`` runs on the cluster as soon as the last of its
    items is done, ahead of the items still waiting; with one worker, here,
    right after that item.

    Args:
        function: a module-level function (workers import it by name).
        items: its arguments, one per run.
        groups: ``(key, indices)`` pairs: ``follow(key, [results[i] for i in
            indices])`` is computed for each.
        follow: a module-level function (or a partial of one), or None
            when ``groups`` is empty.
        workers: processes (default: the core count; 1 runs here).
        progress: True (a bar on stderr), False, a tqdm bar, or a callback
            ``progress(done, total)`` after each item's run (the groups'
            stage is not counted).
        order: the order the items are given to the cluster in, a
            permutation of their indices (default: theirs). Put the longest
            first, so that none is left running alone at the end; the
            results are the same in any order.
        client: a Dask client to run on, its cluster as it is (``workers``
            is then not used); default: a local cluster of ``workers``,
            started here and closed when done.

    Returns:
        ``(results, followed)``: the items' results in their order, and each
        group's ``follow`` result in the groups' order.

    Raises:
        StudyError: ``workers`` < 1, a group index that is not an item's, or
            an ``order`` that is not a permutation of the items' indices.
        Exception: the first run or group that raised, as it raised (the
            others are cancelled).
    """
    items = list(items)
    groups = [(key, list(indices)) for key, indices in groups]
    workers = default_workers() if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise StudyError(f"workers: expected an integer >= 1, got {workers!r}")
    total = len(items)
    for key, indices in groups:
        if not indices or any(not 0 <= i < total for i in indices):
            raise StudyError(f"group {key!r}: indices {indices} are not 0..{total - 1}")
    if groups and follow is None:
        raise StudyError("groups given without a function to follow them")
    order = list(range(total)) if order is None else list(order)
    if sorted(order) != list(range(total)):
        raise StudyError(
            f"order: expected a permutation of 0..{total - 1}, got {order}"
        )
    with progress_bar(progress, total, "run", "runs") as reporter:
        report = None if progress is None or progress is False else reporter.runs
        if client is not None:
            return _on_cluster(client, function, items, groups, follow, report, order)
        if workers == 1 or total <= 1:
            return _here(function, items, groups, follow, report)
        with study_client(min(workers, total)) as client:
            return _on_cluster(client, function, items, groups, follow, report, order)


def _here(function, items, groups, follow, progress) -> tuple[list, list]:
    """Every item in order, each group's stage right after its last item."""
    total = len(items)
    last = {}  # the item after which each group is complete
    for g, (_, indices) in enumerate(groups):
        last.setdefault(max(indices), []).append(g)
    results: list = []
    followed: list = [None] * len(groups)
    if progress is not None:  # the bar, with its total, before the first run
        progress(0, total)
    for i, item in enumerate(items):
        results.append(function(item))
        if progress is not None:
            progress(len(results), total)
        for g in last.get(i, ()):
            key, indices = groups[g]
            followed[g] = follow(key, [results[j] for j in indices])
    return results, followed


def _on_cluster(
    client, function, items, groups, follow, progress, order
) -> tuple[list, list]:
    from distributed import as_completed

    total = len(items)
    results: list = [None] * total
    followed: list = [None] * len(groups)
    try:  # a cluster whose workers start in the background: at least one
        client.wait_for_workers(1, timeout=WORKER_START_TIMEOUT)
    except TimeoutError as err:
        raise StudyError(
            f"no worker joined the cluster within {WORKER_START_TIMEOUT:.0f} s"
        ) from err
    # the items go to the workers as data, not inside the task graph
    # (an item may be large: Dask warns of a graph over 10 MB)
    scattered = client.scatter([items[i] for i in order], hash=False)
    started = client.map(function, scattered, pure=False)  # Dask keeps the order
    runs: list = [None] * total
    for i, future in zip(order, started, strict=True):
        runs[i] = future
    slot = {future.key: ("run", i) for i, future in enumerate(runs)}
    stages = []
    for g, (key, indices) in enumerate(groups):
        # Dask passes the group's results (not the futures) to follow
        stage = client.submit(
            follow,
            key,
            [runs[i] for i in indices],
            pure=False,
            priority=GROUP_PRIORITY,
        )
        slot[stage.key] = ("group", g)
        stages.append(stage)
    done = 0
    if progress is not None:  # the bar, with its total, before the first result
        progress(0, total)
    for future in as_completed(started + stages):
        kind, index = slot[future.key]
        if kind == "run":
            results[index] = future.result()
            done += 1
            if progress is not None:
                progress(done, total)
        else:
            followed[index] = future.result()
        future.release()
    return results, followed
