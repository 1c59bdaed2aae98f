"""The league table's tuning: every decoupler gets the same budget.

For each sensor case (ideal, realistic, stress), ``mmnn.tune`` tunes each
tunable decoupler (the paper's RBF, mmnn's default, DOB, TDE, ESO, the
mini-model feedforward) on experiments A and B together, with one setting
shared by A and B, by the league's rule (``docs/tuning.md``): a grid over
the decoupler's own parameters sized to the budget, refined around its
best; the effort bound (correction RMS at most 4x the true coupling's on
both); ranked by the geometric mean of the two reductions; the best stable
with margin (its gain-like parameter doubled neither diverges nor doubles
the error on A or B), else the next. The budget is 15 runs per decoupler
per scenario, 30 per decoupler and case as the league has always had.

Seeds: the realistic and stress scenarios report seed 2 and are tuned on
seed 1; the ideal scenarios report the paper's seed 1 (B's disturbance) and
are tuned on seed 2 (A is deterministic: its tuning and report coincide).

    python examples/tune_league.py [--cases ideal realistic stress]
        [--decouplers rbf dob ...] [--out out/tune_league] [--workers N]

Writes ``OUT/<case>/``: ``tuned_paper_a*.toml`` and ``tuned_paper_b*.toml``
(the scenarios with the tuned ``[decoupler.<type>]`` tables),
``tuning.json`` (every run, the chosen settings) and ``tuning.md`` (tuned vs
untuned vs floor), and prints the table.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mmnn
from mmnn.tuning import TUNABLE

#: The sensor cases: their scenarios and the tuning seed.
CASES = {
    "ideal": (("paper_a", "paper_b"), 2),
    "realistic": (("paper_a_realistic", "paper_b_realistic"), 1),
    "stress": (("paper_a_stress", "paper_b_stress"), 1),
}
#: Runs per decoupler per scenario: 30 per decoupler over A and B.
BUDGET = 15


def main() -> None:
    """Tune each case, print its table, write its files."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES))
    parser.add_argument("--decouplers", nargs="+", default=list(TUNABLE))
    parser.add_argument("--out", default="out/tune_league")
    parser.add_argument("--workers", type=int)
    args = parser.parse_args()
    for case in args.cases:
        names, seed = CASES[case]
        outcome = mmnn.tune(
            names,
            Path(args.out) / case,
            decouplers=args.decouplers,
            budget=BUDGET,
            workers=args.workers,
            tuning_seed=seed,
            progress=True,
        )
        print(f"# {case}: {', '.join(names)}")
        print("\n".join(outcome.summary_lines()), flush=True)


if __name__ == "__main__":
    main()
