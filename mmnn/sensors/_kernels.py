"""Compiled arithmetic of the sensor hardware."""

from __future__ import annotations

import numpy as np

from .._jit import kernel


@kernel
def deliver_exact(
    q,
    v,
    x,
    xd,
    t,
    macro,
    macro_t,
    macro_fresh,
    mini,
    mini_t,
    mini_fresh,
    end_point,
    end_point_t,
    end_point_fresh,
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


@kernel
def quantise_rows(q, resolution, out):  # pragma: no cover - compiled
    """Positions rounded to the nearest count: ``rint(q / res) * res`` per row.

    ``resolution`` (N, 1) [rad per count]; a row with resolution 0 is copied.
    """
    for e in range(q.shape[0]):
        res = resolution[e, 0]
        for j in range(q.shape[1]):
            out[e, j] = np.rint(q[e, j] / res) * res if res != 0.0 else q[e, j]


@kernel
def difference_rows(q, q_prev, dt, raw):  # pragma: no cover - compiled
    """The backward difference ``(q - q_prev) / dt`` into ``raw``; ``q_prev = q``."""
    for e in range(q.shape[0]):
        for j in range(q.shape[1]):
            raw[e, j] = (q[e, j] - q_prev[e, j]) / dt
            q_prev[e, j] = q[e, j]


@kernel
def put_sample(slot, first, second):  # pragma: no cover - compiled
    """A sample into its slot (N, w): ``first`` then ``second`` side by side."""
    n = first.shape[1]
    for e in range(slot.shape[0]):
        for j in range(n):
            slot[e, j] = first[e, j]
        for j in range(second.shape[1]):
            slot[e, n + j] = second[e, j]


@kernel
def put_noisy(slot, x, std, noise, second):  # pragma: no cover - compiled
    """A noisy position sample ``x + std * noise`` (then ``second``) into its slot."""
    m = x.shape[1]
    for e in range(slot.shape[0]):
        for j in range(m):
            slot[e, j] = x[e, j] + std[e, 0] * noise[e, j]
        for j in range(second.shape[1]):
            slot[e, m + j] = second[e, j]


@kernel
def deliver_sample(slot, t, value, times, fresh):  # pragma: no cover - compiled
    """A delivered sample (N, w) taken at ``t`` [s] into a channel, marked new."""
    for e in range(slot.shape[0]):
        for j in range(slot.shape[1]):
            value[e, j] = slot[e, j]
        times[e] = t
        fresh[e] = True
