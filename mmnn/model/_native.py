"""The compiled Pinocchio helper, if it was built and fits the installed Pinocchio.

``_pinocchio_rows`` (``pinocchio_rows.cpp``, built by ``setup.py``) makes the
Pinocchio calls the batched loop and the window analysis make per
environment or row, for all rows in one call. It is optional: :data:`ROWS`
is the module, or None when it was not built, does not load, was built
against another Pinocchio than the one installed, or is switched off with
``MMNN_NATIVE=0``; the callers then make the same calls from Python, with
the same numbers. :func:`native_status` says which and why.

A helper that was built but cannot serve the installed Pinocchio (an
upgrade of ``pin`` since the install) says so once, at import, as a
:class:`NativeHelperDisabled` warning: the loop then runs, more slowly,
on the Python calls.
"""

from __future__ import annotations

import importlib.util
import os
import warnings
from types import ModuleType

import pinocchio as pin  # loads the libraries the helper is linked to


class NativeHelperDisabled(RuntimeWarning):
    """The compiled helper was built but does not fit the installed Pinocchio."""


def _load(installed: str = pin.__version__) -> tuple[ModuleType | None, str]:
    """The helper module and why, warning when a built helper is refused."""
    if os.environ.get("MMNN_NATIVE", "1") == "0":
        return None, "switched off (MMNN_NATIVE=0): Pinocchio called from Python"
    if importlib.util.find_spec(f"{__package__}._pinocchio_rows") is None:
        return None, (
            "not built at install (no C++ compiler, or Pinocchio's headers "
            "missing; pip's build log says which): Pinocchio called from Python"
        )
    try:
        from . import _pinocchio_rows as rows
    except ImportError as error:
        return _refused(
            f"built but not loadable ({error}): Pinocchio called from Python "
            "(reinstall mmnn to rebuild it)"
        )
    if rows.PINOCCHIO_VERSION != installed:
        return _refused(
            f"built against Pinocchio {rows.PINOCCHIO_VERSION}, but "
            f"{installed} is installed: Pinocchio called from Python "
            "(reinstall mmnn to rebuild it)"
        )
    return rows, f"compiled, against Pinocchio {rows.PINOCCHIO_VERSION}"


def _refused(reason: str) -> tuple[None, str]:
    warnings.warn(f"mmnn's compiled helper is off: {reason}", NativeHelperDisabled, 3)
    return None, reason


ROWS, _STATUS = _load()


def native_status() -> str:
    """Whether Pinocchio's per-row calls are made by the compiled helper, and why."""
    return _STATUS


__all__ = ["ROWS", "NativeHelperDisabled", "native_status"]
