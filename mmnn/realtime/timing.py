"""Wall-clock helpers of the real loop: the clock, precise waits, percentiles."""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import gc
import os
import time
from collections.abc import Iterator

import numpy as np

from .._validation import integer
from ..errors import InvalidParameter

#: The clock of both sides [ns]: monotonic, the same on every process of a
#: machine (Linux's CLOCK_MONOTONIC).
now_ns = time.perf_counter_ns

_PR_SET_TIMERSLACK = 29


def tighten_timer_slack(ns: int = 1) -> bool:
    """Ask Linux to wake this thread within ``ns`` of its timeouts (default 50 us).

    Returns whether it could (False elsewhere than on Linux).
    """
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        return libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(ns), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


#: How long before a deadline :func:`wait_until` stops sleeping and spins [ns].
SPIN_NS = 100_000


def wait_until(deadline_ns: int) -> None:
    """Return at :func:`now_ns` >= ``deadline_ns``: sleep, then yield the last 100 us.

    The last stretch yields the processor between looks at the clock
    (``sched_yield``) rather than spinning: on a loaded machine the threads
    this loop waits for (a socket's, ur_rtde's) need it.
    """
    remaining = deadline_ns - now_ns()
    if remaining > SPIN_NS:
        time.sleep((remaining - SPIN_NS) * 1e-9)
    while now_ns() < deadline_ns:
        yield_processor()


def yield_processor() -> None:
    """Let another runnable thread run (``sched_yield``; a no-op where absent)."""
    _sched_yield()


_sched_yield = getattr(os, "sched_yield", lambda: None)


def percentiles(values_us, keys=("p50", "p99", "max")) -> dict:
    """``{p50, p99, p99_9, max}`` (those of ``keys``) of ``values_us``, in us.

    None for each when there is no value.
    """
    values = np.asarray(values_us, dtype=float)
    values = values[np.isfinite(values)]
    out = {}
    for key in keys:
        if not values.size:
            out[key] = None
        elif key == "max":
            out[key] = float(values.max())
        else:
            q = float(key[1:].replace("_", "."))
            out[key] = float(np.percentile(values, q))
    return out


def longest_run(flags) -> int:
    """The longest run of consecutive True in ``flags``."""
    best = run = 0
    for flag in np.asarray(flags, dtype=bool):
        run = run + 1 if flag else 0
        best = max(best, run)
    return best


@contextlib.contextmanager
def no_collection() -> Iterator[None]:
    """The loop without the cyclic collector: collected, frozen, disabled, restored.

    What exists before the loop is moved to the permanent generation
    (``gc.freeze``), so that no collection ever walks it; the collector is
    off in the loop (reference counting still frees what a tick drops).
    """
    enabled = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()
        gc.unfreeze()


#: The real-time priority both sides ask for by default (Linux SCHED_FIFO,
#: 1-99): above every normally scheduled process, as a cell's control
#: computer runs its loop (libfranka enforces a real-time priority by
#: default). 50 is the measured setting of docs/real-loop.md.
REALTIME_PRIORITY = 50


def check_priority(priority) -> int:
    """``priority`` as an int in 0-99 (0: the normal scheduler).

    Raises:
        InvalidParameter: not an integer in 0-99.
    """
    priority = integer(priority, "priority", "an integer 0-99")
    if not 0 <= priority <= 99:
        raise InvalidParameter("priority", priority, "0-99 (0: the normal scheduler)")
    return priority


def check_cpu(cpu) -> int | None:
    """``cpu`` as a processor this process may run on, or None (no pinning).

    Raises:
        InvalidParameter: not one of the processors the process may use.
    """
    if cpu is None:
        return None
    allowed = (
        sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    )
    requirement = f"one of the processors this process may use: {allowed}"
    value = integer(cpu, "cpu", requirement)
    if value not in allowed:
        raise InvalidParameter("cpu", cpu, requirement)
    return value


@contextlib.contextmanager
def realtime_scheduling(
    priority: int = REALTIME_PRIORITY, cpu: int | None = None
) -> Iterator[dict]:
    """Run the calling thread, and the threads it starts, under SCHED_FIFO.

    Threads started inside (a socket server's, ur_rtde's receiver) inherit
    the policy and the pinning. Where the system refuses the policy (no
    ``CAP_SYS_NICE`` or ``RLIMIT_RTPRIO``, or not Linux), the loop runs
    under the normal scheduler and the record says why. The thread's own
    policy and processors are restored on exit.

    Args:
        priority: the SCHED_FIFO priority, 1-99; 0 keeps the normal scheduler.
        cpu: pin the loop to this processor (``os.sched_setaffinity``);
            None leaves it to the scheduler.

    Yields:
        The record of what the loop ran under: ``{"policy": "fifo",
        "priority": p}``, or ``{"policy": "normal", "asked": p, "refused":
        reason}`` (``refused`` absent when ``priority`` is 0); with
        ``"cpu": n`` when pinned.

    Raises:
        InvalidParameter: a priority out of 0-99, or a processor the
            process may not use.
    """
    priority, cpu = check_priority(priority), check_cpu(cpu)
    with contextlib.ExitStack() as stack:
        record = stack.enter_context(_fifo(priority))
        if cpu is not None:
            before = os.sched_getaffinity(0)
            os.sched_setaffinity(0, {cpu})
            stack.callback(os.sched_setaffinity, 0, before)
            record["cpu"] = cpu
        yield record


@contextlib.contextmanager
def _fifo(priority: int) -> Iterator[dict]:
    """SCHED_FIFO at ``priority`` for this thread (:func:`realtime_scheduling`)."""
    record: dict = {"policy": "normal", "asked": priority}
    setter = getattr(os, "sched_setscheduler", None)
    if not priority:
        yield record
        return
    if setter is None:
        record["refused"] = "no SCHED_FIFO on this system"
        yield record
        return
    before = (os.sched_getscheduler(0), os.sched_getparam(0))
    try:
        setter(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as err:
        record["refused"] = f"{err.strerror} (SCHED_FIFO needs CAP_SYS_NICE)"
        yield record
        return
    try:
        yield {"policy": "fifo", "priority": priority}
    finally:
        with contextlib.suppress(OSError):
            setter(0, *before)
