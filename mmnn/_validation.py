"""Input checks shared by every layer; each raises an :class:`MmnnError`."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

import numpy as np

from .errors import InvalidParameter, NonFiniteValue, ShapeMismatch


def as_vector(value, size: int, name: str) -> np.ndarray:
    """Return ``value`` as a finite float vector of length ``size``.

    Args:
        value: array-like input.
        size: expected length.
        name: name used in the error message.

    Raises:
        ShapeMismatch: wrong shape.
        NonFiniteValue: NaN or infinity in the input.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise InvalidParameter(name, value, "expected an array of numbers") from err
    if array.shape != (size,):
        raise ShapeMismatch(name, (size,), array.shape)
    if not np.all(np.isfinite(array)):
        raise NonFiniteValue(name, array)
    return array


def as_matrix(value, shape: tuple[int, int], name: str) -> np.ndarray:
    """Return ``value`` as a finite float matrix of the given shape."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise InvalidParameter(name, value, "expected an array of numbers") from err
    if array.shape != tuple(shape):
        raise ShapeMismatch(name, tuple(shape), array.shape)
    if not np.all(np.isfinite(array)):
        raise NonFiniteValue(name, array)
    return array


def positive(value, name: str) -> float:
    """Return ``value`` as a float, requiring it to be finite and > 0."""
    number = _as_float(value, name)
    if not number > 0.0:
        raise InvalidParameter(name, value, "must be > 0")
    return number


def non_negative(value, name: str) -> float:
    """Return ``value`` as a float, requiring it to be finite and >= 0."""
    number = _as_float(value, name)
    if not number >= 0.0:
        raise InvalidParameter(name, value, "must be >= 0")
    return number


def finite(value, name: str) -> float:
    """Return ``value`` as a finite float."""
    return _as_float(value, name)


def positive_vector(value, size: int, name: str) -> np.ndarray:
    """Broadcast a scalar or vector to length ``size``; every entry > 0."""
    if np.ndim(value) == 0:
        array = np.full(size, _as_float(value, name))
    else:
        array = as_vector(value, size, name)
    if np.any(array <= 0.0):
        raise InvalidParameter(name, value, "every entry must be finite and > 0")
    return array


def integer(value, name: str, requirement: str) -> int:
    """Return ``value`` as an int: a Python or numpy integer, not a bool.

    Raises:
        InvalidParameter: anything else, with ``requirement`` as the reason.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidParameter(name, value, requirement)
    return int(value)


def seed(value, name: str) -> int:
    """Return ``value`` as a seed for :func:`numpy.random.default_rng`.

    A seed is an integer in ``0 .. 2**63 - 1`` (numpy refuses negative
    ones deep inside its seed sequence; this names the setting).
    """
    number = integer(value, name, "a seed must be an integer")
    if not 0 <= number < 2**63:
        raise InvalidParameter(name, value, "a seed must be in 0 .. 2**63 - 1")
    return number


def below_nyquist(frequency: float, dt: float, name: str) -> float:
    """Require a frequency [Hz] strictly below the Nyquist rate of step ``dt``.

    A signal at or above ``1 / (2 dt)`` is not what a step-``dt`` loop
    sees: it aliases to a lower frequency.
    """
    nyquist = 0.5 / dt
    if not frequency < nyquist:
        raise InvalidParameter(
            name,
            frequency,
            f"must be below the Nyquist frequency {nyquist:g} Hz of dt = {dt:g} s",
        )
    return frequency


def available_memory() -> float | None:
    """Memory a new allocation can take now [bytes] (None if unknown).

    ``MemAvailable`` of ``/proc/meminfo`` on Linux, else the physical
    memory.
    """
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def check_allocation(n_bytes: float, name: str, value, what: str) -> None:
    """Refuse, before allocating, ``n_bytes`` that the machine does not have.

    Args:
        n_bytes: size of the planned allocation [bytes].
        name: the setting that asks for it (for the message).
        value: that setting's value.
        what: what is allocated, for the message.

    Raises:
        InvalidParameter: more than the memory available now.
    """
    available = available_memory()
    if available is not None and n_bytes > available:
        raise InvalidParameter(
            name,
            value,
            f"{what} needs {n_bytes / 2**30:.3g} GiB, more than the "
            f"{available / 2**30:.3g} GiB available; shorten the run",
        )


def one_of(value: str, choices: Sequence[str], name: str) -> str:
    """Require ``value`` to be one of ``choices``."""
    if value not in choices:
        raise InvalidParameter(name, value, f"must be one of {', '.join(choices)}")
    return value


def _as_float(value, name: str) -> float:
    if isinstance(value, bool):
        raise InvalidParameter(name, value, "expected a number, got a bool")
    try:
        number = float(value)
    except (TypeError, ValueError) as err:
        raise InvalidParameter(name, value, "expected a number") from err
    if not math.isfinite(number):
        raise InvalidParameter(name, value, "must be finite")
    return number
