"""Pieces that step many environments at once, stacked from single ones.

Every stateful piece of the closed loop (a sensor's data path, the
controller's signal processing, a decoupler, the plant) keeps its numbers
in arrays with a leading environment axis and steps every environment in
one call; a single run is one environment. A piece says which of its
attributes are per environment (``env_fields``: arrays with that leading
axis, or lists with one entry per environment), which describe its
structure (``shared``: what pieces must have in common to be stacked) and
which are pieces of their own (``parts``). From that, :class:`Stacked`
gives every piece the same two operations:

- :meth:`Stacked.stack`: one piece for N environments from N pieces built
  one environment each (equal :meth:`Stacked.stack_key`);
- :meth:`Stacked.keep`: drop environments (a run that ended leaves its
  batch).

Buffers a piece writes its outputs into are made by its ``_allocate()``
for its current number of environments, after a stack or a keep too.

A piece that cannot be stacked (a user's own decoupler, say) runs behind
:class:`PerEnv`, which calls one single piece per environment.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np

from .errors import ConfigurationError


def _frozen(value):
    """A hashable stand-in of a structural value (arrays by content)."""
    if isinstance(value, np.ndarray):
        return ("array", value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, list | tuple):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, dict):
        return tuple(sorted((k, _frozen(v)) for k, v in value.items()))
    if isinstance(value, Stacked):
        return value.stack_key()
    return value


class Stacked:
    """A stateful piece with a leading environment axis (see the module docstring).

    Class attributes:
        env_fields: attributes holding per-environment values: arrays whose
            first axis is the environment, lists with one entry per
            environment, or None (not set yet, in every environment).
        shared: attributes that pieces must have equal to be stacked.
        parts: attributes holding pieces of their own (or None, or a list
            of pieces).

    Attributes:
        n_env: number of environments.
    """

    env_fields: tuple[str, ...] = ()
    shared: tuple[str, ...] = ()
    parts: tuple[str, ...] = ()
    n_env: int = 1

    def _allocate(self) -> None:
        """Make the output buffers for :attr:`n_env` environments (none here)."""

    def stack_key(self) -> tuple:
        """What a piece must share with others to be stacked with them."""
        return (
            type(self),
            tuple((name, _frozen(getattr(self, name))) for name in self.shared),
            tuple((name, _part_key(getattr(self, name))) for name in self.parts),
        )

    @classmethod
    def stack(cls, pieces: Sequence[Stacked]):
        """One piece stepping every environment of ``pieces``, in their order.

        Raises:
            ConfigurationError: the pieces differ in structure.
        """
        pieces = list(pieces)
        if not pieces:
            raise ConfigurationError("nothing to stack")
        first = pieces[0]
        if len(pieces) == 1:
            return first
        key = first.stack_key()
        for piece in pieces[1:]:
            if piece.stack_key() != key:
                raise ConfigurationError(
                    f"these {type(first).__name__} pieces differ in structure "
                    f"({', '.join(first.shared) or 'type'}) and cannot be stacked"
                )
        out = copy.copy(first)
        for name in first.env_fields:
            setattr(out, name, _concatenate([getattr(p, name) for p in pieces]))
        for name in first.parts:
            members = [getattr(p, name) for p in pieces]
            if isinstance(members[0], list):  # a list of pieces, stacked by position
                stacked = [stack_pieces(list(m)) for m in zip(*members, strict=True)]
                setattr(out, name, stacked)
            elif members[0] is not None:
                setattr(out, name, stack_pieces(members))
        out.n_env = sum(p.n_env for p in pieces)
        out._allocate()
        return out

    def keep(self, rows: np.ndarray) -> None:
        """Keep the environments ``rows`` (indices, in order), in place."""
        rows = np.asarray(rows, dtype=np.int64)
        for name in self.env_fields:
            value = getattr(self, name)
            if isinstance(value, list):
                setattr(self, name, [value[i] for i in rows])
            elif value is not None:
                setattr(self, name, value[rows])
        for name in self.parts:
            part = getattr(self, name)
            for member in part if isinstance(part, list) else [part]:
                if member is not None:
                    member.keep(rows)
        self.n_env = int(rows.size)
        self._allocate()


def _part_key(part):
    """The stack key of a part: a piece, a list of pieces, or None."""
    if part is None:
        return None
    if isinstance(part, list):
        return tuple(stack_key(p) for p in part)
    return stack_key(part)


def _concatenate(values: list):
    """Per-environment values of several pieces, joined along the first axis."""
    if all(v is None for v in values):
        return None
    if any(v is None for v in values):
        raise ConfigurationError("cannot stack pieces of which only some have started")
    if isinstance(values[0], list):
        return [item for value in values for item in value]
    return np.concatenate(values, axis=0)


def stack_key(piece) -> tuple:
    """A piece's :meth:`Stacked.stack_key`; for any other object, its type.

    Objects of one type that are not :class:`Stacked` are run side by side
    (:class:`PerEnv`) when the pieces holding them are stacked.
    """
    if isinstance(piece, Stacked):
        return piece.stack_key()
    if isinstance(piece, PerEnv):
        return ("per-env", type(piece.pieces[0]))
    return ("per-env", type(piece))


def stack_pieces(pieces: Sequence):
    """One piece for every environment of ``pieces``.

    Pieces of one structure are stacked (:meth:`Stacked.stack`); any other
    list is run one piece per environment (:class:`PerEnv`).
    """
    pieces = list(pieces)
    if len(pieces) == 1:
        return pieces[0]
    if (
        all(isinstance(p, Stacked) for p in pieces)
        and len({p.stack_key() for p in pieces}) == 1
    ):
        return type(pieces[0]).stack(pieces)
    singles = []
    for piece in pieces:
        singles.extend(piece.pieces if isinstance(piece, PerEnv) else [piece])
    return PerEnv(singles)


class PerEnv:
    """Single-environment pieces run side by side, one call each.

    Any method of the pieces is called on each with its environment's rows
    of the arguments: an array whose first axis has one row per
    environment becomes that row (kept 2-D, ``[e : e + 1]``), an object with
    a ``rows(start, stop)`` method its rows; anything else is passed as it
    is. Array results are stacked along the first axis; other results are
    returned as a list.

    Args:
        pieces: one piece per environment, each stepping one environment.
    """

    def __init__(self, pieces: Sequence):
        self.pieces = list(pieces)
        self.n_env = len(self.pieces)

    def __getattr__(self, name: str):
        values = [getattr(p, name) for p in self.__dict__.get("pieces", ())]
        if not values:
            raise AttributeError(name)
        if not callable(values[0]):
            if isinstance(values[0], np.ndarray):
                return np.concatenate(values, axis=0)
            return values[0]

        def each(*args, **kwargs):
            results = []
            for e, method in enumerate(values):
                row = [_row(a, e, self.n_env) for a in args]
                named = {k: _row(v, e, self.n_env) for k, v in kwargs.items()}
                results.append(method(*row, **named))
            if results and isinstance(results[0], np.ndarray):
                return np.concatenate(results, axis=0)
            if all(r is None for r in results):
                return None
            return results

        return each

    def keep(self, rows) -> None:
        """Keep the environments ``rows``."""
        self.pieces = [self.pieces[i] for i in np.asarray(rows, dtype=np.int64)]
        self.n_env = len(self.pieces)


def _row(value, e: int, n: int):
    """Environment ``e``'s part of an argument of :class:`PerEnv`."""
    if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == n:
        return value[e : e + 1]
    rows = getattr(value, "rows", None)
    if callable(rows):
        return rows(e, e + 1)
    return value
