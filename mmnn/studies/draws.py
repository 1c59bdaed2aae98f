"""Monte Carlo draws: one distribution per dotted path, seeded per sample.

A draw depends on the study's seed, the sample index and the path only:
every grid point and every decoupler of a sample see the same value, runs
pair on (grid point, sample), and adding a path to ``[random.draw]`` does
not change the others' values.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..config import coerce
from ..errors import ScenarioError
from .errors import StudyError

#: The distributions a study file may name, and what each takes.
DISTRIBUTIONS = {
    "integers": "[low, high], integers, both inclusive",
    "uniform": "[low, high], real numbers",
    "normal": "[mean, std], real numbers, std >= 0",
    "choice": "[value, ...], one of them, each equally likely",
}


@dataclass(frozen=True)
class Distribution:
    """One ``[random.draw]`` entry.

    Attributes:
        path: the dotted scenario path it sets.
        kind: one of :data:`DISTRIBUTIONS`.
        args: its arguments, as the file gives them.
    """

    path: str
    kind: str
    args: tuple

    def draw(self, seed: int, sample: int):
        """The value of sample ``sample`` under study seed ``seed``."""
        rng = np.random.default_rng([seed, sample, zlib.crc32(self.path.encode())])
        if self.kind == "integers":
            return int(rng.integers(self.args[0], self.args[1], endpoint=True))
        if self.kind == "uniform":
            return float(rng.uniform(self.args[0], self.args[1]))
        if self.kind == "normal":
            return float(rng.normal(self.args[0], self.args[1]))
        return self.args[int(rng.integers(len(self.args)))]

    def prototypes(self) -> list:
        """Values of the type every draw has (for checks and column types)."""
        if self.kind == "integers":
            return [int(self.args[0])]
        if self.kind in ("uniform", "normal"):
            return [0.5]  # not an integer: an integer field refuses it
        return list(self.args)


def read_distribution(path: str, entry, hint) -> Distribution:
    """Read ``"path" = { kind = [...] }`` and check it against the field.

    Args:
        path: the dotted path.
        entry: the entry's table.
        hint: the field's type hint (:func:`~.paths.field_hint`).

    Raises:
        StudyError: unknown distribution, bad arguments, or values that do
            not fit the field (``uniform`` on an integer field).
    """
    where = f"[random.draw] {path}"
    if not isinstance(entry, Mapping) or len(entry) != 1:
        raise StudyError(
            f"{where}: expected one distribution, e.g. {{ uniform = [0.0, 1.0] }}; "
            f"got {entry!r}"
        )
    ((kind, args),) = entry.items()
    if kind not in DISTRIBUTIONS:
        known = "; ".join(f"{k} = {v}" for k, v in DISTRIBUTIONS.items())
        raise StudyError(f"{where}: unknown distribution {kind!r}; known: {known}")
    if not isinstance(args, list) or (kind != "choice" and len(args) != 2):
        raise StudyError(f"{where}: {kind} takes {DISTRIBUTIONS[kind]}; got {args!r}")
    if kind == "choice":
        if not args:
            raise StudyError(f"{where}: choice needs at least one value")
    else:
        _check_bounds(where, kind, args)
    distribution = Distribution(path, kind, tuple(args))
    for value in distribution.prototypes():
        try:
            coerce(value, hint, where)
        except ScenarioError as err:
            raise StudyError(
                f"{where}: {kind} gives {type(value).__name__} values, which the "
                f"field does not take ({err})"
            ) from err
    if kind == "choice":  # stored as the field holds them (3 -> 3.0, lists -> tuples)
        distribution = Distribution(
            path, kind, tuple(coerce(v, hint, where) for v in args)
        )
    return distribution


def _check_bounds(where: str, kind: str, args: list) -> None:
    numbers = all(
        isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a)
        for a in args
    )
    if not numbers:
        raise StudyError(f"{where}: {kind} takes two finite numbers; got {args!r}")
    if kind == "integers":
        if not all(isinstance(a, int) for a in args) or args[0] > args[1]:
            raise StudyError(
                f"{where}: integers takes [low, high], integers with low <= high; "
                f"got {args!r}"
            )
    elif kind == "uniform" and args[0] > args[1]:
        raise StudyError(f"{where}: uniform takes [low, high] with low <= high")
    elif kind == "normal" and args[1] < 0:
        raise StudyError(f"{where}: normal takes [mean, std] with std >= 0")
