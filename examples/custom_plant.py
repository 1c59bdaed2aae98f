"""A plant of your own: what the simulator needs of one, and nothing more.

A plant provides its state (``q``, ``v`` of the actuated joints), a step
(the controllers' torques and the disturbance held over ``dt``) and the
task frame (the true end-point's position and velocity). This one
integrates the arm of ``paper_a`` with SciPy's adaptive Runge-Kutta
(``solve_ivp``, tight tolerances) on the nominal model's dynamics; the
scenario's controllers, sensors and disturbance run on it unchanged, and
the run is compared with the shipped plant's. It offers no privileged view
(``truth``), so the oracle and the floor refuse to run on it.

    python examples/custom_plant.py [--scenario paper_a] [--duration 2]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.integrate import solve_ivp

from mmnn.errors import ConfigurationError
from mmnn.experiments import (
    build_experiment,
    compute_metrics,
    load_scenario,
    with_decoupler,
)
from mmnn.simulation import Simulator


class ScipyPlant:
    """One environment of a rigid arm, integrated by ``solve_ivp`` (RK45).

    Args:
        model: the arm (a :class:`mmnn.MacroMiniModel`).
        rtol: relative tolerance of the integration.
    """

    n_env = 1

    def __init__(self, model, rtol: float = 1e-10):
        self.model, self.rtol = model, rtol
        self.nv, self.n_macro, self.task_dim = model.nv, model.n_macro, model.task_dim
        self.joint_names = model.joint_names
        self.reset(np.zeros(self.nv), np.zeros(self.nv))

    def reset(self, q0, v0) -> None:
        """Set the state, (nv,) [rad], [rad/s]."""
        self.q = np.array(q0, dtype=float).reshape(1, self.nv)
        self.v = np.array(v0, dtype=float).reshape(1, self.nv)

    def task_state(self):
        """The true end-point position (1, m) [m] and velocity (1, m) [m/s]."""
        x, xd = self.model.task_state(self.q[0], self.v[0])
        return x[None].copy(), xd[None].copy()

    def step(self, command, disturbance, dt: float):
        """Advance by ``dt``, torques held; the accelerations at the start."""
        tau = command[0] + disturbance[0]
        n = self.nv

        def rhs(_t, y):
            return np.concatenate(
                (y[n:], self.model.forward_dynamics(y[:n], y[n:], tau))
            )

        start = np.concatenate((self.q[0], self.v[0]))
        a = rhs(0.0, start)[n:]
        end = solve_ivp(rhs, (0.0, dt), start, rtol=self.rtol, atol=1e-12).y[:, -1]
        self.q, self.v = end[None, :n].copy(), end[None, n:].copy()
        return a[None]

    def keep(self, rows) -> None:
        """One environment: it is kept or the run is over."""


def simulate(scenario, plant=None) -> float:
    """RMS error [m] of ``scenario`` on ``plant`` (default: the shipped plant)."""
    experiment = build_experiment(scenario)
    shipped = experiment.simulator
    simulator = Simulator(
        plant or experiment.plant,
        shipped.macro_controller,
        shipped.controller,
        scenario.dt,
        disturbance=shipped.disturbances,
        sensor=shipped.sensor,
    )
    log = simulator.run(experiment.q0, experiment.v0, scenario.duration)
    start = scenario.duration / 2
    return compute_metrics(log, (start, scenario.duration)).rms_error_m


def main(argv=None) -> dict:
    """Run the scenario on both plants; print and return their RMS errors [m]."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_a")
    parser.add_argument("--duration", type=float, default=2.0, help="[s]")
    args = parser.parse_args(argv)
    scenario = load_scenario(args.scenario).with_duration(args.duration)
    model = build_experiment(scenario).model
    out = {
        "shipped plant": simulate(scenario),
        "scipy plant": simulate(scenario, ScipyPlant(model)),
    }
    for name, rms in out.items():
        print(f"{name:14s}: RMS error {rms * 1e6:.6g} um")
    try:  # a privileged reference needs what this plant does not offer
        simulate(with_decoupler(scenario, "oracle"), ScipyPlant(model))
    except ConfigurationError as err:
        print(f"the oracle on it: {err}")
    return out


if __name__ == "__main__":
    main()
