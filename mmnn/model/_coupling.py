r"""The task-space coupling residual, on any Pinocchio model of the arm.

One implementation for both the full model (what the plant is: the oracle,
the analysis, the tests) and the mini's own model (the mini on a massless
mount: what a model-based feedforward may use). On the mini rows of eq. (1)
only bodies carried by the mini contribute to :math:`M_{21}` and
:math:`\Delta C`, so the mini's own model gives the same coupling as the
full one for a rigid arm whose mini model is right.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .._jit import kernel
from . import _native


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
    v_still = v.copy()
    v_still[:n_macro] = 0.0
    terms = _pinocchio_terms(model, data, frame, q, v, v_still, np.zeros(model.nv))
    dynamic, kinematic = np.empty(task_dim), np.empty(task_dim)
    residual_terms(*terms, a_macro, n_macro, dynamic, kinematic)
    return CouplingResidual(dynamic, kinematic, dynamic + kinematic)


#: No flange asked of the compiled helper: (parent joint -1, unused arrays).
_NO_FLANGE = (-1, np.empty(9), np.empty(3))


def _shapes(nv: int) -> tuple:
    """Shapes of one state's terms, in :func:`residual_terms`' order."""
    return ((nv, nv), (nv,), (nv,), (6, nv), (3,), (3,))


def _pinocchio_terms(model, data, frame, q, v, v_still, zeros) -> tuple:
    """Pinocchio's part of :math:`r` at one state, in :func:`residual_terms`' order.

    ``(M, nle, nle_still, J, Jdot v, Jdot v_still)``; M and nle are views of
    ``data``, valid until its next use.
    """
    world = pin.LOCAL_WORLD_ALIGNED
    nle_still = pin.nonLinearEffects(model, data, q, v_still).copy()
    pin.forwardKinematics(model, data, q, v_still, zeros)
    jdv_still = pin.getFrameClassicalAcceleration(model, data, frame, world).linear
    # one pass at (q, v): M (upper triangle), nle, the joint Jacobians, and the
    # bias accelerations (RNEA at zero acceleration) that give J-dot v
    pin.computeAllTerms(model, data, q, v)
    jdv = pin.getFrameClassicalAcceleration(model, data, frame, world).linear
    jac = pin.getFrameJacobian(model, data, frame, world)
    return data.M, data.nle, nle_still, jac, jdv, jdv_still


class CouplingWorkspace:
    """Arrays :func:`coupling_rows` works in for ``rows`` states, allocated once.

    Args:
        rows: number of states.
        nv: the model's velocity size.
        task_dim: task dimension m.
    """

    def __init__(self, rows: int, nv: int, task_dim: int):
        self.rows = int(rows)
        self.zeros = np.zeros(nv)
        self.v_still = np.empty((rows, nv))
        self.terms = tuple(np.empty((rows, *shape)) for shape in _shapes(nv))
        self.dynamic = np.empty((rows, task_dim))
        self.kinematic = np.empty((rows, task_dim))


def coupling_rows(
    model: pin.Model,
    data: pin.Data,
    n_macro: int,
    task_dim: int,
    frame: int,
    q: np.ndarray,
    v: np.ndarray,
    a_macro: np.ndarray,
    flange_joint: int | None = None,
    work: CouplingWorkspace | None = None,
    out: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:
    r""":func:`coupling_residual`'s total at many states, and a flange position.

    The same Pinocchio calls per row as :func:`coupling_residual` (all rows
    in one call of the compiled helper, :mod:`mmnn.model._native`, when it
    is available), the arithmetic of all rows in one compiled call
    (:func:`batch_residual_terms`, the same kernel per row): the same
    numbers, fewer Python calls.

    Args:
        model: the arm's Pinocchio model (full, or the mini's own).
        data: its data (scratch).
        n_macro: number of macro joints (the first velocity indices).
        task_dim: task dimension m.
        frame: the task frame's id.
        q: joint positions, (T, nv) [rad].
        v: joint velocities, (T, nv) [rad/s].
        a_macro: macro joint accelerations, (T, n_macro) [rad/s^2].
        flange_joint: with a joint id, also the world position of that
            joint's origin on its parent (the flange) per row [m].
        work: arrays to work in (T rows); new ones by default.
        out: where the total goes, (T, m); a new array by default.

    Returns:
        ``(total, flange)``: (T, m) [m/s^2] and (T, 3) [m] or None.
    """
    rows, nv = q.shape
    if work is None:
        work = CouplingWorkspace(rows, nv, task_dim)
    flange = None
    if flange_joint is not None:
        offset = np.array(model.jointPlacements[flange_joint].translation)
        rotation, origin = np.empty((rows, 3, 3)), np.empty((rows, 3))
        fill_terms(
            model, data, n_macro, frame, q, v, work, (flange_joint, rotation, origin)
        )
        flange = np.empty((rows, 3))
        batch_carried_point(rotation, origin, offset, flange)
    else:
        fill_terms(model, data, n_macro, frame, q, v, work)
    dynamic, kinematic = work.dynamic, work.kinematic
    batch_residual_terms(*work.terms, a_macro, n_macro, dynamic, kinematic)
    return np.add(dynamic, kinematic, out=out), flange


def fill_terms(model, data, n_macro, frame, q, v, work, flange=None) -> None:
    """Pinocchio's part of :math:`r` at every row of (q, v), into ``work.terms``.

    The same calls per row as :func:`coupling_residual` (all rows in one
    call of the compiled helper, :mod:`mmnn.model._native`, when it is
    available). With ``flange = (joint, rotation (T, 3, 3), origin (T, 3))``
    also that joint's parent's world placement per row.
    """
    rows = q.shape[0]
    v_still = work.v_still
    v_still[:] = v
    v_still[:, :n_macro] = 0.0
    if flange is not None:
        parent = model.parents[flange[0]]
        rotation, origin = flange[1], flange[2]
        placements = data.oMi
    flange_joint = None if flange is None else flange[0]
    terms = work.terms
    native = _native.ROWS
    if native is not None and rows:  # the same calls, rows in one compiled call
        carrier = _NO_FLANGE if flange_joint is None else (parent, rotation, origin)
        native.coupling_terms(
            model,
            data,
            frame,
            carrier[0],
            np.ascontiguousarray(q, dtype=float),
            np.ascontiguousarray(v, dtype=float),
            v_still,
            *terms,
            *carrier[1:],
        )
    else:
        mass, nle, nle_still, jac, jdv, jdv_still = terms
        for r in range(rows):
            mass[r], nle[r], nle_still[r], jac[r], jdv[r], jdv_still[r] = (
                _pinocchio_terms(model, data, frame, q[r], v[r], v_still[r], work.zeros)
            )
            if flange_joint is not None:
                carrier = placements[parent]  # placed by computeAllTerms
                rotation[r], origin[r] = carrier.rotation, carrier.translation


@kernel
def batch_carried_point(rotation, origin, offset, out):  # pragma: no cover - compiled
    """``origin + rotation @ offset`` per row: a point fixed on a moving body.

    The arithmetic, in its order, of Pinocchio's ``(oMi * placement).translation``
    (the rotation's product first, then the origin), so the same numbers.

    Args:
        rotation: (T, 3, 3) the body's world rotations.
        origin: (T, 3) its world origins [m].
        offset: (3,) the point in the body's frame [m].
        out: (T, 3) the point in the world [m].
    """
    for r in range(rotation.shape[0]):
        for i in range(3):
            total = rotation[r, i, 0] * offset[0]
            total += rotation[r, i, 1] * offset[1]
            total += rotation[r, i, 2] * offset[2]
            out[r, i] = total + origin[r, i]


@kernel
def batch_residual_terms(
    mass, nle, nle_still, jac, jdv, jdv_still, a_macro, n_macro, dynamic, kinematic
):  # pragma: no cover - compiled
    """:func:`residual_terms` for each row (state) of the stacked arguments."""
    for r in range(nle.shape[0]):
        residual_terms(
            mass[r],
            nle[r],
            nle_still[r],
            jac[r],
            jdv[r],
            jdv_still[r],
            a_macro[r],
            n_macro,
            dynamic[r],
            kinematic[r],
        )


@kernel
def residual_terms(
    mass, nle, nle_still, jac, jdv, jdv_still, a_macro, n_macro, dynamic, kinematic
):  # pragma: no cover - compiled
    r"""The two parts of :math:`r` from Pinocchio's terms, in place.

    ``dynamic`` :math:`= J_2 M_{22}^{-1}(M_{21}\ddot\theta_1 + \Delta C)`,
    the solve by Cholesky factors of :math:`M_{22}` (symmetric positive
    definite); ``kinematic`` :math:`= -J_1\ddot\theta_1 - (\dot J\dot\theta
    - \dot J\dot\theta|_{\dot\theta_1=0})`.

    Args:
        mass: (nv, nv) mass matrix, its upper triangle read (CRBA's).
        nle: (nv,) nonlinear effects at (q, v) [N m].
        nle_still: (nv,) the same with the macro's velocity zeroed [N m].
        jac: (6, nv) world-aligned frame Jacobian; its first m rows are read.
        jdv: (3,) classical frame acceleration at zero joint acceleration.
        jdv_still: (3,) the same with the macro's velocity zeroed.
        a_macro: (n_macro,) macro accelerations [rad/s^2].
        n_macro: number of macro joints.
        dynamic: (m,) output [m/s^2].
        kinematic: (m,) output [m/s^2].
    """
    nv, nm, m = nle.size, n_macro, dynamic.size
    n = nv - nm
    rhs = np.empty(n)
    for i in range(n):  # M21 a1 + Delta C; M21[i, j] = M[j, nm + i] (upper)
        total = nle[nm + i] - nle_still[nm + i]
        for j in range(nm):
            total += mass[j, nm + i] * a_macro[j]
        rhs[i] = total
    low = np.zeros((n, n))  # M22 = L L^T
    mini_cholesky(mass, nm, low)
    cholesky_solve(low, rhs)
    for r in range(m):
        total = 0.0
        for i in range(n):
            total += jac[r, nm + i] * rhs[i]
        dynamic[r] = total
        total = 0.0
        for j in range(nm):
            total += jac[r, j] * a_macro[j]
        kinematic[r] = -total - (jdv[r] - jdv_still[r])


@kernel
def mini_cholesky(mass, nm, low):  # pragma: no cover - compiled
    """Lower Cholesky factor of the mini's block M22 of ``mass`` into ``low``.

    Reads the upper triangle (CRBA's); ``low`` (n, n) zero above its diagonal.
    """
    n = low.shape[0]
    for j in range(n):
        d = mass[nm + j, nm + j]
        for k in range(j):
            d -= low[j, k] * low[j, k]
        low[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            s = mass[nm + j, nm + i]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            low[i, j] = s / low[j, j]


@kernel
def cholesky_solve(low, rhs):  # pragma: no cover - compiled
    """Solve L L^T x = rhs in place: forward, then backward substitution."""
    n = low.shape[0]
    for i in range(n):
        s = rhs[i]
        for k in range(i):
            s -= low[i, k] * rhs[k]
        rhs[i] = s / low[i, i]
    for i in range(n - 1, -1, -1):
        s = rhs[i]
        for k in range(i + 1, n):
            s -= low[k, i] * rhs[k]
        rhs[i] = s / low[i, i]


def sensitivity_rows(
    model, data, n_macro, frame, q, v, work, sensitivity, bias, carried
) -> None:
    r""":math:`r` at every row as an affine function of the macro's acceleration.

    :math:`r = A\,\ddot\theta_1 + b` (eq. 20's residual, :func:`coupling_residual`),
    with :math:`A = J_2 M_{22}^{-1} M_{21} - J_1` (T, m, n_macro) [m/rad] and
    :math:`b = J_2 M_{22}^{-1}\Delta C - (\dot J\dot\theta - \dot J\dot\theta|_0)`
    (T, m) [m/s^2]: the coupling's part per macro joint acceleration, and
    what the velocities make, from the same Pinocchio calls
    (:func:`fill_terms`).

    Args:
        model: the arm's Pinocchio model (full, or the mini's own).
        data: its data (scratch).
        n_macro: number of macro joints.
        frame: the task frame's id.
        q: joint positions, (T, nv) [rad].
        v: joint velocities, (T, nv) [rad/s].
        work: a :class:`CouplingWorkspace` of T rows.
        sensitivity: A, (T, m, n_macro), written.
        bias: b, (T, m), written.
        carried: :math:`J_1\dot\theta_1` (T, m) [m/s], the end-point's
            velocity that the macro's joints alone give it, written.
    """
    fill_terms(model, data, n_macro, frame, q, v, work)
    batch_residual_sensitivity(*work.terms, v, n_macro, sensitivity, bias, carried)


@kernel
def batch_residual_sensitivity(
    mass, nle, nle_still, jac, jdv, jdv_still, v, n_macro, sensitivity, bias, carried
):  # pragma: no cover - compiled
    r""":math:`A` and :math:`b` of :func:`sensitivity_rows` per row, in place.

    The arithmetic of :func:`residual_terms` with the macro's acceleration
    left as a unit vector per column: :math:`M_{22}` by its Cholesky
    factors, then :math:`A_{:,j} = J_2 M_{22}^{-1} M_{21,:,j} - J_{1,:,j}`
    and :math:`b = J_2 M_{22}^{-1}\Delta C - (\dot J v - \dot J v|_0)`;
    ``carried`` is :math:`J_1\dot\theta_1` at the rows' velocities ``v``.
    """
    nv, nm, m = nle.shape[1], n_macro, bias.shape[1]
    n = nv - nm
    low = np.zeros((n, n))
    rhs = np.empty(n)
    for r in range(nle.shape[0]):
        low[:] = 0.0
        mini_cholesky(mass[r], nm, low)  # M22 = L L^T
        for col in range(nm + 1):  # macro joint col, then Delta C
            for i in range(n):  # M21[:, col] (upper triangle), or Delta C
                if col < nm:
                    rhs[i] = mass[r, col, nm + i]
                else:
                    rhs[i] = nle[r, nm + i] - nle_still[r, nm + i]
            cholesky_solve(low, rhs)
            for a in range(m):
                total = 0.0
                for i in range(n):
                    total += jac[r, a, nm + i] * rhs[i]
                if col < nm:
                    sensitivity[r, a, col] = total - jac[r, a, col]
                else:
                    bias[r, a] = total - (jdv[r, a] - jdv_still[r, a])
        for a in range(m):
            total = 0.0
            for j in range(nm):
                total += jac[r, a, j] * v[r, j]
            carried[r, a] = total
