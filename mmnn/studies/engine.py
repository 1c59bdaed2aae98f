"""Run a study on Dask: every missing run once, each row persisted as it lands.

The client plans the runs, checks that each can be built (on the workers,
before any run), submits what the results directory does not hold yet and
writes each row the moment it comes back; workers return rows and need no
shared filesystem. Each ``none`` run is submitted first and handed to its
paired runs, which compute their ``reduction_factor`` from it. An
interrupted study (Ctrl-C, a killed client) keeps every finished run;
rerunning it runs the rest.
"""

from __future__ import annotations

import contextlib
import hashlib
from collections.abc import Iterator
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc

from .. import interrupts
from ..locks import LockFile, LockHeld, describe_owner
from ..outputs import OutputError, check_output_directory
from ..progress import progress_bar
from .cluster import check_addresses, study_client
from .errors import StudyError, StudyRunsFailed
from .limits import check_study_size, check_workers, warn_short_window
from .plan import RunSpec, plan_runs
from .run import LOG, check_runs, run_batch, run_row
from .schema import study_schema
from .spec import Study, load_study
from .store import ResultStore

#: Most runs per check task (building is cheap next to running); a smaller
#: study is cut into one check task per worker.
CHECK_CHUNK = 64

#: Most runs one task of the batched loop steps together; more share the
#: per-step Python overhead, fewer lose less when a worker dies. A smaller
#: study is cut into one batch per worker.
BATCH_RUNS = 32


def study(
    study_file: str | Path | Study,
    out: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    restart: bool = False,
    dashboard: str | None = None,
    progress=True,
    force: bool = False,
) -> pa.Table:
    """Run a study (or what is missing of it) and return its results table.

    Args:
        study_file: the study file (see ``docs/studies.md``), or a loaded
            :class:`~.spec.Study`.
        out: the results directory (``results.parquet`` and ``study.json``
            there).
        workers: local worker processes, one thread each (default: the core
            count).
        scheduler: run on the existing Dask cluster at this address instead
            (``tcp://HOST:PORT``).
        restart: discard results of a different study in ``out``.
        dashboard: the local cluster's dashboard address (default: a free
            port on 127.0.0.1).
        progress: True for one progress bar (runs done / total, ETA), False
            for none, a tqdm bar, or a callback ``(done, total)``.
        force: run a study larger than the limits of
            :mod:`mmnn.studies.limits`.

    Returns:
        One row per run (see :mod:`.schema`), sorted by point, sample and
        the study's decoupler order.

    Raises:
        StudyError: a bad study file, a study past the size limits, a bad
            worker count or address, a directory holding another study or
            claimed by a running one, or a run that cannot be built;
            nothing has run then.
        StudyRunsFailed: runs failed on their workers; the others are kept.
    """
    spec = study_file if isinstance(study_file, Study) else load_study(study_file)
    check_workers(workers, scheduler)
    check_addresses(scheduler, dashboard)
    check_study_size(spec, force)
    check_output_directory(out)
    warn_short_window(spec)
    return checked_study(spec, out, workers, scheduler, restart, dashboard, progress)


def checked_study(
    spec: Study,
    out,
    workers=None,
    scheduler=None,
    restart=False,
    dashboard=None,
    progress=True,
) -> pa.Table:
    """:func:`study` once its limits, addresses and window are checked.

    For a caller that checked them itself (``mmnn study``, which claims the
    directory for its figures too).
    """
    with claim_results(out):
        runs = plan_runs(spec)
        identity = spec.identity()
        schema = study_schema(runs, spec.paths, {"mmnn.study": identity})
        store = ResultStore(out, schema, identity)
        store.check(restart)
        done = set() if restart else store.done()
        todo = [run for run in runs if run.run_id not in done]
        try:
            if todo:
                # the bar, with its total, from the start: the cluster's start
                # and the runs' check take seconds before the first result
                with progress_bar(progress, len(runs), "run", "study") as bar:
                    bar.runs(len(runs) - len(todo), len(runs))
                    with study_client(workers, scheduler, dashboard) as client:
                        keys = _check(client, spec, todo)
                        if spec.timeseries:  # the batched loop keeps the rows
                            keys = dict.fromkeys(keys)
                        store.open(restart)
                        _execute(client, spec, store, todo, keys, len(runs), bar)
            else:
                store.open(restart)
        except KeyboardInterrupt:
            _note_interrupted(store, len(runs))
            raise
        return sorted_rows(store.read(), spec.decouplers)


#: The lock file that claims a study's results directory while a study runs.
LOCK_FILE = ".mmnn-study.lock"


@contextlib.contextmanager
def claim_results(out: str | Path) -> Iterator[Path]:
    """Claim a study's results directory for this process (re-entrant).

    The directory is checked and created first; the claim is one atomic
    ``flock`` (:class:`mmnn.locks.LockFile`), held until the block ends.

    Raises:
        OutputError: ``out`` cannot be a writable directory.
        StudyError: another study is running into ``out``.
    """
    out = check_output_directory(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        lock = LockFile(out / LOCK_FILE)
        lock.acquire()
    except LockHeld as err:
        raise StudyError(
            f"--out {out}: another study is running into it "
            f"({describe_owner(err.owner)}); wait for it or choose another --out"
        ) from None
    except OSError as err:
        raise OutputError(
            f"--out {out}: cannot be written ({err.strerror or err})"
        ) from err
    try:
        yield out
    finally:
        lock.release()


def _note_interrupted(store: ResultStore, total: int) -> None:
    """What an interrupted study keeps, for the interrupt's one line."""
    done = len(store.done())
    if done:
        interrupts.note(
            f"{done} of {total} runs are in {store.dataset}; run the same command "
            "again to finish"
        )
    else:
        interrupts.note("no run of the study had finished")


def _check(client, spec: Study, runs: list[RunSpec]) -> dict[str, str | None]:
    """Build every run on the workers; refuse the study if one cannot be built.

    Returns:
        Each run's batch key (None: it runs alone), by run id.
    """
    workers = max(len(client.scheduler_info().get("workers", {})), 1)
    size = min(CHECK_CHUNK, -(-len(runs) // workers))  # every worker checks some
    chunks = [runs[i : i + size] for i in range(0, len(runs), size)]
    futures = client.map(check_runs, [spec.scenario] * len(chunks), chunks)
    checked = [c for chunk in client.gather(futures) for c in chunk]
    failures = [(run_id, message) for run_id, _, message in checked if message]
    if failures:
        listing = "; ".join(f"{run}: {message}" for run, message in failures[:3])
        raise StudyError(
            f"{len(failures)} of {len(runs)} runs cannot be built, nothing was run: "
            f"{listing}"
        )
    return {run_id: key for run_id, key, _ in checked}


def batches(runs: list[RunSpec], keys: dict, workers: int) -> tuple[list, list]:
    """Split the runs into batches of whole pairs and runs that go alone.

    A pair (every decoupler of one grid point and sample) joins a batch when
    all its runs share one batch key; batches hold pairs of one key, at most
    :data:`BATCH_RUNS` runs and about ``len / workers`` (a batch's cost per
    run falls with its size: 39 us per environment-step at 16, 34 at 32).

    Returns:
        ``(batches, single)``: lists of runs to step together, runs to run
        one by one.
    """
    pairs: dict = {}
    for run in runs:
        pairs.setdefault(run.pair, []).append(run)
    by_key: dict = {}
    single = []
    for members in pairs.values():
        found = {keys.get(run.run_id) for run in members}
        if len(found) == 1 and None not in found:
            by_key.setdefault(found.pop(), []).append(members)
        else:
            single.extend(members)
    out = []
    for groups in by_key.values():
        total = sum(len(g) for g in groups)
        size = max(1, min(BATCH_RUNS, -(-total // max(workers, 1))))
        batch: list = []
        for members in groups:
            if batch and len(batch) + len(members) > BATCH_RUNS:
                out.append(batch)
                batch = []
            batch.extend(members)
            if len(batch) >= size:
                out.append(batch)
                batch = []
        if batch:
            out.append(batch)
    return out, single


def _execute(client, spec: Study, store: ResultStore, todo, keys, total: int, progress):
    """Submit the missing runs, write each row as it lands."""
    from distributed import as_completed

    prefix = "mmnn-" + hashlib.sha256(spec.identity().encode()).hexdigest()[:12]
    references = _reference_rows(store)
    workers = max(len(client.scheduler_info().get("workers", {})), 1)
    grouped, single = batches(todo, keys, workers)
    futures = {}
    for batch in grouped:
        persisted = {
            run.pair: references[run.pair]
            for run in batch
            if run.pair in references and "none" in spec.decouplers
        }
        future = client.submit(
            run_batch,
            spec.scenario,
            batch,
            persisted,
            key=f"{prefix}-batch-{batch[0].run_id}-{len(batch)}",
            pure=False,
        )
        futures[future] = batch
    for run in sorted(single, key=lambda r: r.decoupler != "none"):
        reference = None
        if run.decoupler != "none" and "none" in spec.decouplers:
            reference = references.get(run.pair)
        future = client.submit(
            run_row,
            spec.scenario,
            run,
            reference,
            spec.timeseries,
            key=f"{prefix}-{run.run_id}",
            priority=1 if run.decoupler == "none" else 0,
            pure=False,
        )
        futures[future] = [run]
        if run.decoupler == "none":
            references[run.pair] = future
    failures = []
    done = total - len(todo)
    with progress_bar(progress, total, "run", "study") as bar:
        try:
            completed = as_completed(list(futures))
            for future in completed:
                if future.status in _AGAIN:
                    # its result was lost with a worker after it finished: the
                    # scheduler computes it again; wait for it once more
                    completed.add(future)
                    continue
                runs = futures.pop(future)
                if future.status == "finished":
                    result = future.result()
                    for row in result if isinstance(result, list) else [result]:
                        log = row.pop(LOG, None)  # a log asked for: not a column
                        store.write(row, log)
                else:
                    failures.extend((run.run_id, _message(future)) for run in runs)
                done += len(runs)
                bar.runs(done, total)
                future.release()
        finally:
            for future in futures:
                future.cancel()
    if failures:
        raise StudyRunsFailed(failures)


def _reference_rows(store: ResultStore) -> dict:
    """The persisted none runs' rows, by (point, sample)."""
    table = store.read(["decoupler", "point", "sample", "rms_error_m", "diverged"])
    out = {}
    for row in table.to_pylist():
        if row["decoupler"] == "none":
            out[(row["point"], row["sample"])] = row
    return out


#: Future states that mean "not done after all" (a lost result is recomputed).
_AGAIN = ("pending", "lost")


def _message(future) -> str:
    if future.status != "error":
        return f"the task ended as {future.status!r}"
    try:
        error = future.exception()
    except Exception as err:  # a cancelled future has no exception to give
        error = err
    return f"{type(error).__name__}: {error}"


def sorted_rows(table: pa.Table, decouplers) -> pa.Table:
    """Rows by point, sample and the study's decoupler order."""
    if table.num_rows == 0:
        return table
    order = pc.index_in(table["decoupler"], value_set=pa.array(list(decouplers)))
    keyed = table.append_column("__order", order)
    keyed = keyed.sort_by(
        [("point", "ascending"), ("sample", "ascending"), ("__order", "ascending")]
    )
    return keyed.drop_columns(["__order"])
