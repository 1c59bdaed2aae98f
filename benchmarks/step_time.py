"""Microseconds per simulated step: the paper scenario vs a bare RK4 + ABA loop.

Both are measured in the same process, interleaved, several times; the
medians and their ratio are printed. The bare loop is the plant alone: a
textbook RK4 in numpy over Pinocchio's ABA with zero torque, no controllers,
no logging. The scenario step includes everything a run does: sensors, the
macro controller, the mini controller with the adaptive RBF decoupler, the
disturbance, RK4 + ABA and the per-step log.

A third figure, the plant alone under mmnn's own integrator (its RK4 stage
arithmetic is compiled, see ``mmnn._jit``), shows how much of the step is
the plant and how much the control: full - plant = sensors, controllers,
network and log.

    python benchmarks/step_time.py [--scenario paper_a] [--steps 2000] [--repeats 7]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np
import pinocchio as pin

from mmnn.experiments import build_experiment, load_scenario
from mmnn.simulation import RK4Integrator


def bare_rk4_aba(model: pin.Model, q0: np.ndarray, steps: int, dt: float) -> float:
    """Seconds for ``steps`` textbook RK4 steps of ABA with zero torque."""
    data = model.createData()
    q, v, tau = q0.copy(), np.zeros(model.nv), np.zeros(model.nv)
    start = time.perf_counter()
    for _ in range(steps):
        a1 = pin.aba(model, data, q, v, tau)
        v2 = v + 0.5 * dt * a1
        a2 = pin.aba(model, data, q + 0.5 * dt * v, v2, tau)
        v3 = v + 0.5 * dt * a2
        a3 = pin.aba(model, data, q + 0.5 * dt * v2, v3, tau)
        v4 = v + dt * a3
        a4 = pin.aba(model, data, q + dt * v3, v4, tau)
        q = q + dt / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v = v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return time.perf_counter() - start


def mmnn_rk4_aba(experiment, steps: int, dt: float) -> float:
    """Seconds for ``steps`` steps of mmnn's RK4 over ABA, zero torque."""
    model = experiment.model
    accel, step = model.forward_dynamics_function(), RK4Integrator().step
    q, v, tau = experiment.q0.copy(), np.zeros(model.nv), np.zeros(model.nv)
    start = time.perf_counter()
    for _ in range(steps):
        q, v, _a = step(accel, q, v, tau, dt)
    return time.perf_counter() - start


def scenario_steps(experiment, steps: int) -> float:
    """Seconds for ``steps`` closed-loop steps of the scenario."""
    sim = experiment.simulator
    start = time.perf_counter()
    sim.run(experiment.q0, experiment.v0, steps * sim.dt)
    return time.perf_counter() - start


def main(argv=None) -> None:
    """Run the benchmark and print the medians."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_a")
    parser.add_argument(
        "--decoupler", default=None, help="override (none, rbf, oracle)"
    )
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)

    scenario = load_scenario(args.scenario)
    if args.decoupler:
        scenario = dataclasses.replace(
            scenario,
            decoupler=dataclasses.replace(scenario.decoupler, type=args.decoupler),
        )
    experiment = build_experiment(scenario)
    plant = experiment.model.pinocchio_model  # the same model the scenario integrates
    dt = scenario.dt
    # warm-up: imports, caches, first-call overheads
    bare_rk4_aba(plant, experiment.q0, 200, dt)
    mmnn_rk4_aba(experiment, 200, dt)
    scenario_steps(experiment, 200)
    bare, own, full = [], [], []
    for _ in range(args.repeats):
        bare.append(bare_rk4_aba(plant, experiment.q0, args.steps, dt) / args.steps)
        own.append(mmnn_rk4_aba(experiment, args.steps, dt) / args.steps)
        full.append(scenario_steps(experiment, args.steps) / args.steps)
    b_med, f_med = statistics.median(bare) * 1e6, statistics.median(full) * 1e6
    o_med = statistics.median(own) * 1e6
    print(
        f"scenario {scenario.name} (decoupler {scenario.decoupler.type}), "
        f"nv = {experiment.model.nv}, {args.repeats} x {args.steps} steps"
    )
    print(
        f"  bare RK4 + ABA loop : {b_med:7.1f} us/step (median; "
        f"min {min(bare) * 1e6:.1f}, max {max(bare) * 1e6:.1f})"
    )
    print(
        f"  plant, mmnn's RK4   : {o_med:7.1f} us/step (median; "
        f"min {min(own) * 1e6:.1f}, max {max(own) * 1e6:.1f})"
    )
    print(
        f"  full scenario step  : {f_med:7.1f} us/step (median; "
        f"min {min(full) * 1e6:.1f}, max {max(full) * 1e6:.1f})"
    )
    print(f"  ratio full / bare   : {f_med / b_med:7.2f}")
    print(f"  control share       : {f_med - o_med:7.1f} us/step (full - plant)")


if __name__ == "__main__":
    main()
