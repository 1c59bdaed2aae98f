"""Compiled kernels for the control loop's small array arithmetic (numba).

A control step works on vectors of 2 to 9 entries. At that size numpy's
per-call dispatch costs far more than the arithmetic (about 0.5 us per
operation, tens of operations per step), so the loop's arithmetic is written
as a few explicit-loop kernels compiled by numba, each replacing a chain of
numpy calls. Pinocchio's calls stay as they are: they are already compiled.

Kernels are compiled on first use (tens of seconds for all of them, once
per install) and cached on disk beside their module, in numba's user-wide
cache folder where the package's folder is read-only, or under
``$NUMBA_CACHE_DIR`` when it is set (numba's own rule). When a first run
starts compiling them (numba's ``"numba:compile"`` event for one of them:
a run refused before any kernel is called says nothing more),
:func:`announce_compilation` says so, once per process, in one line
through :mod:`logging` (logger ``mmnn._jit``). A cached kernel
is stale when its own source or the source of any kernel it calls, in
whatever module, has changed: mmnn's locators stamp each kernel's cache
with the hashes of all of them (numba alone would check the kernel's own
file only), so a kernel may call the kernels of other modules (a filter's
step, a solve).
They keep IEEE semantics (no ``fastmath``), so each computes the same
expression, in the same order, as its documented equation, and they check
array bounds (an index past the end raises ``IndexError`` instead of
reading memory; at these sizes the check costs nothing measurable).
Callers validate shapes where data enters from outside mmnn (a custom
decoupler's output, a reference). Setting ``NUMBA_DISABLE_JIT=1`` runs
them as plain Python (slow, for debugging).
"""

from __future__ import annotations

import hashlib
import inspect
import logging
import sys

import numba
from numba.core import caching, config, event
from numba.core.registry import CPUDispatcher


def kernel_sources(py_func) -> list[str]:
    """The source files ``py_func``'s compiled code may depend on, sorted.

    Its own module's, and those of every module whose kernels its module
    imports, transitively (imports come first in a module, so this is known
    when the kernel is decorated, before its callees of the same module
    are).
    """
    files, todo, seen = set(), [sys.modules[py_func.__module__]], set()
    while todo:
        module = todo.pop()
        if module.__name__ in seen:
            continue
        seen.add(module.__name__)
        files.add(inspect.getfile(module))
        for value in vars(module).values():
            if isinstance(value, CPUDispatcher):
                todo.append(sys.modules[value.py_func.__module__])
    return sorted(files)


def source_stamp(py_func) -> str:
    """A hash of the sources :func:`kernel_sources` names."""
    digest = hashlib.sha256()
    for path in kernel_sources(py_func):
        with open(path, "rb") as source:
            digest.update(path.encode() + b"\0" + source.read())
    return digest.hexdigest()


logger = logging.getLogger(__name__)

#: Every kernel made by :func:`kernel`, in the order their modules loaded.
KERNELS: list[CPUDispatcher] = []

#: The time [s] to compile every kernel ``mmnn paper`` uses, measured on a
#: 2-core machine with other work running: ``mmnn paper --workers 1
#: --duration 0.2`` under a new ``NUMBA_CACHE_DIR`` took 95.2 s, the same
#: command once cached 45.2 s (``docs/results.md``, "The first run").
COMPILE_TIME_S = 50.0


class _SourceStamped:
    """A locator whose stamp is :func:`source_stamp` (module docstring)."""

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._func = py_func

    def get_source_stamp(self):
        """The kernel's and its callees' sources, as they are now."""
        return source_stamp(self._func)


class UserProvidedKernelLocator(_SourceStamped, caching.UserProvidedCacheLocator):
    """The cache under ``$NUMBA_CACHE_DIR`` (when set), stamped the same way."""


class KernelLocator(_SourceStamped, caching.InTreeCacheLocator):
    """numba's in-tree cache, stamped by :func:`source_stamp` (module docstring)."""


class UserWideKernelLocator(_SourceStamped, caching.UserWideCacheLocator):
    """The user-wide cache (a read-only install), stamped the same way."""


def kernel(func):
    """Compile ``func`` as a cached, bounds-checked numba kernel (on first call).

    Its cache is under ``$NUMBA_CACHE_DIR`` when that is set
    (:class:`UserProvidedKernelLocator`), else beside its module
    (:class:`KernelLocator`), or in the user's cache folder where the
    package's folder is not writable (:class:`UserWideKernelLocator`).
    """
    chosen = config.CACHE_LOCATOR_CLASSES
    config.CACHE_LOCATOR_CLASSES = ",".join(
        f"{__name__}.{locator}"
        for locator in (
            "UserProvidedKernelLocator",
            "KernelLocator",
            "UserWideKernelLocator",
        )
    )
    try:
        dispatcher = numba.njit(cache=True, nogil=True, boundscheck=True)(func)
    finally:
        config.CACHE_LOCATOR_CLASSES = chosen
    KERNELS.append(dispatcher)
    return dispatcher


def cached(dispatcher: CPUDispatcher) -> bool | None:
    """Whether a kernel has machine code on disk for its sources as they are.

    True when its cache index holds at least one compiled signature stamped
    with the current sources (:func:`source_stamp`); None when numba's cache
    cannot be read this way (another numba version).
    """
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except (AttributeError, OSError, EOFError, ValueError, TypeError):
        return None


def uncached_kernels() -> list[CPUDispatcher]:
    """The kernels loaded so far whose cache is missing or stale."""
    if config.DISABLE_JIT:
        return []
    return [d for d in KERNELS if cached(d) is False]


#: Whether this process has said that it compiles (or need not say it).
_announced = False


def compile_estimate(uncached: int, total: int) -> float:
    """The time [s] to compile ``uncached`` of ``total`` kernels, rounded to 5 s.

    :data:`COMPILE_TIME_S` shared equally among the kernels: a rough figure
    (they differ in size), for a user to know a first run's wait.
    """
    share = COMPILE_TIME_S * uncached / max(total, 1)
    return max(5.0, 5.0 * round(share / 5.0))


def announce_compilation() -> str | None:
    """Log, once per process, that the kernels are about to be compiled.

    Said (a warning of logger ``mmnn._jit``, so that a script without any
    logging set up sees it too) when most of the kernels loaded have no
    cache for their current sources: a first run after an install or an
    upgrade. A kernel or two left to compile (a signature not seen yet, an
    option no run used before) takes a second or two and is not announced.

    Returns:
        The line logged, or None.
    """
    global _announced
    if _announced:
        return None
    _announced = True
    uncached = len(uncached_kernels())
    if not KERNELS or 2 * uncached <= len(KERNELS):
        return None
    text = (
        f"compiling kernels (about {compile_estimate(uncached, len(KERNELS)):.0f} "
        "s, once per install)"
    )
    logger.warning("%s", text, extra={"mmnn_notice": True})
    return text


class _FirstCompile(event.Listener):
    """Announces the compilation when numba starts compiling one of the kernels."""

    def on_start(self, started):
        """A dispatcher starts compiling (not loading from its cache)."""
        if not _announced and started.data["dispatcher"] in KERNELS:
            announce_compilation()

    def on_end(self, ended):
        """Nothing to do when it ends."""


event.register("numba:compile", _FirstCompile())


def announced_elsewhere() -> None:
    """This process compiles for a client that announced it (a local worker)."""
    global _announced
    _announced = True
