r"""The task-space coupling residual, on any Pinocchio model of the arm.

One implementation for both the full model (what the plant is: the oracle,
the analysis, the tests) and the mini's own model (the mini on a massless
mount: what a model-based feedforward may use). On the mini rows of eq. (1)
only bodies carried by the mini contribute to :math:`M_{21}` and
:math:`\Delta C`, so the mini's own model gives the same coupling as the
full one for a rigid arm whose mini model is right.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin


class CouplingResidual(NamedTuple):
    r"""Task-space coupling the mini's model does not contain [m/s^2].

    Attributes:
        dynamic: the missing terms of eq. (5) in the mini rows,
            :math:`M_{21}\ddot\theta_1 + \Delta C`, mapped to task space by
            :math:`J M_{22}^{-1}` (the right-hand side of eq. 20).
        kinematic: the end-point acceleration due to the macro's own motion,
            :math:`-J_1\ddot\theta_1 - (\dot J\dot\theta - \dot J\dot\theta|_
            {\dot\theta_1=0})`, which eq. (24) leaves implicit.
        total: ``dynamic + kinematic``; with the mini controller (eq. 17)
            the end-point obeys :math:`\ddot x = a_{des} + NN - total`.
    """

    dynamic: np.ndarray
    kinematic: np.ndarray
    total: np.ndarray


def coupling_residual(
    model: pin.Model,
    data: pin.Data,
    n_macro: int,
    task_dim: int,
    frame: int,
    q: np.ndarray,
    v: np.ndarray,
    a_macro: np.ndarray,
) -> CouplingResidual:
    r"""The coupling residual :math:`r` at (q, v) and the macro acceleration.

    .. math::

        r = J_2 M_{22}^{-1}\left(M_{21}\ddot\theta_1 + \Delta C\right)
            - J_1\ddot\theta_1
            - \left(\dot J\dot\theta - \dot J\dot\theta|_{\dot\theta_1=0}\right)

    Args:
        model: the arm's Pinocchio model (full, or the mini's own).
        data: its data (scratch).
        n_macro: number of macro joints (the first velocity indices).
        task_dim: task dimension m.
        frame: the task frame's id.
        q: joint positions, (nv,) [rad].
        v: joint velocities, (nv,) [rad/s].
        a_macro: macro joint accelerations, (n_macro,) [rad/s^2].
    """
    nm, m = n_macro, task_dim
    world = pin.LOCAL_WORLD_ALIGNED
    zeros = np.zeros(model.nv)
    v_still = v.copy()
    v_still[:nm] = 0.0
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    delta_c = (
        pin.nonLinearEffects(model, data, q, v)[nm:]
        - pin.nonLinearEffects(model, data, q, v_still)[nm:]
    )
    pin.forwardKinematics(model, data, q, v_still, zeros)
    jdv_still = pin.getFrameClassicalAcceleration(model, data, frame, world).linear[:m]
    pin.forwardKinematics(model, data, q, v, zeros)
    jdv = pin.getFrameClassicalAcceleration(model, data, frame, world).linear[:m]
    jac = pin.computeFrameJacobian(model, data, q, frame, world)[:m]
    j_macro, j_mini = jac[:, :nm], jac[:, nm:]
    joint_terms = mass[nm:, :nm] @ a_macro + delta_c
    dynamic = j_mini @ np.linalg.solve(mass[nm:, nm:], joint_terms)
    kinematic = -(j_macro @ a_macro) - (jdv - jdv_still)
    return CouplingResidual(dynamic, kinematic, dynamic + kinematic)
