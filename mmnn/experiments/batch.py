"""Many runs of one arm on the one simulator: which share a batch, and running them.

Runs built from scenarios (:class:`~mmnn.experiments.Experiment`) that share
their true arm, control period, length and the structure of their plant,
sensors and macro controller are stepped together by one
:class:`~mmnn.simulation.Simulator` (its environments): each piece is
stacked (:mod:`mmnn.stacking`), and the mini's sides of the runs are grouped
by structure (one controller per decoupler type, the references apart). The
grouping is decided here, by :func:`batch_key`, and nowhere else. Any run
can join a batch; a run alone is a batch of one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import SimulationDiverged
from ..simulation import SimulationLog, Simulator
from ..stacking import stack_key, stack_pieces
from .build import Experiment


def batch_key(experiment: Experiment) -> tuple:
    """What runs stepped together must share.

    The control period, the number of steps, the metrics window, the
    actuation delay, and the structure of the plant (its arm's digest, its
    effects), of the sensor hardware and of the macro controller.
    """
    sim, scenario = experiment.simulator, experiment.scenario
    return (
        sim.dt,
        sim.actuation_delay,
        sim.steps_for(scenario.duration),
        tuple(scenario.metrics_window),
        stack_key(sim.plant),
        stack_key(sim.sensor),
        stack_key(sim.macro_controller),
    )


def batch_groups(experiments: Sequence[Experiment]) -> list[list[int]]:
    """Indices of the runs that can share a batch: equal :func:`batch_key`."""
    groups: dict[tuple, list[int]] = {}
    for i, experiment in enumerate(experiments):
        groups.setdefault(batch_key(experiment), []).append(i)
    return list(groups.values())


def stacked_simulator(experiments: Sequence[Experiment]) -> tuple[Simulator, list[int]]:
    """One simulator stepping every run of one :func:`batch_groups` group.

    Returns:
        ``(simulator, order)``: environment e of the simulator is run
        ``order[e]`` (the runs are ordered so that the mini's sides of one
        structure are contiguous).
    """
    sims = [e.simulator for e in experiments]
    keys = [stack_key(s.controller) for s in sims]
    # within one mini side, decouplers of one kind next to each other
    kinds = [stack_key(getattr(s.controller, "decoupler", None)) for s in sims]
    first: dict = {}
    for i, key in enumerate(zip(keys, kinds, strict=True)):
        first.setdefault(key[0], i)
        first.setdefault(key, i)
    order = sorted(
        range(len(sims)), key=lambda i: (first[keys[i]], first[(keys[i], kinds[i])], i)
    )
    sims = [sims[i] for i in order]
    sides, i = [], 0
    while i < len(sims):
        j = i
        while j < len(sims) and keys[order[j]] == keys[order[i]]:
            j += 1
        sides.append(stack_pieces([s.controller for s in sims[i:j]]))
        i = j
    simulator = Simulator(
        stack_pieces([s.plant for s in sims]),
        stack_pieces([s.macro_controller for s in sims]),
        sides,
        sims[0].dt,
        disturbance=[d for s in sims for d in s.disturbances],
        sensor=stack_pieces([s.sensor for s in sims]),
        error_bound=np.concatenate([s.error_bound for s in sims]),
        actuation_delay=sims[0].actuation_delay,
    )
    return simulator, order


def run_experiments(
    experiments: Sequence[Experiment], window: bool = False, progress=None
) -> list[SimulationLog | SimulationDiverged]:
    """Run every experiment, those that can together; their outcomes in order.

    Args:
        experiments: built runs (any mix of scenarios).
        window: keep only the steps of each run's metrics window in its log
            (a study's rows need no more).
        progress: called as ``progress(step, n_steps)`` about every 1 % of
            each batch.

    Returns:
        Per run, its log (complete, or its window) or the
        :class:`~mmnn.errors.SimulationDiverged` that stopped it (with the
        log up to there).
    """
    experiments = list(experiments)
    out: list = [None] * len(experiments)
    for members in batch_groups(experiments):
        group = [experiments[i] for i in members]
        simulator, order = stacked_simulator(group)
        runs = [group[i] for i in order]
        scenario = runs[0].scenario
        meta = [
            {
                "scenario": e.scenario.name,
                "decoupler": e.scenario.decoupler.kind,
                "seed": e.scenario.seed,
            }
            for e in runs
        ]
        n_steps = simulator.steps_for(scenario.duration)
        simulator.start(
            np.stack([e.q0 for e in runs]),
            np.stack([e.v0 for e in runs]),
            scenario.duration,
            meta,
            window=tuple(scenario.metrics_window) if window else None,
        )
        try:
            simulator.advance_to(n_steps * simulator.dt, progress)
        except SimulationDiverged:  # a run alone: its outcome is kept all the same
            pass
        for position, outcome in enumerate(simulator.outcomes()):
            out[members[order[position]]] = outcome
    return out
