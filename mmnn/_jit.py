"""Compiled kernels for the control loop's small array arithmetic (numba).

A control step works on vectors of 2 to 9 entries. At that size numpy's
per-call dispatch costs far more than the arithmetic (about 0.5 us per
operation, tens of operations per step), so the loop's arithmetic is written
as a few explicit-loop kernels compiled by numba, each replacing a chain of
numpy calls. Pinocchio's calls stay as they are: they are already compiled.

Kernels are compiled on first use (a few seconds, once per install) and
cached on disk beside their module. A cached kernel is stale when its own
source or the source of any kernel it calls, in whatever module, has
changed: :class:`KernelLocator` stamps each kernel's cache with the hashes
of all of them (numba alone would check the kernel's own file only), so a
kernel may call the kernels of other modules (a filter's step, a solve).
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
import sys

import numba
from numba.core import caching, config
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


class KernelLocator(caching.InTreeCacheLocator):
    """numba's in-tree cache, stamped by :func:`source_stamp` (module docstring)."""

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._func = py_func

    def get_source_stamp(self):
        """The kernel's and its callees' sources, as they are now."""
        return source_stamp(self._func)


class UserWideKernelLocator(caching.UserWideCacheLocator):
    """The user-wide cache (a read-only install), stamped the same way."""

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._func = py_func

    def get_source_stamp(self):
        """The kernel's and its callees' sources, as they are now."""
        return source_stamp(self._func)


def kernel(func):
    """Compile ``func`` as a cached, bounds-checked numba kernel (on first call).

    Its cache is beside its module (:class:`KernelLocator`), or in the
    user's cache folder where the package's folder is not writable
    (:class:`UserWideKernelLocator`).
    """
    chosen = config.CACHE_LOCATOR_CLASSES
    config.CACHE_LOCATOR_CLASSES = (
        f"{__name__}.KernelLocator,{__name__}.UserWideKernelLocator"
    )
    try:
        return numba.njit(cache=True, nogil=True, boundscheck=True)(func)
    finally:
        config.CACHE_LOCATOR_CLASSES = chosen
