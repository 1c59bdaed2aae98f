"""mmnn's default against the former one, the feedforward and the floor.

Each shipped scenario (or file) is run, 10 s by default with the metrics
over its second half, with no decoupler, the default
(``prediction_error``), the former default (``prediction_error`` with
``regressor = "rbf"``, where the scenario declares what it needs), the
mini-model feedforward and the sensor-limited floor, all runs of one arm
stepped together (:func:`mmnn.experiments.batch.run_experiments`). The
scenarios' own tables apply; ``--no-table`` drops their
``[decoupler.prediction_error]`` table. Printed: RMS with no decoupler and
each reduction RMS(none) / RMS, with what the default's supervisor did.

    python benchmarks/shipped_default.py [SCENARIO ...] [--duration 10]
        [--no-table]
"""

from __future__ import annotations

import argparse
import dataclasses

from mmnn.errors import MmnnError, SimulationDiverged
from mmnn.experiments import build_experiment, load_scenario
from mmnn.experiments.batch import run_experiments
from mmnn.experiments.sweep import patched
from mmnn.studies.run import window_metrics

SCENARIOS = (
    "paper_a_realistic",
    "paper_b_realistic",
    "ur5_rtde",
    "paper_a",
    "paper_b",
    "paper_a_stress",
    "paper_b_stress",
    "paper_a_robust",
    "paper_b_robust",
    "paper_a_flexible",
    "ur5_spatial_random",
    "panda_spatial_sinusoid",
    "ur5_spatial_sinusoid",
    "ur5_moving",
)

CASES = {
    "none": {"decoupler.type": "none"},
    "default": {"decoupler.type": "prediction_error"},
    "former": {
        "decoupler.type": "prediction_error",
        "decoupler.prediction_error.regressor": "rbf",
    },
    "feedforward": {"decoupler.type": "feedforward"},
    "floor": {"decoupler.type": "floor"},
}


def scenario_for(name: str, duration: float, table: bool):
    """The scenario at ``duration`` with its metrics over the second half."""
    scenario = load_scenario(name).with_duration(duration)
    scenario = scenario.replace(metrics_window=(duration / 2, duration))
    if not table:
        decoupler = scenario.decoupler
        tables = {k: v for k, v in decoupler.tables.items() if k != "prediction_error"}
        scenario = scenario.replace(
            decoupler=dataclasses.replace(decoupler, tables=tables)
        )
    return scenario


def main(argv=None) -> None:
    """Run every case of every scenario; print the reductions."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", default=list(SCENARIOS))
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--no-table", action="store_true")
    args = parser.parse_args(argv)
    print(f"{'scenario':24s} {'none um':>9s}", *(f"{c:>12s}" for c in list(CASES)[1:]))
    for name in args.scenarios:
        base = scenario_for(name, args.duration, not args.no_table)
        experiments, cases = [], []
        for case, changes in CASES.items():
            try:
                experiments.append(build_experiment(patched(base, changes)))
                cases.append(case)
            except MmnnError:  # the former default without its spans
                pass
        runs = run_experiments(experiments, window=True)
        outcomes = dict(zip(cases, runs, strict=True))
        rms, notes = {}, ""
        pairs = zip(outcomes.items(), experiments, strict=True)
        for (case, outcome), experiment in pairs:
            if isinstance(outcome, SimulationDiverged):
                rms[case] = None
                continue
            rms[case] = window_metrics(experiment, outcome).rms_error_m
            record = outcome.meta.get("supervisor")
            if case == "default" and record and record["actions"]:
                notes = (
                    f"  supervisor: {len(record['actions'])} actions, "
                    f"{record['backed_off_s']:.2g} s none, "
                    f"{record['model_only_s']:.2g} s model"
                )
        none = rms["none"]
        cells = []
        for case in list(CASES)[1:]:
            if case not in rms:
                cells.append(f"{'-':>12s}")
            elif rms[case] is None:
                cells.append(f"{'diverged':>12s}")
            else:
                cells.append(f"{none / rms[case]:11.4g}x")
        print(f"{base.name:24s} {none * 1e6:9.1f}", *cells, notes, flush=True)


if __name__ == "__main__":
    main()
