r"""What :func:`~mmnn.tuning.tune` searches: each decoupler's own parameters.

A decoupler's :class:`SearchSpace` is a few :class:`Axis` objects (a
log-scaled range or a list of values) and its gain-like parameter, the one
the margin check doubles. Nothing here is of one arm:

- cut-offs and bandwidths are set from the scenario's control period
  ``dt``: their grid tops at a third of the Nyquist frequency
  :math:`f_N = 1/(2\,dt)` (167 Hz at 1 kHz, 21 Hz at 125 Hz) and spans six
  octaves below it (four for the TDE's filter on its estimate); no value,
  doubled or refined, exceeds :data:`NYQUIST_SHARE` of :math:`f_N` (480 Hz
  at 1 kHz, as the league had);
- the RBF's adaptation gain :math:`\Gamma` [1/s] moves the weights (an
  acceleration [m/s^2]) by :math:`\Gamma\,\phi\,e_v` from an error [m/s]:
  its best value scales with the coupling over the error, so with the arm,
  the disturbance and the sensors (on the paper's arm the league's best
  ranged from 50 with realistic sensors to 2e5 with ideal ones). Its range
  is five decades, 1e1 to 1e6, around the default 1e4, and the search
  refines around the best of them;
- mmnn's default searches its memory [s] and prediction-error filter [Hz]
  on ranges of the signal's time scales, not of one arm.

:func:`grid` sizes a space's grid to a number of runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ..decouplers import DECOUPLERS

#: Share of the Nyquist frequency no cut-off or bandwidth reaches.
NYQUIST_SHARE = 0.96
#: The top of a cut-off grid, as a share of the Nyquist frequency.
GRID_TOP_SHARE = 1.0 / 3.0
#: Levels of a log axis that count as much as a list axis's every value
#: when a grid is shared out (a log axis may grow past them).
LOG_LEVELS = 6


@dataclass(frozen=True)
class Axis:
    """One parameter of a search space.

    Attributes:
        name: the key in ``[decoupler.<type>]``.
        low: a log axis's lowest grid value (None for a list axis).
        high: its highest grid value.
        values: a list axis's values, the preferred (the default) first.
        cap: the largest value a refinement or the margin check may reach
            (None: unbounded).
        unit: for tables and docs.
    """

    name: str
    low: float | None = None
    high: float | None = None
    values: tuple = ()
    cap: float | None = None
    unit: str = ""

    @property
    def is_log(self) -> bool:
        """A log-scaled range (else a list of values)."""
        return self.low is not None

    @property
    def most(self) -> int:
        """Its levels counted as full (a list's length; :data:`LOG_LEVELS`)."""
        return LOG_LEVELS if self.is_log else len(self.values)

    def levels(self, k: int) -> list:
        """``k`` values of this axis: log-spaced over the range, or a list's first.

        One level of a log axis is the geometric middle of its range; a
        list axis spreads ``k`` levels evenly over its values, first
        included.
        """
        if not self.is_log:
            n = len(self.values)
            picks = sorted({round(i * (n - 1) / max(k - 1, 1)) for i in range(k)})
            return [self.values[i] for i in picks[:k]]
        if k == 1:
            return [_round(math.sqrt(self.low * self.high))]
        ratio = (self.high / self.low) ** (1.0 / (k - 1))
        return [_round(self.low * ratio**i) for i in range(k)]

    def step(self, k: int) -> float:
        """The ratio between neighbouring levels of a ``k``-level log grid."""
        return (self.high / self.low) ** (1.0 / max(k - 1, 1))

    def clip(self, value: float) -> float:
        """``value`` within the cap."""
        return value if self.cap is None else min(value, self.cap)


@dataclass(frozen=True)
class SearchSpace:
    """A decoupler's parameters to tune.

    Attributes:
        kind: the decoupler type.
        axes: its parameters.
        gain: the gain-like parameter the margin check doubles (None: the
            decoupler is not in a loop, no margin check).
        gain_cap: the largest value of the doubled gain (None: unbounded).
    """

    kind: str
    axes: tuple[Axis, ...]
    gain: str | None
    gain_cap: float | None = None


def _round(value: float) -> float:
    """Four significant digits: a table's value that reads as it runs."""
    return float(f"{value:.4g}")


def search_space(kind: str, dt: float) -> SearchSpace:
    """The search space of decoupler ``kind`` for a loop of period ``dt`` [s].

    Raises:
        KeyError: a type without a search space (see :data:`TUNABLE`).
    """
    nyquist = 0.5 / dt  # [Hz]
    cap = NYQUIST_SHARE * nyquist
    top = GRID_TOP_SHARE * nyquist
    source = Axis("source", values=("end_point", "joints"))
    window = Axis("window", values=(16, 8, 12, 24))
    spaces = {
        "rbf": SearchSpace(
            "rbf", (Axis("adaptation_gain", 1e1, 1e6, unit="1/s"),), "adaptation_gain"
        ),
        "prediction_error": SearchSpace(
            "prediction_error",
            (
                Axis("memory", 2.5, 40.0, unit="s"),
                Axis("filter_cutoff", 0.25, min(4.0, top), cap=cap, unit="Hz"),
                window,
            ),
            "initial_covariance",
        ),
        "dob": SearchSpace(
            "dob",
            (Axis("cutoff", top / 64, top, cap=cap, unit="Hz"), source),
            "cutoff",
            cap,
        ),
        "tde": SearchSpace(
            "tde",
            (
                Axis("cutoff", top / 16, top, cap=cap, unit="Hz"),
                Axis("gain", values=(1.0, 0.5)),
                source,
            ),
            "cutoff",
            cap,
        ),
        "eso": SearchSpace(
            "eso",
            (Axis("bandwidth", top / 64, top, cap=cap, unit="Hz"), source),
            "bandwidth",
            cap,
        ),
        "feedforward": SearchSpace(
            "feedforward",
            (
                window,
                Axis("order", values=(3, 2)),
                Axis("prediction", values=("ahead", "none")),
            ),
            None,
        ),
    }
    return spaces[kind]


#: The decouplers :func:`~mmnn.tuning.tune` can tune, in the league's order.
TUNABLE: tuple[str, ...] = (
    "rbf",
    "prediction_error",
    "dob",
    "tde",
    "eso",
    "feedforward",
)


def grid(space: SearchSpace, n: int) -> list[dict]:
    """At most ``n`` settings over ``space``'s axes, every combination of levels.

    The levels are shared out one at a time to the axis least filled
    (levels over :attr:`Axis.most`; the first such axis on a tie) while the
    grid stays within ``n``: a list axis (a source, a window) gets all its
    values before a log axis passes :data:`LOG_LEVELS`.
    """
    counts = grid_counts(space, n)
    settings = [{}]
    for axis, k in zip(space.axes, counts, strict=True):
        settings = [{**s, axis.name: v} for s in settings for v in axis.levels(k)]
    return settings


def grid_counts(space: SearchSpace, n: int) -> list[int]:
    """The levels per axis of :func:`grid`."""
    counts = [1] * len(space.axes)
    while True:
        growable = [
            i
            for i, axis in enumerate(space.axes)
            if (axis.is_log or counts[i] < axis.most)
            and math.prod(counts) // counts[i] * (counts[i] + 1) <= n
        ]
        if not growable:
            return counts
        i = min(growable, key=lambda j: (counts[j] / space.axes[j].most, j))
        counts[i] += 1


def refinements(space: SearchSpace, best: dict, counts: list[int], m: int) -> list:
    """Up to ``m`` settings around ``best`` on its log axes, one axis at a time.

    Each log axis of more than one level gets its share of ``m``: the
    best's value times the grid's step to the powers ``±1/(h+1), ..., ±h/(h+1)``
    (between the best and its neighbours; past the grid's end at an edge,
    within the axis's cap).
    """
    axes = [
        (axis, k)
        for axis, k in zip(space.axes, counts, strict=True)
        if axis.is_log and k > 1
    ]
    if not axes or m < 1:
        return []
    out = []
    share = m // len(axes)
    for axis, k in axes:
        half = math.ceil(share / 2)
        powers = [s * j / (half + 1) for j in range(1, half + 1) for s in (1, -1)]
        for power in powers[:share]:
            value = _round(axis.clip(best[axis.name] * axis.step(k) ** power))
            candidate = {**best, axis.name: value}
            if candidate != best and candidate not in out:
                out.append(candidate)
    return out


def check_spaces() -> None:
    """Every axis and gain names a field of its decoupler's settings.

    Raises:
        KeyError: one that does not (a renamed setting).
    """
    for kind in TUNABLE:
        space = search_space(kind, 1e-3)
        names = {f.name for f in fields(DECOUPLERS[kind].settings)}
        for key in [a.name for a in space.axes] + [space.gain] * bool(space.gain):
            if key not in names:
                raise KeyError(f"[decoupler.{kind}] has no setting {key!r}")
