"""Compiled arithmetic of the sensor hardware."""

from __future__ import annotations

from .._jit import kernel


@kernel
def deliver_exact(
    q, v, x, xd, t, macro, macro_t, macro_fresh, mini, mini_t, mini_fresh, end_point,
    end_point_t, end_point_fresh,
):  # pragma: no cover - compiled
    """An ideal suite's delivery: the true state, every step, on time.

    Row e of the channels' values gets the true joint positions and
    velocities (macro joints, then the mini's) and the end-point's position
    and velocity; every sample is taken and delivered at ``t`` [s].
    """
    nm = macro.shape[1] // 2
    nn = mini.shape[1] // 2
    m = end_point.shape[1] // 2
    for e in range(q.shape[0]):
        for j in range(nm):
            macro[e, j] = q[e, j]
            macro[e, nm + j] = v[e, j]
        for j in range(nn):
            mini[e, j] = q[e, nm + j]
            mini[e, nn + j] = v[e, nm + j]
        for j in range(m):
            end_point[e, j] = x[e, j]
            end_point[e, m + j] = xd[e, j]
        macro_t[e] = t
        mini_t[e] = t
        end_point_t[e] = t
        macro_fresh[e] = True
        mini_fresh[e] = True
        end_point_fresh[e] = True
