"""Microseconds per step: the MuJoCo plant vs the Pinocchio plant.

Two figures per engine, measured back to back in one process, several
times in a rotating order: the plant alone (``plant.step`` under a constant
command, RK4 at the scenario's dt) and the full scenario step (sensors,
controllers, decoupler, log). The medians are printed, and the ratio
MuJoCo / Pinocchio as the median over the back-to-back pairs.

    python benchmarks/plant_engines.py [--scenario paper_a] [--steps 500] [--repeats 21]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from mmnn.experiments import build_experiment, load_scenario

sys.path.insert(0, str(Path(__file__).resolve().parent))
from step_time import scenario_steps  # the one closed-loop timing

ENGINES = ("pinocchio", "mujoco")


def plant_steps(experiment, steps: int) -> float:
    """Seconds for ``steps`` steps of the plant alone, a constant command."""
    plant, dt = experiment.plant, experiment.scenario.dt
    plant.reset(experiment.q0, experiment.v0)
    command = np.full((1, plant.nv), 0.1)
    zero = np.zeros((1, plant.nv))
    start = time.perf_counter()
    for _ in range(steps):
        plant.step(command, zero, dt)
    plant.task_state()
    return time.perf_counter() - start


def main(argv=None) -> None:
    """Run the benchmark and print the medians and ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_a")
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=21)
    args = parser.parse_args(argv)
    scenario = load_scenario(args.scenario)
    experiments = {
        e: build_experiment(
            scenario.replace(plant=dataclasses.replace(scenario.plant, engine=e))
        )
        for e in ENGINES
    }
    timers = {}
    for engine, experiment in experiments.items():
        timers[f"plant {engine}"] = lambda x=experiment: plant_steps(x, args.steps)
        timers[f"full {engine}"] = lambda x=experiment: scenario_steps(x, args.steps)
    for timer in timers.values():  # warm-up: imports, compiled kernels, caches
        timer()
    times: dict[str, list[float]] = {name: [] for name in timers}
    order = list(timers)
    for _ in range(args.repeats):
        for name in order:
            times[name].append(timers[name]() / args.steps * 1e6)
        order = order[1:] + order[:1]
    print(
        f"scenario {scenario.name}, nv = {experiments['pinocchio'].model.nv}, "
        f"{args.repeats} x {args.steps} steps"
    )
    for name, values in times.items():
        print(
            f"  {name:16s}: {statistics.median(values):8.1f} us/step (median; "
            f"min {min(values):.1f}, max {max(values):.1f})"
        )
    for what in ("plant", "full"):
        ratios = [
            m / p
            for m, p in zip(
                times[f"{what} mujoco"], times[f"{what} pinocchio"], strict=True
            )
        ]
        print(
            f"  {what} mujoco / pinocchio: {statistics.median(ratios):5.2f} (median "
            f"of the back-to-back pairs; range {min(ratios):.2f}-{max(ratios):.2f})"
        )


if __name__ == "__main__":
    main()
