r"""Fixed-step integrators of the plant, torque held over the step (ZOH).

Each integrator advances :math:`\dot q = v,\ \dot v = a(q, v, \tau)` by one
step ``dt`` with ``tau`` constant, and returns the acceleration at the start
of the step too (the simulator logs it; it is exactly the acceleration the
controller's torque produced at that instant).

Step coefficients are kept as arrays of the state's size: numpy multiplies
two small arrays faster than an array by a Python float, and these loops run
millions of times.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Acceleration = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


class _Coefficients:
    """Per-(size, dt) constant arrays, rebuilt only when either changes.

    Args:
        linear: factors f giving arrays f dt.
        quadratic: factors f giving arrays f dt^2.
    """

    def __init__(self, linear: tuple[float, ...], quadratic: tuple[float, ...] = ()):
        self._linear = linear
        self._quadratic = quadratic
        self._key: tuple[int, float] | None = None
        self.arrays: tuple[np.ndarray, ...] = ()

    def get(self, size: int, dt: float) -> tuple[np.ndarray, ...]:
        if self._key != (size, dt):
            self._key = (size, dt)
            self.arrays = tuple(np.full(size, f * dt) for f in self._linear) + tuple(
                np.full(size, f * dt * dt) for f in self._quadratic
            )
        return self.arrays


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
    a third of the array operations.
    """

    name = "rk4"

    def __init__(self):
        self._coef = _Coefficients((0.5, 1.0, 1.0 / 6.0), (0.25, 0.5, 1.0 / 6.0))

    def step(
        self,
        accel: Acceleration,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One RK4 step; returns ``(q_next, v_next, a_start)``."""
        h, full, sixth, hh, dth, dt2_6 = self._coef.get(v.size, dt)
        a1 = accel(q, v, tau)
        q2 = q + h * v
        a2 = accel(q2, v + h * a1, tau)
        a3 = accel(q2 + hh * a1, v + h * a2, tau)
        q_dv = q + full * v
        a4 = accel(q_dv + dth * a2, v + full * a3, tau)
        a23 = a2 + a3
        s1 = a1 + a23
        return q_dv + dt2_6 * s1, v + sixth * (s1 + a23 + a4), a1


class SemiImplicitEulerIntegrator:
    r"""Semi-implicit Euler: one dynamics evaluation per step.

    :math:`v^+ = v + dt\,a(q, v),\ q^+ = q + dt\,v^+`. First-order
    accurate; the cheap option for long parameter sweeps. It is not
    symplectic here (the state is (q, v) and the inertia depends on q), so
    the energy of a free arm drifts slowly (about 6e-3 relative in 20 s at
    1 kHz on the paper's arm).
    """

    name = "semi_implicit_euler"

    def __init__(self):
        self._coef = _Coefficients((1.0,))

    def step(
        self,
        accel: Acceleration,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step; returns ``(q_next, v_next, a_start)``."""
        (full,) = self._coef.get(v.size, dt)
        a = accel(q, v, tau)
        v_next = v + full * a
        return q + full * v_next, v_next, a


INTEGRATORS = {
    RK4Integrator.name: RK4Integrator,
    SemiImplicitEulerIntegrator.name: SemiImplicitEulerIntegrator,
}
