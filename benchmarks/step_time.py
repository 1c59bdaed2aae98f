"""Microseconds per simulated step: the paper scenario vs a bare RK4 + ABA loop.

Both are measured in the same process, back to back, several times; the
medians are printed, and the ratio as the median over the back-to-back
pairs (the machine's speed drifts between repetitions, less within one).
The bare loop is the plant alone: a textbook RK4 in numpy over Pinocchio's
ABA with zero torque, no controllers, no logging. The scenario step includes
everything a run does: sensors, the macro controller, the mini controller
with the adaptive RBF decoupler, the disturbance, RK4 + ABA and the per-step
log.

A third figure, the plant alone under mmnn's own integrator (its RK4 stage
arithmetic is compiled, see ``mmnn._jit``), shows how much of the step is
the plant and how much the control: full - plant = sensors, controllers,
network and log.

    python benchmarks/step_time.py [--scenario paper_a] [--steps 500] [--repeats 41]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

from mmnn.experiments import build_experiment, load_scenario, with_decoupler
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
    accel, step = model.batch_forward_dynamics_function(1), RK4Integrator().step
    q, v = experiment.q0[None].copy(), np.zeros((1, model.nv))
    tau = np.zeros((1, model.nv))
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
        "--decoupler", default=None, help="run another registered decoupler"
    )
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=41)
    args = parser.parse_args(argv)

    scenario = load_scenario(args.scenario)
    if args.decoupler:
        scenario = with_decoupler(scenario, args.decoupler)
    experiment = build_experiment(scenario)
    plant = experiment.model.pinocchio_model  # the same model the scenario integrates
    dt = scenario.dt
    # warm-up: imports, caches, first-call overheads
    bare_rk4_aba(plant, experiment.q0, 200, dt)
    mmnn_rk4_aba(experiment, 200, dt)
    scenario_steps(experiment, 200)
    timers = {
        "bare": lambda: bare_rk4_aba(plant, experiment.q0, args.steps, dt),
        "plant": lambda: mmnn_rk4_aba(experiment, args.steps, dt),
        "full": lambda: scenario_steps(experiment, args.steps),
    }
    times: dict[str, list[float]] = {name: [] for name in timers}
    order = list(timers)
    for _ in range(args.repeats):
        for name in order:  # the three back to back, in a rotating order
            times[name].append(timers[name]() / args.steps * 1e6)
        order = order[1:] + order[:1]
    ratios = [f / b for f, b in zip(times["full"], times["bare"], strict=True)]
    med = {name: statistics.median(values) for name, values in times.items()}
    print(
        f"scenario {scenario.name} (decoupler {scenario.decoupler.kind}), "
        f"nv = {experiment.model.nv}, {args.repeats} x {args.steps} steps"
    )
    labels = {
        "bare": "bare RK4 + ABA loop",
        "plant": "plant, mmnn's RK4",
        "full": "full scenario step",
    }
    for name, label in labels.items():
        values = times[name]
        print(
            f"  {label:20s}: {med[name]:7.1f} us/step (median; "
            f"min {min(values):.1f}, max {max(values):.1f})"
        )
    print(
        f"  ratio full / bare   : {statistics.median(ratios):7.2f} (median of the "
        f"{args.repeats} back-to-back pairs; range {min(ratios):.2f}-"
        f"{max(ratios):.2f}; ratio of the medians {med['full'] / med['bare']:.2f})"
    )
    print(
        f"  control share       : {med['full'] - med['plant']:7.1f} us/step "
        "(full - plant)"
    )


if __name__ == "__main__":
    main()
