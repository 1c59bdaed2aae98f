"""What a study's rows say: percentiles per decoupler, reduction along each axis.

Plain numbers from the results table, for the figures, the index page and
the command's printout. Diverged runs have no metrics: they are counted,
not averaged. Percentiles are numpy's (linear interpolation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

#: The percentiles reported [%].
PERCENTILES = (5.0, 50.0, 95.0)


@dataclass(frozen=True)
class Spread:
    """Percentiles of one quantity over a set of runs.

    Attributes:
        p5: 5th percentile (NaN without a run).
        p50: median.
        p95: 95th percentile.
        n: runs that have the quantity (diverged runs do not).
    """

    p5: float
    p50: float
    p95: float
    n: int

    @classmethod
    def of(cls, values) -> Spread:
        """The spread of ``values`` (None and NaN left out)."""
        array = np.array([v for v in values if v is not None], dtype=float)
        array = array[~np.isnan(array)]
        if array.size == 0:
            return cls(math.nan, math.nan, math.nan, 0)
        p5, p50, p95 = np.percentile(array, PERCENTILES)
        return cls(float(p5), float(p50), float(p95), int(array.size))


@dataclass(frozen=True)
class DecouplerSummary:
    """One decoupler over every run of the study.

    Attributes:
        decoupler: the type.
        runs: its runs.
        diverged: how many of them diverged.
        rms_error_m: percentiles of the RMS true error [m].
        reduction: percentiles of RMS(none)/RMS(run) (the paired none run).
    """

    decoupler: str
    runs: int
    diverged: int
    rms_error_m: Spread
    reduction: Spread


def percentile_table(table: pa.Table, decouplers) -> list[DecouplerSummary]:
    """5/50/95 % of ``rms_error_m`` and of the reduction, per decoupler."""
    rows = table.select(
        ["decoupler", "rms_error_m", "reduction_factor", "diverged"]
    ).to_pylist()
    out = []
    for decoupler in decouplers:
        mine = [r for r in rows if r["decoupler"] == decoupler]
        out.append(
            DecouplerSummary(
                decoupler,
                len(mine),
                sum(1 for r in mine if r["diverged"]),
                Spread.of(r["rms_error_m"] for r in mine),
                Spread.of(r["reduction_factor"] for r in mine),
            )
        )
    return out


def along_axis(
    table: pa.Table, axis: str, values, decouplers, quantity: str = "reduction_factor"
) -> dict[str, list[Spread]]:
    """Per decoupler, the spread of ``quantity`` at each value of grid axis ``axis``.

    The runs at one value of the axis are pooled over the random samples
    and over the study's other grid axes.
    """
    rows = table.select(["decoupler", axis, quantity]).to_pylist()
    out = {}
    for decoupler in decouplers:
        out[decoupler] = [
            Spread.of(
                r[quantity]
                for r in rows
                if r["decoupler"] == decoupler and _same(r[axis], value)
            )
            for value in values
        ]
    return out


def _same(a, b) -> bool:
    if isinstance(b, tuple):
        return a is not None and tuple(a) == b
    return a == b


def percentile_markdown(summaries: list[DecouplerSummary]) -> str:
    """The percentile table as Markdown (errors in micrometres)."""
    lines = [
        "| decoupler | runs | diverged | RMS error 5 % [um] | 50 % | 95 % "
        "| reduction 5 % | 50 % | 95 % |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in summaries:
        e, r = s.rms_error_m, s.reduction
        lines.append(
            f"| {s.decoupler} | {s.runs} | {s.diverged} | {_um(e.p5)} | {_um(e.p50)} "
            f"| {_um(e.p95)} | {_x(r.p5)} | {_x(r.p50)} | {_x(r.p95)} |"
        )
    return "\n".join(lines) + "\n"


def _um(value: float) -> str:
    return "-" if math.isnan(value) else f"{value * 1e6:.3g}"


def _x(value: float) -> str:
    return "-" if math.isnan(value) else f"{value:.3g}"
