"""A study's runs: grid points x samples x decouplers, each with its changes.

Points are the full factorial of ``[grid]`` in file order (the last axis
varies fastest); sample ``s`` of every point draws the same values; each
(point, sample) runs once with each decoupler. A run's id names it in the
results (``p3-s12-rbf``) and is the name of its part file.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

from ..config import coerce
from .paths import field_hint
from .spec import Study


@dataclass(frozen=True)
class RunSpec:
    """One run of a study.

    Attributes:
        run_id: ``p<point>-s<sample>-<decoupler>``.
        point: grid point index.
        sample: Monte Carlo sample index (0 without ``[random]``).
        decoupler: the decoupler type.
        values: per study path, the value this run gives it.
    """

    run_id: str
    point: int
    sample: int
    decoupler: str
    values: dict

    @property
    def changes(self) -> dict:
        """The dotted-path changes to the base scenario, decoupler included."""
        return {**self.values, "decoupler.type": self.decoupler}

    @property
    def pair(self) -> tuple[int, int]:
        """What runs pair on: (point, sample)."""
        return self.point, self.sample


def run_id(point: int, sample: int, decoupler: str) -> str:
    """The id of a run (and the stem of its part file)."""
    return f"p{point}-s{sample}-{decoupler}"


def grid_points(study: Study) -> list[dict]:
    """The grid's points, in order: one mapping path -> value each."""
    paths = list(study.grid)
    return [
        dict(zip(paths, combo, strict=True))
        for combo in itertools.product(*study.grid.values())
    ]


def sample_values(study: Study, sample: int) -> dict:
    """The drawn values of sample ``sample``, as their fields hold them."""
    return {
        d.path: coerce(d.draw(study.seed, sample), field_hint(d.path), d.path)
        for d in study.draws
    }


def plan_runs(study: Study) -> list[RunSpec]:
    """Every run of the study, ``none`` first within each (point, sample)."""
    order = sorted(study.decouplers, key=lambda d: d != "none")
    samples = [sample_values(study, s) for s in range(study.samples)]
    runs = []
    for point, grid in enumerate(grid_points(study)):
        for sample, drawn in enumerate(samples):
            values = {**study.fixed, **grid, **drawn}
            for decoupler in order:
                runs.append(
                    RunSpec(
                        run_id(point, sample, decoupler),
                        point,
                        sample,
                        decoupler,
                        values,
                    )
                )
    return runs
