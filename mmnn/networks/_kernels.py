"""Compiled arithmetic of the RBF decoupler (eqs. 18-19 and 29-30).

The layer (:mod:`.rbf`) and the law (:mod:`.adaptation`) each call their
kernel here; the decoupler's step (:mod:`.decoupler`) calls the same kernels
in one compiled call. They live in one module because numba checks a cached
kernel against its own file only: a kernel that calls a kernel of another
module would keep running the old callee after an edit.
"""

from __future__ import annotations

import math

from .._jit import kernel


@kernel
def gaussians(centers, scale2, neg_inv_2s2, x, phi):  # pragma: no cover - compiled
    r"""Gaussian activations (eqs. 18-19) into ``phi``, in place.

    :math:`\phi_j = \exp(-\sum_i \kappa_i (c_{ji} - x_i)^2 / (2 s_j^2))` for
    the ``centers.shape[0]`` units, :math:`\kappa_i` the squared scale of
    input i and :math:`s_j` the width of unit j; an extra last entry of
    ``phi`` (the bias unit) is set to 1.

    Args:
        centers: (n, d) unit centres.
        scale2: (d,) per-input squared scale (ones in normalised space).
        neg_inv_2s2: (n,) :math:`-1/(2 s_j^2)`.
        x: (d,) input.
        phi: (n,) or (n + 1,) output.
    """
    n, d = centers.shape
    for j in range(n):
        dist2 = 0.0
        for i in range(d):
            diff = centers[j, i] - x[i]
            dist2 += diff * diff * scale2[i]
        phi[j] = math.exp(dist2 * neg_inv_2s2[j])
    if phi.size > n:
        phi[n] = 1.0


@kernel
def weighted_sum(weights, phi, out):  # pragma: no cover - compiled
    r"""Network output :math:`NN_k = w_k^T\phi` (eqs. 18-19) into ``out``."""
    n, m = weights.shape
    for k in range(m):
        total = 0.0
        for j in range(n):
            total += weights[j, k] * phi[j]
        out[k] = total


@kernel
def sigma_modification_step(
    weights, phi, e_v, gain, sigma, dt, exact
):  # pragma: no cover - compiled
    """One step of eqs. (29)-(30) on ``weights`` (n, m), in place.

    Args:
        weights: (n, m) weights, column k for task axis k.
        phi: (n,) activations, held over the step.
        e_v: (m,) filtered error, held over the step [m/s].
        gain: (m,) adaptation gain per axis.
        sigma: leakage [s/m].
        dt: step [s].
        exact: exact solution of the held linear ODE if True, explicit Euler
            otherwise (see the module docstring).
    """
    n, m = weights.shape
    for k in range(m):
        leak = sigma * gain[k] * abs(e_v[k])  # b = sigma Gamma |e_v|  [1/s]
        x = leak * dt
        if exact:
            if x > 1e-12:
                # w+ = e^{-b dt} w + (1 - e^{-b dt}) / b * Gamma phi e_v
                decay = math.exp(-x)
                drive = -math.expm1(-x) / leak * gain[k] * e_v[k]
            else:
                decay = 1.0
                drive = dt * gain[k] * e_v[k]
        else:
            # w+ = (1 - b dt) w + dt Gamma phi e_v
            decay = 1.0 - x
            drive = dt * gain[k] * e_v[k]
        for j in range(n):
            w = weights[j, k]
            if sigma > 0.0:
                w = w * decay
            weights[j, k] = w + phi[j] * drive


@kernel
def adapt_and_output(
    centers,
    scale2,
    neg_inv_2s2,
    u,
    weights,
    e_v,
    gain,
    sigma,
    dt,
    exact,
    update_first,
    phi,
    output,
):  # pragma: no cover - compiled
    """One decoupler step: eqs. (18)-(19), (29)-(30), in the chosen order.

    :func:`gaussians`, then :func:`sigma_modification_step` and
    :func:`weighted_sum` (or the output first), in one compiled call;
    ``phi`` and ``output`` are filled in place.
    """
    gaussians(centers, scale2, neg_inv_2s2, u, phi)
    if update_first:
        sigma_modification_step(weights, phi, e_v, gain, sigma, dt, exact)
        weighted_sum(weights, phi, output)
    else:
        weighted_sum(weights, phi, output)
        sigma_modification_step(weights, phi, e_v, gain, sigma, dt, exact)


@kernel
def gather_inputs(q, v, v_prev, x, x_r, imu, index, inv_dt, out):  # pragma: no cover
    """The selected raw inputs into ``out``, by index into (q, v, a, x, x_r, imu).

    ``a = (v - v_prev) / dt`` is the backward difference of the velocity
    readings; ``imu`` is the IMU's (acc, gyro).
    """
    n, m = q.size, x.size
    for k in range(index.size):
        i = index[k]
        if i < n:
            out[k] = q[i]
        elif i < 2 * n:
            out[k] = v[i - n]
        elif i < 3 * n:
            out[k] = (v[i - 2 * n] - v_prev[i - 2 * n]) * inv_dt
        elif i < 3 * n + m:
            out[k] = x[i - 3 * n]
        elif i < 3 * n + 2 * m:
            out[k] = x_r[i - 3 * n - m]
        else:
            out[k] = imu[i - 3 * n - 2 * m]


@kernel
def batch_adapt_and_output(
    centers,
    scale2,
    neg_inv_2s2,
    u,
    weights,
    e_v,
    gain,
    sigma,
    dt,
    exact,
    update_first,
    phi,
    output,
):  # pragma: no cover - compiled
    """:func:`adapt_and_output` (eqs. 18-19, 29-30) for each environment (row e).

    ``centers`` (N, n, d), ``scale2`` (N, d), ``neg_inv_2s2`` (N, n), ``u``
    (N, d), ``weights`` (N, n, m), ``e_v`` (N, m), ``gain`` (N, m),
    ``sigma`` (N,), ``phi`` (N, n) and ``output`` (N, m).
    """
    for e in range(u.shape[0]):
        adapt_and_output(
            centers[e],
            scale2[e],
            neg_inv_2s2[e],
            u[e],
            weights[e],
            e_v[e],
            gain[e],
            sigma[e],
            dt,
            exact,
            update_first,
            phi[e],
            output[e],
        )


@kernel
def batch_gather_inputs(
    q, v, v_prev, x, x_r, imu, index, inv_dt, out
):  # pragma: no cover - compiled
    """:func:`gather_inputs` for each environment of a batch (rows of each array)."""
    for e in range(q.shape[0]):
        gather_inputs(
            q[e], v[e], v_prev[e], x[e], x_r[e], imu[e], index, inv_dt, out[e]
        )


@kernel
def batch_gaussians(centers, scale2, neg_inv_2s2, x, phi):  # pragma: no cover
    """:func:`gaussians` for each environment of a batch (rows of each array)."""
    for e in range(x.shape[0]):
        gaussians(centers[e], scale2[e], neg_inv_2s2[e], x[e], phi[e])


@kernel
def friction_features(gain, v, tanh_v, psi, start):  # pragma: no cover - compiled
    r"""The mini's joint friction mapped to the task, into ``psi`` from ``start``.

    Per environment e: :math:`(J M^{-1})_{ki}\tanh(\dot\theta_i/v_0)` for each
    axis k and mini joint i (``tanh_v`` holds the tanh), then
    :math:`(J M^{-1})_{ki}\dot\theta_i`, each in (k, i) order.

    Args:
        gain: :math:`J M^{-1}` per environment, (N, m, n).
        v: the mini's joint velocities, (N, n) [rad/s].
        tanh_v: :math:`\tanh(\dot\theta/v_0)`, (N, n).
        psi: the regressor, (N, size).
        start: its first column written.
    """
    m, n = gain.shape[1], gain.shape[2]
    for e in range(gain.shape[0]):
        column = start
        for k in range(m):
            for i in range(n):
                psi[e, column] = gain[e, k, i] * tanh_v[e, i]
                column += 1
        for k in range(m):
            for i in range(n):
                psi[e, column] = gain[e, k, i] * v[e, i]
                column += 1
