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
