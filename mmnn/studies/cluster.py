"""The Dask cluster a study runs on: a local one, or an existing scheduler.

The local cluster is one process per worker, one thread each, with the
scheduler, the workers and the dashboard bound to 127.0.0.1 only (Dask's
own default dashboard address listens on every interface); a dashboard
elsewhere is opened on request only. Unless a dashboard address is asked
for, its servers keep less house: the workers run without Dask's statistical
profiler (a sample of the worker thread's stack every 10 ms, for the
dashboard's profile page), and every server (scheduler, nannies, workers)
checks its event loop's health every second rather than every 20 ms, its
system's counters every 2 s rather than 0.5 s, and its memory every second
rather than every 0.1 s (:data:`QUIET_TIMERS`). A worker's event loop runs
in the process of its runs and takes the interpreter's lock from them, and
the scheduler and the nannies run in the caller's process, beside the
workers on the same cores: together these wake-ups cost a few per cent of
a study's throughput.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager

from .._jit import announce_compilation
from .errors import StudyError

#: Where the local cluster listens: this machine only.
LOCAL_HOST = "127.0.0.1"
#: Imported first by every local worker: it leaves Ctrl-C to the client.
WORKER_SIGNALS = "mmnn.studies.worker_signals"
#: The local dashboard's default address (a free port on this machine).
LOCAL_DASHBOARD = f"{LOCAL_HOST}:0"
#: Every local server's housekeeping unless a dashboard is asked for: no
#: statistical profiler (Dask's default samples every 10 ms, on workers and,
#: outside Python 3.11, on every server's event loop), and slower health
#: checks and monitors (Dask's defaults: 20 ms, 500 ms, 100 ms). The
#: dashboard's pages are what read them; the nanny still stops a worker past
#: its memory limit, within a second.
QUIET_TIMERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
}


def default_workers() -> int:
    """The local cluster's default size: the cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


#: The protocols of a Dask scheduler's address.
SCHEDULER_PROTOCOLS = ("tcp", "tls", "ucx", "ws", "wss", "inproc")


def check_addresses(scheduler: str | None = None, dashboard: str | None = None):
    """Refuse a malformed scheduler address, or a dashboard this machine cannot serve.

    Called before any work: ``--scheduler`` must read ``tcp://HOST:PORT``
    (or ``HOST:PORT``); ``--dashboard`` must be ``HOST:PORT`` (or ``:PORT``)
    on an interface of this machine, free to listen on.

    Raises:
        StudyError: the address and what is wrong with it.
    """
    if scheduler is not None:
        text = str(scheduler)
        protocol, _, rest = text.rpartition("://")
        if protocol and protocol not in SCHEDULER_PROTOCOLS:
            raise StudyError(
                f"--scheduler {text}: unknown protocol {protocol!r} (expected "
                f"{', '.join(SCHEDULER_PROTOCOLS)})"
            )
        host, port = _host_port(rest)
        if not host or port is None or not 0 < port < 65536:
            raise StudyError(
                f"--scheduler {text}: expected a scheduler's address, tcp://HOST:PORT"
            )
    if dashboard is not None:
        _check_dashboard(str(dashboard))


def _host_port(text: str) -> tuple[str, int | None]:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit():
        return text, None
    return host.strip("[]"), int(port)


def _check_dashboard(text: str) -> None:
    import socket

    host, port = _host_port(text)
    if port is None or not 0 <= port < 65536:
        raise StudyError(
            f"--dashboard {text}: expected HOST:PORT (e.g. 127.0.0.1:8787)"
        )
    host = host or LOCAL_HOST
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (OSError, UnicodeError) as err:
        raise StudyError(f"--dashboard {text}: unknown host {host!r} ({err})") from None
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as probe:
        try:
            probe.bind(address)
        except OSError as err:
            raise StudyError(
                f"--dashboard {text}: cannot listen there ({err.strerror or err}); "
                "give an address of this machine and a free port"
            ) from None


@contextmanager
def study_client(
    workers: int | None = None,
    scheduler: str | None = None,
    dashboard: str | None = None,
    preload: tuple[str, ...] = (),
    wait: bool = True,
) -> Iterator:
    """A Dask client on a new local cluster, or on the cluster at ``scheduler``.

    Args:
        workers: local worker processes (default: the core count).
        scheduler: address of a running scheduler (``tcp://HOST:PORT``);
            its workers are used as they are.
        dashboard: the local dashboard's address (default: a free port on
            127.0.0.1, and every server's housekeeping at
            :data:`QUIET_TIMERS`).
        preload: modules each local worker imports as it starts.
        wait: wait for the local workers to start (False: the client is
            returned as soon as the scheduler is up, and the workers join
            while the caller goes on; see :func:`local_cluster`).

    Raises:
        StudyError: ``workers`` < 1, ``workers`` or ``dashboard`` with a
            ``scheduler``, or a scheduler that cannot be reached.
    """
    from distributed import Client

    if scheduler is not None:
        if workers is not None or dashboard is not None:
            raise StudyError(
                "--workers and --dashboard apply to the local cluster; the cluster "
                f"at {scheduler} has its own"
            )
        try:
            client = Client(scheduler, timeout=20)
        except (OSError, TimeoutError) as err:
            raise StudyError(
                f"cannot reach the scheduler at {scheduler}: {err}"
            ) from err
        try:
            yield client
        finally:
            client.close()
        return
    # the nannies of workers started in the background read it as they start
    with quiet_servers(dashboard):
        cluster = local_cluster(workers, dashboard, preload, wait)
        try:
            # a client given the cluster itself waits for its workers to start
            client = Client(cluster if wait else cluster.scheduler_address)
            try:
                yield client
            finally:
                client.close()
        finally:
            cluster.close()


def quiet_servers(dashboard: str | None = None):
    """Dask's configuration in this process for local servers started meanwhile.

    The scheduler and the nannies of a local cluster run in this process and
    read their housekeeping settings as they start; :data:`QUIET_TIMERS` unless a
    dashboard address is given (then Dask's defaults).

    Returns:
        A context manager (``dask.config.set``).
    """
    import dask

    return dask.config.set(QUIET_TIMERS if dashboard is None else {})


def local_cluster(
    workers: int | None = None,
    dashboard: str | None = None,
    preload: tuple[str, ...] = (),
    wait: bool = True,
):
    """A new local Dask cluster as a study runs on it (see the module docstring).

    Args:
        workers: worker processes, one thread each (default: the core count).
        dashboard: the dashboard's address (default: a free port on
            127.0.0.1, and every server's housekeeping at
            :data:`QUIET_TIMERS`).
        preload: modules each worker imports as it starts (those its tasks'
            functions live in: imported while the caller prepares, rather
            than by each worker's first task).
        wait: wait for the workers to start (False: return as soon as the
            scheduler is up; the workers are started in the background, and
            tasks submitted before they join wait for them).

    Returns:
        The running ``distributed.LocalCluster``; the caller closes it.

    Raises:
        StudyError: ``workers`` is not an integer >= 1.
    """
    import dask
    from distributed import LocalCluster

    workers = default_workers() if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise StudyError(f"workers: expected an integer >= 1, got {workers!r}")
    # its workers compile the kernels on a first run: said once, here (each
    # worker is told not to say it again, by its preload)
    announce_compilation()
    # the scheduler, the nannies if waited for, and every worker's configuration
    with quiet_servers(dashboard):
        config = dask.config.merge(dask.config.config)  # a copy, as set here
        cluster = LocalCluster(
            n_workers=workers if wait else 0,
            threads_per_worker=1,
            processes=True,
            host=LOCAL_HOST,
            dashboard_address=dashboard or LOCAL_DASHBOARD,
            # a task's error reaches the caller as its own, in one line: the
            # worker's "Compute Failed" report with its traceback would come first
            silence_logs=logging.CRITICAL,
            config=config,  # each worker process's Dask configuration
            preload=[WORKER_SIGNALS, *preload],
        )
    if not wait:
        cluster.scale(workers)  # returns at once; the workers start in the background
    return cluster
