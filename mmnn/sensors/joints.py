r"""Joint readings as the hardware delivers them: quantised, sampled, late.

One :class:`JointPath` is one data path of joint positions (and, where the
sender reports one, velocities) — the macro's joints through its real-time
interface (a UR's RTDE at 125 or 500 Hz, a Franka's FCI at 1 kHz), or the
mini's own encoders:

1. positions are quantised to the encoder's counts per revolution;
2. the velocity sent with them is, by ``velocity``:

   - ``"exact"``: the true velocity (ideal scenarios only);
   - ``"reported"``: what the sending controller reports — the backward
     difference of its quantised positions at the control rate, low-passed
     by a 2nd-order Butterworth filter (cut-off ``velocity_cutoff``);
   - ``"differenced"``: none; the receiver estimates it from the positions
     (:class:`mmnn.controllers.JointVelocityEstimator`);

3. the samples are taken at the path's rate and delivered after its latency
   (:class:`~.sampling.SampledChannel`).

The macro's own closed controller does not read this path: it keeps its
internal encoders.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import one_of, positive
from ..errors import InvalidParameter
from ..filters import StreamingSOS, butterworth_sections
from ..signals import Channel
from ..stacking import Stacked
from ._kernels import joint_path_send, sample_and_deliver
from .sampling import SampledChannel

#: Where a path's velocity comes from.
VELOCITY_SOURCES = ("exact", "reported", "differenced")


class JointPath(Stacked):
    """Position and velocity samples of some joints through one data path.

    Args:
        n: number of joints.
        dt: control period [s].
        period: control steps between samples.
        latency: delivery delay [control steps].
        counts_per_rev: encoder counts per revolution; 0 for none.
        velocity: ``"exact"``, ``"reported"`` or ``"differenced"``.
        velocity_cutoff: cut-off of the reporting controller's velocity
            filter [Hz] (``"reported"`` only).
    """

    shared = ("n", "dt", "velocity", "quantised")
    env_fields = ("resolution", "counts_per_rev", "velocity_cutoff", "_q_prev")
    parts = ("channel", "_filter")

    def __init__(
        self,
        n: int,
        dt: float,
        period: int = 1,
        latency: int = 0,
        counts_per_rev: int = 0,
        velocity: str = "exact",
        velocity_cutoff: float = 200.0,
    ):
        self.n = int(n)
        self.dt = positive(dt, "dt")
        self.velocity = one_of(velocity, VELOCITY_SOURCES, "velocity")
        if int(counts_per_rev) != counts_per_rev or counts_per_rev < 0:
            raise InvalidParameter(
                "counts_per_rev", counts_per_rev, "a whole number >= 0 (0: none)"
            )
        counts = int(counts_per_rev)
        self.counts_per_rev = np.array([counts])
        self.resolution = np.array([[2.0 * math.pi / counts if counts else 0.0]])
        self.quantised = counts > 0
        cutoff = positive(velocity_cutoff, "velocity_cutoff")
        if self.velocity == "reported" and cutoff >= 0.5 / self.dt:
            raise InvalidParameter(
                "velocity_cutoff",
                velocity_cutoff,
                f"must be below Nyquist ({0.5 / self.dt:g} Hz)",
            )
        self.velocity_cutoff = np.array([cutoff])
        self.channel = SampledChannel(2 * self.n, self.dt, period, latency)
        self._q_prev = np.zeros((1, self.n))  # the sender's last positions
        self._filter = None
        if self.velocity == "reported":  # the sender's own filter
            self._filter = StreamingSOS(butterworth_sections(cutoff, self.dt), self.n)
        self.n_env = 1
        self._allocate()
        self.reset()

    def _allocate(self) -> None:
        n_env, n = self.n_env, self.n
        self._q_count = np.empty((n_env, n))
        self._raw = np.empty((n_env, n))
        self._mode = VELOCITY_SOURCES.index(self.velocity)

    @property
    def period(self) -> int:
        """Control steps between samples."""
        return self.channel.period

    @property
    def latency(self) -> int:
        """Delivery delay [control steps]."""
        return self.channel.latency

    @property
    def exact(self) -> bool:
        """Whether the readings are the true joint state, on time, every step."""
        return (
            self.velocity == "exact"
            and not self.quantised
            and self.period == 1
            and self.latency == 0
        )

    @property
    def age(self) -> float:
        """Mean age of the delivered positions [s]: latency and half a hold."""
        return self.channel.age * self.dt

    def reset(self) -> None:
        """Forget the filters and the samples in flight."""
        self.channel.reset()
        self._started = np.zeros(1, dtype=np.int64)  # the sender's filter

    def measure(self, step: int, q: np.ndarray, v: np.ndarray, out: Channel) -> None:
        """Sample the true joints (q (N, n) [rad], v [rad/s]) at ``step``; deliver.

        Writes what arrives at this step into ``out`` (a
        :class:`~mmnn.signals.Channel` of ``q`` and ``v``): the quantised
        positions and the velocity sent (for ``"reported"``, the sender's
        low-passed backward difference of its quantised positions at the
        control rate, started at the true velocity: the sender was running
        before the run), sampled and delivered by the path's rule.
        """
        sent = self._raw
        first = joint_path_send(
            q,
            v,
            self.resolution,
            self._mode,
            self._q_count,
            sent,
            self._q_prev,
            self._started,
            self.dt,
        )
        if self._filter is not None:  # the sender's own filter
            if first:
                self._filter.reset(sent)
            sent = self._filter.step(sent)
        channel = self.channel
        sample_and_deliver(
            step,
            self._q_count,
            sent,
            channel.ring,
            channel.period,
            channel.latency,
            self.dt,
            channel.delivered,
            out.value,
            out.t,
            out.fresh,
        )

    def describe(self, e: int = 0) -> dict:
        """Environment ``e``'s path: rate, latency, counts per rev, velocity source.

        The cut-off is the reporting controller's (None otherwise: a
        receiver's estimate says its own).
        """
        return {
            "rate_hz": 1.0 / (self.period * self.dt),
            "latency_s": self.latency * self.dt,
            "counts_per_rev": int(self.counts_per_rev[e]),
            "velocity_source": self.velocity,
            "velocity_cutoff_hz": float(self.velocity_cutoff[e])
            if self.velocity == "reported"
            else None,
        }
