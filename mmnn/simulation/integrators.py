r"""Fixed-step integrators of the plant, torque held over the step (ZOH).

Each integrator advances :math:`\dot q = v,\ \dot v = a(q, v, \tau)` by one
step ``dt`` with ``tau`` constant, and returns the acceleration at the start
of the step too (the simulator logs it; it is exactly the acceleration the
controller's torque produced at that instant). Every environment of a batch
is advanced at once: states are (N, n), and ``accel(q, v, tau, out)``
evaluates the dynamics of every row into ``out``.

The stage arithmetic runs in a compiled kernel (:mod:`mmnn._jit`); the
dynamics evaluations between the stages are the caller's ``accel``
(Pinocchio's ABA in a simulation).
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..interfaces import Acceleration


class RK4Integrator:
    r"""Classical 4th-order Runge-Kutta on :math:`y = (q, v)`, :math:`y' = (v, a)`.

    .. math::

        k_i = f(y_i),\quad y_1 = y,\ y_2 = y + \tfrac{dt}{2}k_1,\
        y_3 = y + \tfrac{dt}{2}k_2,\ y_4 = y + dt\,k_3,\qquad
        y^+ = y + \tfrac{dt}{6}(k_1 + 2k_2 + 2k_3 + k_4),

    the textbook stages, each one call of :func:`batch_rk4_stage`. The
    position part of :math:`k_i` is the stage's velocity, so only the
    accelerations are evaluated (four dynamics evaluations per step).
    """

    name = "rk4"

    def step(
        self,
        accel: Acceleration,
        q: np.ndarray,
        v: np.ndarray,
        tau,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One RK4 step of every row: ``(q_next, v_next, a_start)`` (new arrays).

        ``tau`` (N, n) is held over the step, or a triple ``(start, middle,
        end)`` for a torque that moves within it (a drive's first-order lag).
        """
        if tau.__class__ is tuple:
            tau_start, tau_mid, tau_end = tau
        else:
            tau_start = tau_mid = tau_end = tau
        work = np.empty((7, *v.shape))  # sums, stage point, next state, a
        a_start = np.empty(v.shape)
        a, q_stage, v_stage = work[6], work[2], work[3]
        accel(q, v, tau_start, a_start)
        batch_rk4_stage(1, q, v, a_start, dt, work)
        accel(q_stage, v_stage, tau_mid, a)
        batch_rk4_stage(2, q, v, a, dt, work)
        accel(q_stage, v_stage, tau_mid, a)
        batch_rk4_stage(3, q, v, a, dt, work)
        accel(q_stage, v_stage, tau_end, a)
        batch_rk4_stage(4, q, v, a, dt, work)
        return work[4], work[5], a_start


@kernel
def rk4_stage(stage, q, v, a, dt, work):  # pragma: no cover - compiled
    r"""Stage ``stage`` (1-4) of the classical RK4 on :math:`(q, v)`, in place.

    ``a`` is the acceleration evaluated at the current stage point, whose
    velocity (the position derivative :math:`k_i^q`) is ``v`` at stage 1 and
    ``work[3]`` after. ``work`` (6, n) holds the weighted sums
    :math:`\sum_j b_j k_j` (rows 0-1) and the next stage point (rows 2-3);
    stage 4 writes the new ``(q, v)`` into rows 4-5.
    """
    n = q.size
    weight = 1.0 if stage == 1 or stage == 4 else 2.0
    advance = dt if stage == 3 else 0.5 * dt
    for i in range(n):
        k_q = v[i] if stage == 1 else work[3, i]
        if stage == 1:
            work[0, i] = k_q
            work[1, i] = a[i]
        else:
            work[0, i] += weight * k_q
            work[1, i] += weight * a[i]
        if stage == 4:
            work[4, i] = q[i] + dt / 6.0 * work[0, i]
            work[5, i] = v[i] + dt / 6.0 * work[1, i]
        else:
            work[2, i] = q[i] + advance * k_q
            work[3, i] = v[i] + advance * a[i]


@kernel
def batch_rk4_stage(stage, q, v, a, dt, work):  # pragma: no cover - compiled
    """:func:`rk4_stage` for each environment e: row e of (N, n) arrays.

    ``work`` is (6 or more, N, n), so that each stage point ``work[2]``,
    ``work[3]`` is one contiguous (N, n) block (Pinocchio's batched calls
    read it as (n, N) without a copy).
    """
    for e in range(q.shape[0]):
        rk4_stage(stage, q[e], v[e], a[e], dt, work[:, e, :])


class SemiImplicitEulerIntegrator:
    r"""Semi-implicit Euler: one dynamics evaluation per step.

    :math:`v^+ = v + dt\,a(q, v),\ q^+ = q + dt\,v^+`. First-order
    accurate; the cheap option for long parameter sweeps. It is not
    symplectic here (the state is (q, v) and the inertia depends on q), so
    the energy of a free arm drifts slowly (about 6e-3 relative in 20 s at
    1 kHz on the paper's arm).
    """

    name = "semi_implicit_euler"

    def step(
        self,
        accel: Acceleration,
        q: np.ndarray,
        v: np.ndarray,
        tau,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step of every row; returns ``(q_next, v_next, a_start)`` (new arrays).

        ``tau`` is held, or ``(start, middle, end)`` of which the start is used.
        """
        a = np.empty(v.shape)
        accel(q, v, tau[0] if isinstance(tau, tuple) else tau, a)
        out = np.empty((2, *v.shape))
        _euler_combine(q, v, a, dt, out)
        return out[0], out[1], a


@kernel
def _euler_combine(q, v, a, dt, out):  # pragma: no cover - compiled
    for e in range(v.shape[0]):
        for i in range(v.shape[1]):
            out[1, e, i] = v[e, i] + dt * a[e, i]
            out[0, e, i] = q[e, i] + dt * out[1, e, i]


#: Integrators by scenario name.
INTEGRATORS = {
    RK4Integrator.name: RK4Integrator,
    SemiImplicitEulerIntegrator.name: SemiImplicitEulerIntegrator,
}
