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
