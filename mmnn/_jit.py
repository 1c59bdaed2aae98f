"""Compiled kernels for the control loop's small array arithmetic (numba).

A control step works on vectors of 2 to 9 entries. At that size numpy's
per-call dispatch costs far more than the arithmetic (about 0.5 us per
operation, tens of operations per step), so the loop's arithmetic is written
as a few explicit-loop kernels compiled by numba, each replacing a chain of
numpy calls. Pinocchio's calls stay as they are: they are already compiled.

Kernels are compiled on first use (a few seconds, once per install) and
cached on disk beside their module. numba checks a cached kernel against its
own source file only, so a kernel calls only kernels of its own module
(``tests/test_kernels_layout.py`` checks it); the controllers' and the
network's kernels each live in one ``_kernels.py``. They keep IEEE semantics (no
``fastmath``), so each computes the same expression, in the same order, as
its documented equation, and they check array bounds (an index past the end
raises ``IndexError`` instead of reading memory; at these sizes the check
costs nothing measurable). Callers validate shapes where data enters from
outside mmnn (a custom decoupler's output, a reference). Setting
``NUMBA_DISABLE_JIT=1`` runs them as plain Python (slow, for debugging).
"""

from __future__ import annotations

import numba


def kernel(func):
    """Compile ``func`` as a cached, bounds-checked numba kernel (on first call)."""
    return numba.njit(cache=True, nogil=True, boundscheck=True)(func)
