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
def deliver_due(
    ring, period, latency, dt, delivered, step, value, times, fresh
):  # pragma: no cover - compiled
    """The delivery rule of every path (:class:`~.sampling.SampledChannel`).

    The sample taken at step ``s`` (a multiple of ``period``, in the ring
    (N, depth, w) at slot ``(s // period) % depth``) arrives at step ``s +
    latency``; the first sample of a run arrives at once, stamped ``latency``
    steps before the start. ``delivered[0]`` is the step of the newest
    delivered sample (-1: none), updated. Where a sample arrives, it goes
    into the channel's ``value`` (N, w), its time [s] into ``times`` and
    ``fresh`` is set; else the channel is left as it was. Returns whether
    one arrived.
    """
    first = delivered[0] < 0
    taken = 0 if first else step - latency
    if taken <= delivered[0] or taken < 0 or taken % period:
        return False
    delivered[0] = taken
    t = (step - latency) * dt if first else taken * dt
    slot = (taken // period) % ring.shape[1]
    for e in range(ring.shape[0]):
        for j in range(ring.shape[2]):
            value[e, j] = ring[e, slot, j]
        times[e] = t
        fresh[e] = True
    return True


@kernel
def joint_path_send(
    q, v, resolution, mode, q_count, raw, q_prev, started, dt
):  # pragma: no cover - compiled
    """What a joint path sends this step, before the sender's velocity filter.

    Quantise ``q`` (N, n) to the counts (``resolution`` (N, 1) [rad], 0:
    none) into ``q_count``; the velocity into ``raw`` by ``mode``: 0 the true
    ``v``, 1 the reporting controller's backward difference of ``q_count``
    at the control rate (the first step: the true velocity, the sender was
    running before the run; ``started[0]`` says it has, ``q_prev`` holds the
    last positions), 2 none (zeros). Returns whether this was mode 1's
    first step (its filter then starts at rest at ``raw``).
    """
    n = q.shape[1]
    first = mode == 1 and started[0] == 0
    for e in range(q.shape[0]):
        res = resolution[e, 0]
        for j in range(n):
            q_count[e, j] = np.rint(q[e, j] / res) * res if res != 0.0 else q[e, j]
            if mode == 0 or first:
                raw[e, j] = v[e, j]
            elif mode == 1:
                raw[e, j] = (q_count[e, j] - q_prev[e, j]) / dt
            else:
                raw[e, j] = 0.0
            q_prev[e, j] = q_count[e, j]
    if mode == 1:
        started[0] = 1
    return first


@kernel
def sample_and_deliver(
    step, first, second, ring, period, latency, dt, delivered, value, times, fresh
):  # pragma: no cover - compiled
    """On a sampling step, ``first`` then ``second`` (N, ·) into the ring; deliver.

    The path's sample and the delivery rule (:func:`deliver_due`) in one
    call.
    """
    if step % period == 0:
        slot = (step // period) % ring.shape[1]
        n = first.shape[1]
        for e in range(first.shape[0]):
            for j in range(n):
                ring[e, slot, j] = first[e, j]
            for j in range(second.shape[1]):
                ring[e, slot, n + j] = second[e, j]
    return deliver_due(ring, period, latency, dt, delivered, step, value, times, fresh)


@kernel
def end_point_step(
    step,
    x,
    second,
    noisy,
    std,
    noise,
    ring,
    period,
    latency,
    dt,
    delivered,
    value,
    times,
    fresh,
):  # pragma: no cover - compiled
    """One step of the end-point sensor (:class:`~.end_point.EndPointSensor`).

    On a sampling step the sample ``x + std * noise`` (N, m) [m] (``std``
    (N, 1), ``noise`` (N, m) this sample's draws; ``x`` itself when no
    environment is ``noisy``), then ``second`` (the velocity it reports, or
    zeros), goes into the ring; then what arrives
    is delivered (:func:`deliver_due`).
    """
    m = x.shape[1]
    if step % period == 0:
        slot = (step // period) % ring.shape[1]
        for e in range(x.shape[0]):
            for j in range(m):
                if noisy:
                    ring[e, slot, j] = x[e, j] + std[e, 0] * noise[e, j]
                else:
                    ring[e, slot, j] = x[e, j]
                ring[e, slot, m + j] = second[e, j]
    deliver_due(ring, period, latency, dt, delivered, step, value, times, fresh)
