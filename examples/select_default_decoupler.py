"""How the defaults of the prediction-error decoupler were selected.

Grid over the least-squares initial covariance p0, the prediction-error
filter's cut-off and the forgetting memory, on the realistic scenarios of
experiments A and B with noise seed 1 (the reported results use seed 2).
Rule: among the settings whose reduction on A is within 0.5 % of the best
(A sits at the sensor-limited floor for all of them), take the best on B.

    python examples/select_default_decoupler.py [--out out/select_default]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
from pathlib import Path

from mmnn.experiments import load_scenario
from mmnn.experiments.sweep import run_sweep

GRID = {
    "decoupler.prediction_error.initial_covariance": (1.0, 10.0, 100.0),
    "decoupler.prediction_error.filter_cutoff": (1.0, 2.0, 5.0),  # [Hz]
    "decoupler.prediction_error.memory": (2.0, 5.0, 10.0),  # [s]
}


def main() -> None:
    """Run the grid on seed 1 and print the ranking."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/select_default")
    args = parser.parse_args()
    points = [
        dict(zip(GRID, values, strict=True))
        for values in itertools.product(*GRID.values())
    ]
    ratios = {}
    for name in ("paper_a_realistic", "paper_b_realistic"):
        scenario = dataclasses.replace(load_scenario(name), seed=1)
        runs = run_sweep(scenario, [{"decoupler.type": "none"}, *points])
        base = runs[0]["rms_error_m"]
        ratios[name] = [
            0.0 if r["diverged"] else base / r["rms_error_m"] for r in runs[1:]
        ]
    a, b = ratios["paper_a_realistic"], ratios["paper_b_realistic"]
    near_best = [i for i in range(len(points)) if a[i] >= 0.995 * max(a)]
    chosen = max(near_best, key=lambda i: b[i])
    rows = sorted(range(len(points)), key=lambda i: (-a[i], -b[i]))
    for i in rows:
        mark = "  <- chosen" if i == chosen else ""
        print(f"{points[i]}: A {a[i]:6.1f}x  B {b[i]:5.1f}x{mark}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = {"points": points, "A": a, "B": b, "chosen": points[chosen], "seed": 1}
    (out / "selection.json").write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
