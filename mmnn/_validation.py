"""Input checks shared by every layer; each raises an :class:`MmnnError`."""

from __future__ import annotations

import math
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
