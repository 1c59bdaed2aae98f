"""Compiled arithmetic of the controllers: eqs. (6), (13)-(14), (17).

The controller classes (:mod:`.mini`, :mod:`.macro`) hold the knowledge and
the checks; the per-step arithmetic on their small vectors runs here. The
kernels share one module because numba checks a cached kernel against its
own file only: a kernel calling a kernel of another module would keep
running the old callee after an edit.

Small dense linear algebra: the mini's task Jacobian is 2x2 (the paper's
arm) or 3x3 (a spatial mini); LAPACK's call overhead costs microseconds at
that size, so square systems are solved here: the 2x2 case in closed form,
larger ones by Gaussian elimination with partial pivoting, the condition
number from singular values by one-sided (Hestenes) Jacobi rotations, which
keep high relative accuracy on the small singular values.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel


@kernel
def condition_2x2(a, b, c, d):  # pragma: no cover - compiled
    """2-norm condition number of ``[[a, b], [c, d]]``; ``inf`` if singular."""
    det = abs(a * d - b * c)
    if det == 0.0:
        return math.inf
    # s_max^2 = (F^2 + sqrt(F^4 - 4 det^2)) / 2 and s_max s_min = |det|,
    # so s_max / s_min = s_max^2 / |det|, free of cancellation.
    frob2 = a * a + b * b + c * c + d * d
    s_max2 = 0.5 * (frob2 + math.sqrt(max(frob2 * frob2 - 4.0 * det * det, 0.0)))
    return s_max2 / det


@kernel
def singular_values(a):  # pragma: no cover - compiled
    """Singular values of a (m, n) matrix with m >= n, largest first.

    One-sided Jacobi: rotate column pairs until all are orthogonal to
    machine precision; the singular values are then the column norms.
    """
    m, n = a.shape
    u = a.copy()
    for _ in range(60):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for i in range(m):
                    alpha += u[i, p] * u[i, p]
                    beta += u[i, q] * u[i, q]
                    gamma += u[i, p] * u[i, q]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                root = math.sqrt(1.0 + zeta * zeta)
                t = math.copysign(1.0, zeta) / (abs(zeta) + root)
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for i in range(m):
                    up = u[i, p]
                    uq = u[i, q]
                    u[i, p] = c * up - s * uq
                    u[i, q] = s * up + c * uq
        if not rotated:
            break
    sigma = np.empty(n)
    for j in range(n):
        total = 0.0
        for i in range(m):
            total += u[i, j] * u[i, j]
        sigma[j] = math.sqrt(total)
    return -np.sort(-sigma)


@kernel
def condition_number(jac):  # pragma: no cover - compiled
    """2-norm condition number of a (m, n) matrix of full rank; ``inf`` if not.

    The one condition-number routine of the package: 2x2 in closed form,
    otherwise the ratio of the extreme singular values.
    """
    if jac.shape[0] == 2 and jac.shape[1] == 2:
        return condition_2x2(jac[0, 0], jac[0, 1], jac[1, 0], jac[1, 1])
    sigma = singular_values(jac if jac.shape[0] >= jac.shape[1] else jac.T)
    if sigma[-1] == 0.0:
        return math.inf
    return sigma[0] / sigma[-1]


@kernel
def solve_square(jac, rhs, out):  # pragma: no cover - compiled
    """Solve ``jac @ out = rhs`` for square ``jac``, in place; return cond(jac).

    The caller checks the condition number before trusting ``out``; for a
    singular matrix ``out`` is NaN.
    """
    n = rhs.size
    cond = condition_number(jac)
    if not math.isfinite(cond):
        out[:] = np.nan
        return cond
    if n == 2:
        a, b, c, d = jac[0, 0], jac[0, 1], jac[1, 0], jac[1, 1]
        det = a * d - b * c
        out[0] = (d * rhs[0] - b * rhs[1]) / det
        out[1] = (a * rhs[1] - c * rhs[0]) / det
        return cond
    lu_solve(jac, rhs, out)
    return cond


@kernel
def lu_solve(a, rhs, out):  # pragma: no cover - compiled
    """Solve ``a @ out = rhs`` (square, nonsingular) by LU with partial pivoting."""
    n = rhs.size
    lu = a.copy()
    x = rhs.copy()
    for k in range(n):  # elimination with partial pivoting
        pivot = k
        for i in range(k + 1, n):
            if abs(lu[i, k]) > abs(lu[pivot, k]):
                pivot = i
        if pivot != k:
            for j in range(n):
                lu[k, j], lu[pivot, j] = lu[pivot, j], lu[k, j]
            x[k], x[pivot] = x[pivot], x[k]
        for i in range(k + 1, n):
            f = lu[i, k] / lu[k, k]
            for j in range(k, n):
                lu[i, j] -= f * lu[k, j]
            x[i] -= f * x[k]
    for k in range(n - 1, -1, -1):  # back substitution
        total = x[k]
        for j in range(k + 1, n):
            total -= lu[k, j] * out[j]
        out[k] = total / lu[k, k]


@kernel
def task_errors(x_r, xd_r, xdd_r, x, xd, gains, errors):  # pragma: no cover
    r"""Task errors into the rows of ``errors`` (4, m), in place (eqs. 13-14, 17).

    Rows: :math:`e = x_r - x` [m], :math:`\dot e = \dot x_r - \dot x` [m/s],
    the filtered error :math:`e_v = \dot e + \lambda e` [m/s], and the
    desired task acceleration :math:`a_{des} = \ddot x_r + K_d\dot e + K_p e`
    [m/s^2].

    Args:
        x_r: (m,) reference position [m].
        xd_r: (m,) reference velocity [m/s].
        xdd_r: (m,) reference acceleration [m/s^2].
        x: (m,) measured position [m].
        xd: (m,) measured velocity [m/s].
        gains: (3, m) rows :math:`K_p` [1/s^2], :math:`K_d` [1/s],
            :math:`\lambda` [1/s].
        errors: (4, m) output.
    """
    for k in range(x.size):
        e = x_r[k] - x[k]
        e_dot = xd_r[k] - xd[k]
        errors[0, k] = e
        errors[1, k] = e_dot
        errors[2, k] = e_dot + gains[2, k] * e
        errors[3, k] = xdd_r[k] + gains[1, k] * e_dot + gains[0, k] * e


@kernel
def task_acceleration(a_des, jdv, correction, out):  # pragma: no cover - compiled
    r"""The bracket of eq. (17), :math:`a_{des} - \dot J\dot\theta + NN`, in place.

    Args:
        a_des: (m,) :math:`a_{des}`, row 3 of :func:`task_errors` [m/s^2].
        jdv: (m,) :math:`\dot J\dot\theta` [m/s^2].
        correction: (m,) NN [m/s^2].
        out: (m,) output [m/s^2].
    """
    for k in range(out.size):
        out[k] = a_des[k] - jdv[k] + correction[k]


@kernel
def square_task_torque_into(
    mass, nle, jac, a_des, jdv, correction, task_accel, joint_accel, tau
):  # pragma: no cover - compiled
    r"""Eq. (17) for a square task Jacobian: ``tau`` in place; returns cond(J).

    .. math:: \tau = \tilde M_{22} J^{-1}(a_{des} - \dot J\dot\theta + NN)
        + \tilde C

    Args:
        mass: (n, n) mini inertia block [kg m^2].
        nle: (n,) :math:`\tilde C` [N m].
        jac: (n, n) task Jacobian [m/rad].
        a_des: (n,) desired task acceleration [m/s^2].
        jdv: (n,) :math:`\dot J\dot\theta` [m/s^2].
        correction: (n,) NN [m/s^2].
        task_accel: (n,) scratch.
        joint_accel: (n,) scratch.
        tau: (n,) output torque [N m]; NaN if J is singular.
    """
    n = tau.size
    task_acceleration(a_des, jdv, correction, task_accel)
    cond = solve_square(jac, task_accel, joint_accel)
    for i in range(n):
        total = 0.0
        for j in range(n):
            total += mass[i, j] * joint_accel[j]
        tau[i] = total + nle[i]
    return cond


@kernel
def joint_torque_into(
    scale, a_r, kp, kd, q_r, v_r, q, v, offset, accel, tau
):  # pragma: no cover - compiled
    r"""Joint-space law :math:`S(\ddot q_r + K_d\dot e + K_p e) + g`, e = q_r - q.

    The macro's closed laws: eq. (6) with :math:`S = \tilde M` (gains in
    1/s^2, 1/s) and the PD + gravity controller with :math:`S = I` and
    :math:`\ddot q_r = 0` (gains in N m/rad, N m s/rad).

    Args:
        scale: (n, n) S.
        a_r: (n,) reference acceleration [rad/s^2].
        kp: (n,) stiffness.
        kd: (n,) damping.
        q_r: (n,) reference position [rad].
        v_r: (n,) reference velocity [rad/s].
        q: (n,) joint readings [rad].
        v: (n,) joint velocity readings [rad/s].
        offset: (n,) added torque (gravity compensation, or zeros) [N m].
        accel: (n,) scratch.
        tau: (n,) output torques [N m].
    """
    n = q.size
    for j in range(n):
        accel[j] = a_r[j] + kd[j] * (v_r[j] - v[j]) + kp[j] * (q_r[j] - q[j])
    for i in range(n):
        total = 0.0
        for j in range(n):
            total += scale[i, j] * accel[j]
        tau[i] = total + offset[i]


# -- the same laws for every environment of a batch (row e of every array) --
# Row e of every array is environment e; each row goes through the kernel
# above, so a batched environment computes what its single run computes.


@kernel
def batch_joint_torque(
    scale, a_r, kp, kd, q_r, v_r, q, v, offset, tau
):  # pragma: no cover - compiled
    """:func:`joint_torque_into` (eq. 6) per environment (row), into ``tau`` (N, n)."""
    accel = np.empty(q.shape[1])
    for e in range(q.shape[0]):
        joint_torque_into(
            scale[e],
            a_r[e],
            kp[e],
            kd[e],
            q_r[e],
            v_r[e],
            q[e],
            v[e],
            offset[e],
            accel,
            tau[e],
        )


@kernel
def batch_task_errors(x_r, xd_r, xdd_r, x, xd, gains, errors):  # pragma: no cover
    """:func:`task_errors` (eqs. 13-14, 17) per environment: ``errors`` (N, 4, m)."""
    for e in range(x.shape[0]):
        task_errors(x_r[e], xd_r[e], xdd_r[e], x[e], xd[e], gains[e], errors[e])


@kernel
def batch_square_task_torque(
    mass, nle, jac, a_des, jdv, correction, tau, cond, limit, singular
):  # pragma: no cover - compiled
    """:func:`square_task_torque_into` (eq. 17) for each environment; cond(J) per row.

    ``singular[e]`` says whether ``cond[e]`` is beyond ``limit[e]`` (NaN
    is); returns how many are.
    """
    task_accel, joint_accel = np.empty(tau.shape[1]), np.empty(tau.shape[1])
    count = 0
    for e in range(tau.shape[0]):
        cond[e] = square_task_torque_into(
            mass[e],
            nle[e],
            jac[e],
            a_des[e],
            jdv[e],
            correction[e],
            task_accel,
            joint_accel,
            tau[e],
        )
        singular[e] = not cond[e] <= limit[e]
        if singular[e]:
            count += 1
    return count


@kernel
def batch_condition_number(jac, cond):  # pragma: no cover - compiled
    """:func:`condition_number` of each environment's task Jacobian (N, m, n)."""
    for e in range(jac.shape[0]):
        cond[e] = condition_number(jac[e])


# -- the processing of the readings (mmnn.controllers.processing) -----------


@kernel
def hold_readings(
    macro,
    macro_fresh,
    macro_t,
    mini,
    mini_fresh,
    mini_t,
    end_point,
    end_point_fresh,
    end_point_t,
    imu,
    imu_fresh,
    imu_t,
    sends,
    t,
    dt,
    q,
    v,
    x,
    xd,
    imu_out,
    fresh,
    sample_t,
    arrival_t,
    latency,
):  # pragma: no cover - compiled
    """Hold every path's newest sample, note its timing, mark the readings read.

    Per environment e, where a path's sample arrived (``*_fresh[e]``): its
    positions go to ``q`` (macro joints first, then the mini's) or ``x``,
    and its velocity to ``v`` or ``xd`` where the hardware sends one
    (``sends``: macro joints, mini joints, end-point), the IMU's reading to
    ``imu_out``; ``fresh``, ``sample_t``, ``arrival_t`` and ``latency`` (N,
    4: control steps from sample to arrival, at the tick's period ``dt``)
    record the arrival per path (columns: macro joints, mini joints,
    end-point, IMU). The readings' ``*_fresh`` flags are cleared: they have
    been read.
    """
    nm = macro.shape[1] // 2
    nn = mini.shape[1] // 2
    m = end_point.shape[1] // 2
    for e in range(q.shape[0]):
        if macro_fresh[e]:
            for j in range(nm):
                q[e, j] = macro[e, j]
                if sends[0]:
                    v[e, j] = macro[e, nm + j]
            sample_t[e, 0] = macro_t[e]
            arrival_t[e, 0] = t
            latency[e, 0] = int(np.rint((t - macro_t[e]) / dt))
        if mini_fresh[e]:
            for j in range(nn):
                q[e, nm + j] = mini[e, j]
                if sends[1]:
                    v[e, nm + j] = mini[e, nn + j]
            sample_t[e, 1] = mini_t[e]
            arrival_t[e, 1] = t
            latency[e, 1] = int(np.rint((t - mini_t[e]) / dt))
        if end_point_fresh[e]:
            for j in range(m):
                x[e, j] = end_point[e, j]
                if sends[2]:
                    xd[e, j] = end_point[e, m + j]
            sample_t[e, 2] = end_point_t[e]
            arrival_t[e, 2] = t
            latency[e, 2] = int(np.rint((t - end_point_t[e]) / dt))
        if imu_fresh[e]:
            for j in range(imu_out.shape[1]):
                imu_out[e, j] = imu[e, j]
            sample_t[e, 3] = imu_t[e]
            arrival_t[e, 3] = t
            latency[e, 3] = int(np.rint((t - imu_t[e]) / dt))
        fresh[e, 0] = macro_fresh[e]
        fresh[e, 1] = mini_fresh[e]
        fresh[e, 2] = end_point_fresh[e]
        fresh[e, 3] = imu_fresh[e]
        macro_fresh[e] = False
        mini_fresh[e] = False
        end_point_fresh[e] = False
        imu_fresh[e] = False


@kernel
def difference_new(q, q_prev, fresh, t, t_prev, interval, raw):  # pragma: no cover
    """Backward difference between deliveries, where a new sample arrived.

    ``raw[e] = (q[e] - q_prev[e]) / (k interval)`` and ``q_prev[e] = q[e]``
    for the environments e that received one, k >= 1 the whole number of
    the path's intervals between the two samples' times ``t`` and
    ``t_prev`` (a sample lost on the way spans two; the stamps' jitter
    does not count); the others keep theirs.
    """
    for e in range(q.shape[0]):
        if fresh[e]:
            spans = max(1.0, round((t[e] - t_prev[e]) / interval))
            elapsed = spans * interval
            for j in range(q.shape[1]):
                raw[e, j] = (q[e, j] - q_prev[e, j]) / elapsed
                q_prev[e, j] = q[e, j]
            t_prev[e] = t[e]


@kernel
def low_pass_differentiator(coefficients, state, x, out):  # pragma: no cover
    r"""One step of the low-pass differentiators, in place.

    Per environment e and axis k, the velocity estimate is the filter's
    state before the step; then the state (position, velocity) advances
    with the held reading, exactly discretised for a held input:
    :math:`s^+ = \Phi s + \Gamma x`.

    Args:
        coefficients: (N, 6) rows :math:`(\Phi_{00}, \Phi_{01}, \Phi_{10},
            \Phi_{11}, \Gamma_0, \Gamma_1)`.
        state: (N, m, 2) position and velocity per axis.
        x: (N, m) position readings [m].
        out: (N, m) velocity estimates [m/s].
    """
    for e in range(x.shape[0]):
        p00 = coefficients[e, 0]
        p01 = coefficients[e, 1]
        p10 = coefficients[e, 2]
        p11 = coefficients[e, 3]
        g0 = coefficients[e, 4]
        g1 = coefficients[e, 5]
        for k in range(x.shape[1]):
            pos = state[e, k, 0]
            vel = state[e, k, 1]
            xi = x[e, k]
            state[e, k, 0] = p00 * pos + p01 * vel + g0 * xi
            state[e, k, 1] = p10 * pos + p11 * vel + g1 * xi
            out[e, k] = vel


# -- the sensor-limited floor's solves (mmnn.baselines.floor) ----------------


@kernel
def exact_torques(
    mass, bias, jac, jdv, tau_other, a_des, mini, out
):  # pragma: no cover
    r"""Per row e: the mini torques that give the true end-point a_des.

    :math:`J M^{-1}(S\tau + \tau_{other} - h) + \dot J v = a_{des}`, the
    floor's equation (:mod:`mmnn.baselines.floor`), solved for :math:`\tau`.

    :math:`J M^{-1}` row by row from :math:`M x = J_r^T` (M symmetric), then
    :math:`(J M^{-1} S)\tau = a_{des} - \dot J v - J M^{-1}(\tau_{other} - h)`,
    solved directly when square, else for the minimum-norm torques
    :math:`\tau = G^T (G G^T)^{-1} rhs`.

    Args:
        mass: (N, nv, nv) true joint-space inertia [kg m^2].
        bias: (N, nv) every torque but the actuators' and the disturbance's [N m].
        jac: (N, m, nv) true task Jacobian [m/rad].
        jdv: (N, m) :math:`\dot J v` [m/s^2].
        tau_other: (N, nv) the torques on the other joints [N m].
        a_des: (N, m) desired end-point acceleration [m/s^2].
        mini: (k,) the mini joints' indices in the full state.
        out: (N, k) mini torques [N m], written.
    """
    n, nv = mass.shape[0], mass.shape[1]
    m, k = jac.shape[1], mini.size
    row = np.empty(nv)
    gain = np.empty((m, k))
    rhs = np.empty(m)
    for e in range(n):
        for r in range(m):
            lu_solve(mass[e], jac[e, r], row)  # row r of J M^-1
            total = a_des[e, r] - jdv[e, r]
            for j in range(nv):
                total -= row[j] * (tau_other[e, j] - bias[e, j])
            rhs[r] = total
            for c in range(k):
                gain[r, c] = row[mini[c]]
        if m == k:
            lu_solve(gain, rhs, out[e])
            continue
        gram = np.empty((m, m))
        for r in range(m):
            for c in range(m):
                total = 0.0
                for j in range(k):
                    total += gain[r, j] * gain[c, j]
                gram[r, c] = total
        y = np.empty(m)
        lu_solve(gram, rhs, y)
        for c in range(k):
            total = 0.0
            for r in range(m):
                total += gain[r, c] * y[r]
            out[e, c] = total


@kernel
def law_correction(mass, nle, jac, jdv, tau, a_des, out):  # pragma: no cover
    r"""Per row: the NN that eq. (17) would have needed for these torques.

    :math:`J \ddot q + \dot J v - a_{des}` with the mini model's
    :math:`\ddot q = M^{-1}(\tau - n)` (N, m) [m/s^2], into ``out``.
    """
    nn, m = mass.shape[1], jac.shape[1]
    accel = np.empty(nn)
    rhs = np.empty(nn)
    for e in range(mass.shape[0]):
        for j in range(nn):
            rhs[j] = tau[e, j] - nle[e, j]
        lu_solve(mass[e], rhs, accel)
        for r in range(m):
            total = 0.0
            for j in range(nn):
                total += jac[e, r, j] * accel[j]
            out[e, r] = total + jdv[e, r] - a_des[e, r]
