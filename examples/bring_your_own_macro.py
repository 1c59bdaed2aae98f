"""Attach the spatial mini to a macro of your choice, entirely from Python.

Composes the arm with :func:`mmnn.assemble`, builds the macro's closed
controller, the mini's controller (a :class:`mmnn.Controller`: the processing
of its readings, the task-space law and the adaptive RBF decoupler), ideal
sensor hardware and a disturbance by hand (no scenario file), runs 10 s with
and without the network, and prints the RMS error of each.

    python examples/bring_your_own_macro.py [--macro ur5] [--attach tool0]
"""

from __future__ import annotations

import argparse

import numpy as np

import mmnn
from mmnn.controllers import (
    ConstantReference,
    MacroPDGravityController,
    MiniTaskSpaceLaw,
    ReadingProcessing,
)
from mmnn.decouplers import build_decoupler
from mmnn.disturbances import SinusoidalDisturbance
from mmnn.experiments import compute_metrics
from mmnn.sensors import EndPointSensor, JointPath, SensorSuite
from mmnn.simulation import ArmPlant, Simulator

DT = 1e-3  # control period [s]
KP, KD, LAM = 400.0, 40.0, 20.0  # the mini's task-space gains


def ideal_sensors(arm) -> SensorSuite:
    """The ideal hardware: the true joints and end-point, every step, on time."""
    return SensorSuite(
        arm.n_macro,
        DT,
        EndPointSensor(arm.task_dim, dt=DT, exact_velocity=True),
        JointPath(arm.n_macro, DT),
        JointPath(arm.n_mini, DT),
    )


def main() -> None:
    """Compose, control, shake, compare."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--macro", default="ur5", help="URDF path or robot name")
    parser.add_argument("--attach", default="tool0", help="macro link for the mini")
    args = parser.parse_args()

    arm = mmnn.assemble(args.macro, "mini_spatial_3dof.urdf", args.attach)
    print(arm)
    n = arm.n_macro
    q0 = np.zeros(arm.nq)
    q0[:n] = np.clip(0.3 * np.ones(n), arm.lower_limits[:n], arm.upper_limits[:n])
    q0[n:] = (0.0, 0.6, -1.2)  # a bent, well-conditioned mini posture
    x_ref = arm.task_position(q0)

    own = arm.macro_knowledge()  # the macro's own links only
    inertia = np.diag(own.mass_matrix(q0[:n]))
    omega = 2 * np.pi * 8.0  # a stiff joint loop: ~8 Hz, damping ratio 0.7
    kp, kd = inertia * omega**2, 2 * 0.7 * inertia * omega

    joints = arm.macro_joints[1:3]  # named as in a scenario file
    shake = SinusoidalDisturbance(arm, joints, amplitude=20.0, frequency=1.0)
    for label, kind in (("no decoupler", "none"), ("adaptive RBF", "rbf")):
        # any registered decoupler, in one call: "none", "rbf", "prediction_error"...
        decoupler = build_decoupler(
            kind,
            arm,
            dt=DT,
            kp=KP,
            kd=KD,
            lam=LAM,
            q0=q0,
            spans={"q[macro]": 0.1, "v[macro]": 0.5},
        )
        # the mini's controller knows only the mini, and reads the ideal sensors
        mini = mmnn.Controller(
            ReadingProcessing(n, arm.n_mini, arm.task_dim, DT),
            MiniTaskSpaceLaw(
                arm.mini_knowledge(), KP, KD, LAM, ConstantReference(x_ref)
            ),
            decoupler,
        )
        sim = Simulator(
            ArmPlant(arm),
            MacroPDGravityController(own, kp, kd, ConstantReference(q0[:n])),
            mini,
            dt=DT,
            disturbance=shake,
            sensor=ideal_sensors(arm),
        )
        log = sim.run(q0, np.zeros(arm.nv), 10.0)
        metrics = compute_metrics(log, (5.0, 10.0))
        print(f"  {label:13s}: RMS error {metrics.rms_error_m * 1e3:.5f} mm")


if __name__ == "__main__":
    main()
