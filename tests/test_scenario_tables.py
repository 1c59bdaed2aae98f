"""The shipped scenarios' tuned decoupler tables belong to their sensor case.

Each sensor case (ideal, realistic, stress) has its own tuned
``[decoupler.<type>]`` tables. The realistic scenarios extend the ideal
ones and the stress ones extend the realistic ones, so a key tuned in a
parent but not restated in the child silently carries the parent case's
value over (the realistic default once ran with the ideal case's
prediction window). Every key a parent's table sets must be set again by
the child that has its own tuning.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from mmnn.config import read_toml
from mmnn.decouplers import DECOUPLERS

SCENARIOS = Path(__file__).resolve().parents[1] / "mmnn" / "scenarios"

#: child -> parent, for every scenario that carries its own case's tuning
TUNED = {
    "paper_a_realistic": "paper_a",
    "paper_b_realistic": "paper_b",
    "paper_a_stress": "paper_a_realistic",
    "paper_b_stress": "paper_b_realistic",
}


def _tables(name: str) -> dict[str, dict]:
    decoupler = read_toml(SCENARIOS / f"{name}.toml").get("decoupler", {})
    return {k: v for k, v in decoupler.items() if k in DECOUPLERS}


@pytest.mark.parametrize("child", sorted(TUNED))
def test_tuned_tables_restate_every_key_of_the_parent_case(child):
    parent = TUNED[child]
    assert _tables(child), f"{child} has no tuned tables"
    mine = _tables(child)
    for kind, table in _tables(parent).items():
        missing = set(table) - set(mine.get(kind, {}))
        assert not missing, f"{child}: [decoupler.{kind}] inherits {missing}"
