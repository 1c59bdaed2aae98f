r"""Diagnose the macro before a run: does its own controller hold it?

A macro controller whose gains are too high for its control period makes
the arm blow up within a few steps, whatever the mini does; the run then
only reports a divergence at some time. :func:`check_macro_loop` finds it
before the run, from the settings alone, and names the joint.

The check is the discrete-time stability of the macro's sampled loop with
no torque from the mini, linearised at the initial posture :math:`q_0`:

.. math::

    \ddot\theta_1 = B\,\tau_1,\quad B = (M^{-1})_{11},\quad
    \tau_1 = -K\,\delta\theta_1 - D\,\dot\theta_1

with :math:`M` the whole arm's mass matrix (the mini's joints free, so
:math:`B^{-1}` is each macro joint's effective inertia with the mini
hanging), :math:`K, D` the controller's own linear feedback
(:meth:`~mmnn.controllers.MacroPDGravityController.feedback_gains`) and the
torque held over each step of :math:`\Delta t`. Over a step the
acceleration is constant, so the integrator's update is exact:
:math:`\theta^+ = \theta + \Delta t\,\dot\theta + c\,\Delta t^2 a`,
:math:`\dot\theta^+ = \dot\theta + \Delta t\,a`, with :math:`c = 1/2` for
RK4 and :math:`c = 1` for the semi-implicit Euler step. The loop is the
linear map

.. math::

    A = \begin{pmatrix} I - c\Delta t^2 BK & \Delta t I - c\Delta t^2 BD \\
        -\Delta t\,BK & I - \Delta t\,BD \end{pmatrix}

and a run is refused when its spectral radius :math:`\rho` exceeds 1 by so
much that the mode grows :data:`GROWTH_LIMIT` times within the run
(:math:`\rho^{N} \ge` that, N steps): a 1 µrad offset becomes a radian.
The joint named is the one a run sees blow up first
(:func:`first_to_blow_up`: the loop driven from rest by the arm's
acceleration at the start until a joint is a radian away). Gravity
is left out on both sides (the controller compensates the macro's own; its
gradient is orders of magnitude below the PD's at the sampling scale), as
are the plant's effects (friction, flexibility) and the macro's sensors
(the macro's controller reads its own joints every step). The check reads
the settings only: it changes nothing in a run that passes it.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import MacroLoopUnstable

#: How much the macro's fastest mode may grow within a run before the run
#: is refused (see the module's doc).
GROWTH_LIMIT = 1e6

#: The position coefficient c of each integrator's step (see the module).
_POSITION_COEFFICIENT = {"rk4": 0.5, "semi_implicit_euler": 1.0}


def sampled_loop(
    stiffness: np.ndarray,
    damping: np.ndarray,
    mobility: np.ndarray,
    dt: float,
    integrator: str = "rk4",
) -> np.ndarray:
    """The macro's sampled loop as a linear map of (positions, velocities).

    Args:
        stiffness: the controller's K, (n, n) [N m/rad].
        damping: its D, (n, n) [N m s/rad].
        mobility: B, the macro block of the inverse mass matrix, (n, n)
            [1/(kg m^2)].
        dt: the control step [s].
        integrator: ``"rk4"`` or ``"semi_implicit_euler"``.

    Returns:
        A, (2n, 2n): the state one step later from the state now.
    """
    c = _POSITION_COEFFICIENT[integrator]
    n = stiffness.shape[0]
    eye = np.eye(n)
    bk, bd = mobility @ stiffness, mobility @ damping
    return np.block(
        [
            [eye - c * dt**2 * bk, dt * eye - c * dt**2 * bd],
            [-dt * bk, eye - dt * bd],
        ]
    )


def grows_too_much(rho: float, steps: int) -> bool:
    """Whether ``rho`` per step grows :data:`GROWTH_LIMIT` times in ``steps``."""
    return rho > 1.0 and steps * math.log(rho) >= math.log(GROWTH_LIMIT)


def check_macro_loop(
    controller,
    model,
    q0: np.ndarray,
    v0: np.ndarray,
    dt: float,
    duration: float,
    integrator: str = "rk4",
) -> float:
    """Refuse a macro controller that cannot hold the macro (see the module).

    Args:
        controller: the macro's controller (its ``feedback_gains``, and its
            torque at the start, read only when the loop is unstable).
        model: the whole arm (its mass matrix, forward dynamics, joint
            names).
        q0: the initial joint positions, macro first [rad].
        v0: the initial joint velocities [rad/s].
        dt: the control step [s].
        duration: the run's length [s].
        integrator: the plant's integrator's name.

    Returns:
        The loop's spectral radius (1 or less: stable).

    Raises:
        MacroLoopUnstable: the loop's fastest mode grows
            :data:`GROWTH_LIMIT` times within the run; it names the joint
            that blows up first (:func:`first_to_blow_up`), and that joint's
            gains and effective inertia.
    """
    n = model.n_macro
    stiffness, damping = controller.feedback_gains(np.asarray(q0)[:n])
    mass = model.mass_matrix(q0)
    mobility = np.linalg.inv(mass)[:n, :n]
    loop = sampled_loop(stiffness, damping, mobility, dt, integrator)
    rho = float(np.abs(np.linalg.eigvals(loop)).max())
    steps = max(1, round(duration / dt))
    if not grows_too_much(rho, steps):
        return rho
    tau = np.zeros(model.nv)  # the mini's torque zero
    tau[:n] = controller.compute_torque(0.0, q0[None, :n], v0[None, :n])[0]
    start = model.forward_dynamics(q0, v0, tau)[:n]
    j = first_to_blow_up(loop, start, dt, steps, integrator)
    raise MacroLoopUnstable(
        model.macro_joints[j],
        rho,
        dt,
        stiffness[j, j],
        damping[j, j],
        1.0 / mobility[j, j],
    )


#: The excursion from q0 at which :func:`first_to_blow_up` stops [rad].
BLOW_UP_RAD = 1.0


def first_to_blow_up(
    loop: np.ndarray, start: np.ndarray, dt: float, steps: int, integrator: str
) -> int:
    """The joint whose velocity leads when the linear loop leaves q0 by a radian.

    The sampled loop ``loop`` driven, from rest at q0, by the acceleration
    the arm has at the start (``start``: the controller's torque at q0, the
    mini's zero, gravity on), step by step until a joint is
    :data:`BLOW_UP_RAD` away (or the run ends); the fastest joint then is
    the one a run sees blow up first: the growing modes as the start
    excites them, not the fastest mode alone (a mode shared by joints names
    the one it moves most in the run).

    Args:
        loop: the sampled loop, (2n, 2n) (:func:`sampled_loop`).
        start: the macro joints' acceleration at the start, (n,) [rad/s^2].
        dt: the control step [s].
        steps: the run's steps.
        integrator: the plant's integrator's name.

    Returns:
        The joint's index among the macro joints.
    """
    n = start.shape[0]
    c = _POSITION_COEFFICIENT[integrator]
    forcing = np.concatenate([c * dt**2 * start, dt * start])
    state = np.zeros(2 * n)
    if not np.any(forcing):  # nothing pushes: the fastest mode alone
        values, vectors = np.linalg.eig(loop)
        return int(np.argmax(np.abs(vectors[:n, np.argmax(np.abs(values))])))
    for _ in range(steps):
        state = loop @ state + forcing
        if np.abs(state[:n]).max() > BLOW_UP_RAD:
            break
    return int(np.argmax(np.abs(state[n:])))
