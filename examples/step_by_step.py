"""Drive a simulation step by step from your own code.

The loop `mmnn run` uses is `Simulator.step()`: sensors -> controllers ->
plant, one control period. Here the caller owns the loop:

- the macro is pushed by a torque this script computes from the arm's state
  at each step (a spring-damper "hand" grabbing the macro between 1 and 2 s),
  passed to ``step(disturbance=...)`` in place of the scenario's own;
- the mini's target is moved 5 mm along x at 2.5 s through an
  :class:`~mmnn.controllers.ExternalReference` (a planner, a teleoperation
  device or a real-time process would call ``set`` the same way);
- the rest of the run goes unattended with ``advance_to``, under the
  scenario's own disturbance.

    python examples/step_by_step.py [--scenario paper_a_realistic]

Prints the end-point error in each phase and where the log's arrays are.
"""

from __future__ import annotations

import argparse

import numpy as np

from mmnn.controllers import ExternalReference
from mmnn.experiments import build_experiment, load_scenario

#: The "hand": stiffness [N m/rad] and damping [N m s/rad] on the macro joint.
HAND_STIFFNESS, HAND_DAMPING = 400.0, 20.0


def main() -> None:
    """Run the three phases and print their errors."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_a_realistic")
    args = parser.parse_args()

    experiment = build_experiment(load_scenario(args.scenario))
    simulator, plant = experiment.simulator, experiment.plant
    x0 = plant.task_state()[0][0].copy()  # the end-point of environment 0 [m]
    target = ExternalReference(x0)
    experiment.controller.reference = target  # the mini's set-point

    simulator.start(experiment.q0, experiment.v0)
    n_macro = plant.n_macro
    grab = plant.q[0, :n_macro] + 0.02  # where the hand pulls the macro to [rad]
    while simulator.t < 2.5 - 1e-9:
        torque = np.zeros(plant.nv)
        if 1.0 <= simulator.t < 2.0:  # the hand holds the macro
            q, v = plant.q[0, :n_macro], plant.v[0, :n_macro]  # environment 0
            torque[:n_macro] = HAND_STIFFNESS * (grab - q) - HAND_DAMPING * v
        simulator.step(disturbance=torque)
    target.set(x0 + np.array([0.005, 0.0]))  # 5 mm along x
    simulator.advance_to(5.0)  # the scenario's own disturbance from here

    log = simulator.log()
    error = np.linalg.norm(log.x_ref - log.x, axis=1) * 1e6  # [um]
    for label, (start, stop) in (
        ("before the hand (0.5-1 s)", (0.5, 1.0)),
        ("hand on the macro (1-2 s)", (1.0, 2.0)),
        ("after the hand (2-2.5 s)", (2.0, 2.5)),
        ("new target, settled (4-5 s)", (4.0, 5.0)),
    ):
        window = log.window(start, stop)
        print(f"{label:31s} max error {error[window].max():9.2f} um")
    print(f"{log.steps} steps, {log.duration:g} s; arrays: {', '.join(log.arrays)}")


if __name__ == "__main__":
    main()
