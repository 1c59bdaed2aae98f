r"""Fixed-step integrators of the plant, torque held over the step (ZOH).

Each integrator advances :math:`\dot q = v,\ \dot v = a(q, v, \tau)` by one
step ``dt`` with ``tau`` constant, and returns the acceleration at the start
of the step too (the simulator logs it; it is exactly the acceleration the
controller's torque produced at that instant).

The stage arithmetic runs in compiled kernels (:mod:`mmnn._jit`) on a
per-integrator work buffer; the dynamics evaluations between the stages are
the caller's ``accel`` (Pinocchio's ABA in a simulation).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .._jit import kernel

Acceleration = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]

# rows of the RK4 work buffer
_Q, _V, _A1, _A2, _A3, _QS, _VS = range(7)


class RK4Integrator:
    r"""Classical 4th-order Runge-Kutta (4 dynamics evaluations per step).

    With :math:`h = dt/2` and the torque held:

    .. math::

        a_1 = a(q, v),\quad a_2 = a(q + h v,\ v + h a_1),\quad
        a_3 = a(q + h v + h^2 a_1,\ v + h a_2),\\
        a_4 = a(q + dt\,v + dt\,h\,a_2,\ v + dt\,a_3),\\
        q^+ = q + dt\,v + \tfrac{dt^2}{6}(a_1 + a_2 + a_3),\quad
        v^+ = v + \tfrac{dt}{6}(a_1 + 2a_2 + 2a_3 + a_4):

    the textbook stages with the position stages substituted, which saves
    a third of the arithmetic.
    """

    name = "rk4"

    def __init__(self):
        self._work = np.zeros((7, 0))
        self._stage_q = self._work[_QS]
        self._stage_v = self._work[_VS]

    def step(
        self,
        accel: Acceleration,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One RK4 step; returns ``(q_next, v_next, a_start)`` (fresh arrays)."""
        if self._work.shape[1] != v.size:
            self._work = np.zeros((7, v.size))
            self._stage_q = self._work[_QS]
            self._stage_v = self._work[_VS]
        work, qs, vs = self._work, self._stage_q, self._stage_v
        a1 = accel(q, v, tau)
        _rk4_stage_2(work, q, v, a1, dt)
        _rk4_stage_3(work, accel(qs, vs, tau), dt)
        _rk4_stage_4(work, accel(qs, vs, tau), dt)
        q_next, v_next = _rk4_combine(work, accel(qs, vs, tau), dt)
        return q_next, v_next, a1


@kernel
def _rk4_stage_2(work, q, v, a1, dt):  # pragma: no cover - compiled
    h = 0.5 * dt
    for i in range(q.size):
        work[_Q, i] = q[i]
        work[_V, i] = v[i]
        work[_A1, i] = a1[i]
        work[_QS, i] = q[i] + h * v[i]
        work[_VS, i] = v[i] + h * a1[i]


@kernel
def _rk4_stage_3(work, a2, dt):  # pragma: no cover - compiled
    h, hh = 0.5 * dt, 0.25 * dt * dt
    for i in range(a2.size):
        work[_A2, i] = a2[i]
        work[_QS, i] = work[_QS, i] + hh * work[_A1, i]
        work[_VS, i] = work[_V, i] + h * a2[i]


@kernel
def _rk4_stage_4(work, a3, dt):  # pragma: no cover - compiled
    dth = 0.5 * dt * dt
    for i in range(a3.size):
        work[_A3, i] = a3[i]
        work[_QS, i] = (work[_Q, i] + dt * work[_V, i]) + dth * work[_A2, i]
        work[_VS, i] = work[_V, i] + dt * a3[i]


@kernel
def _rk4_combine(work, a4, dt):  # pragma: no cover - compiled
    sixth = (1.0 / 6.0) * dt
    dt2_6 = (1.0 / 6.0) * dt * dt
    out = np.empty((2, a4.size))
    for i in range(a4.size):
        a23 = work[_A2, i] + work[_A3, i]
        s1 = work[_A1, i] + a23
        out[0, i] = (work[_Q, i] + dt * work[_V, i]) + dt2_6 * s1
        out[1, i] = work[_V, i] + sixth * ((s1 + a23) + a4[i])
    return out[0], out[1]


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
        tau: np.ndarray,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step; returns ``(q_next, v_next, a_start)`` (fresh arrays)."""
        a = accel(q, v, tau)
        q_next, v_next = _euler_combine(q, v, a, dt)
        return q_next, v_next, a


@kernel
def _euler_combine(q, v, a, dt):  # pragma: no cover - compiled
    out = np.empty((2, v.size))
    for i in range(v.size):
        out[1, i] = v[i] + dt * a[i]
        out[0, i] = q[i] + dt * out[1, i]
    return out[0], out[1]


INTEGRATORS = {
    RK4Integrator.name: RK4Integrator,
    SemiImplicitEulerIntegrator.name: SemiImplicitEulerIntegrator,
}
