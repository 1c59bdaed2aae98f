r"""Joint readings as the mini receives them: quantised, sampled, late.

One :class:`JointReadings` describes one data path of joint positions and
velocities — the macro's joints through its real-time interface (a UR's
RTDE at 125 or 500 Hz, a Franka's FCI at 1 kHz), or the mini's own
encoders:

1. positions are quantised to the encoder's counts per revolution;
2. the velocity is, by ``velocity``:

   - ``"exact"``: the true velocity (ideal scenarios only);
   - ``"reported"``: what the sending controller reports — the backward
     difference of its quantised positions at the control rate, low-passed
     by a 2nd-order Butterworth filter (cut-off ``velocity_cutoff``), then
     sent along with the positions;
   - ``"differenced"``: estimated by the receiver from the delivered
     positions — the backward difference between deliveries, low-passed by
     the same kind of filter;

3. positions and velocities are sampled at the path's rate, delivered after
   its latency, and held in between (:class:`~.sampling.SampledChannel`).

The macro's own closed controller does not read this path: it keeps its
internal encoders.
"""

from __future__ import annotations

import math

import numpy as np
import scipy  # scipy.signal loads on first use (tests/test_public_api.py)

from .._validation import one_of, positive
from ..errors import InvalidParameter
from ..filters import StreamingSOS
from .sampling import SampledChannel

#: Where a path's velocity comes from.
VELOCITY_SOURCES = ("exact", "reported", "differenced")


class JointReadings:
    """Position and velocity readings of some joints through one data path.

    Args:
        n: number of joints.
        dt: control period [s].
        period: control steps between samples.
        latency: delivery delay [control steps].
        counts_per_rev: encoder counts per revolution; 0 for none.
        velocity: ``"exact"``, ``"reported"`` or ``"differenced"``.
        velocity_cutoff: cut-off of the velocity filter [Hz].
    """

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
        self.counts_per_rev = int(counts_per_rev)
        self.resolution = (
            2.0 * math.pi / self.counts_per_rev if self.counts_per_rev else 0.0
        )
        self.velocity_cutoff = positive(velocity_cutoff, "velocity_cutoff")
        if self.velocity != "exact" and self.velocity_cutoff >= 0.5 / self.dt:
            raise InvalidParameter(
                "velocity_cutoff",
                velocity_cutoff,
                f"must be below Nyquist ({0.5 / self.dt:g} Hz)",
            )
        self._channel = SampledChannel(period, latency)
        self.period, self.latency = self._channel.period, self._channel.latency
        if self.velocity != "exact":
            sos = scipy.signal.butter(
                2, self.velocity_cutoff, fs=1.0 / self.dt, output="sos"
            )
            self._filter = StreamingSOS(sos, self.n)
        self.reset()

    @property
    def exact(self) -> bool:
        """Whether the readings are the true joint state, on time, every step."""
        return (
            self.velocity == "exact"
            and self.counts_per_rev == 0
            and self.period == 1
            and self.latency == 0
        )

    @property
    def velocity_delay(self) -> float:
        r"""Low-frequency group delay of the velocity filter [s].

        A 2nd-order Butterworth low-pass delays slow signals by
        :math:`\sqrt{2}/\omega_a`, with the analog prototype's pre-warped
        cut-off :math:`\omega_a = (2/dt)\tan(\pi f_c\,dt)` of the digital
        filter; a backward difference adds half its interval (a control step
        when reported, the path's period when differenced). Zero for an
        exact velocity.
        """
        if self.velocity == "exact":
            return 0.0
        step = self.dt if self.velocity == "reported" else self.period * self.dt
        warped = 2.0 / self.dt * math.tan(math.pi * self.velocity_cutoff * self.dt)
        return math.sqrt(2.0) / warped + 0.5 * step

    @property
    def age(self) -> float:
        """Mean age of the delivered positions [s]: latency and half a hold."""
        return self._channel.age * self.dt

    def reset(self) -> None:
        """Forget the filters and the delivery queue."""
        self._channel.reset()
        self._q_prev: np.ndarray | None = None
        self._raw: np.ndarray | None = None

    def quantise(self, q: np.ndarray) -> np.ndarray:
        """Positions rounded to the nearest count [rad]."""
        if self.resolution == 0.0:
            return q
        return np.round(q / self.resolution) * self.resolution

    def read(
        self, step: int, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Readings at control step ``step`` of the true joints (q [rad], v [rad/s])."""
        q_count = self.quantise(q)
        if self.velocity == "reported":
            v_sent = self._differenced(q_count, v, self.dt)
        else:
            v_sent = v
        held = self._channel.read(step, lambda: np.concatenate((q_count, v_sent)))
        q_read, v_read = held[: self.n], held[self.n :]
        if self.velocity == "differenced":
            period_s = self.period * self.dt
            v_read = self._differenced(q_read, v_read, period_s, self._channel.fresh)
        return q_read, v_read

    def _differenced(
        self, q: np.ndarray, v_start: np.ndarray, interval: float, new: bool = True
    ) -> np.ndarray:
        """Low-passed backward difference of ``q`` over ``interval`` [s].

        Started at the true velocity ``v_start`` (the path was running before
        the run); a held difference between new samples.
        """
        if self._q_prev is None:
            self._raw = np.array(v_start, dtype=float)
            self._filter.reset(self._raw)
        elif new:
            self._raw = (q - self._q_prev) / interval
        if new:
            self._q_prev = q
        return self._filter.step(self._raw)

    def describe(self) -> dict:
        """The path as used: rate, latency, counts per revolution, velocity source."""
        return {
            "rate_hz": 1.0 / (self.period * self.dt),
            "latency_s": self.latency * self.dt,
            "counts_per_rev": self.counts_per_rev,
            "velocity_source": self.velocity,
            "velocity_cutoff_hz": None
            if self.velocity == "exact"
            else self.velocity_cutoff,
        }
