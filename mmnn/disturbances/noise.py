"""Filtered random disturbance torque (the paper's experiment B)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import scipy  # scipy.signal loads on first use (tests/test_public_api.py)

from .._validation import check_allocation, non_negative, positive
from .._validation import seed as valid_seed
from ..errors import InvalidParameter
from .base import Disturbance


class FilteredNoiseDisturbance(Disturbance):
    """Band-limited random torque, scaled to a given RMS, seeded.

    Zero-mean Gaussian white noise is sampled at ``sample_rate``, passed
    through a Butterworth low-pass of ``order`` at ``cutoff`` (after a
    ``warmup`` discarded to remove the filter's start transient), and each
    joint's sequence is scaled so that its RMS over ``duration`` is exactly
    ``rms``. Between samples the torque is held (zero-order hold).

    Experiment B: 1 kHz, 2nd order, 5 Hz, RMS 14.1 N m (the RMS of A).

    Args:
        arm: the arm, or the torque vector size (see :class:`Disturbance`).
        joints: joints it acts on, names or indices (independent noise per
            joint).
        rms: target RMS per joint [N m] (scalar broadcasts).
        duration: length of the sequence [s]; later times hold the last sample.
        seed: seed of the noise generator (recorded with results).
        cutoff: low-pass cut-off [Hz].
        order: Butterworth order.
        sample_rate: noise sample rate [Hz].
        warmup: filter settling time discarded before t = 0 [s].
    """

    def __init__(
        self,
        arm,
        joints: Sequence[int | str] | None,
        rms,
        duration: float,
        seed: int,
        cutoff: float = 5.0,
        order: int = 2,
        sample_rate: float = 1000.0,
        warmup: float = 2.0,
    ):
        super().__init__(arm, joints)
        self.rms = self._per_joint(rms, "rms")
        for r in self.rms:
            positive(r, "rms")
        self.duration = positive(duration, "duration")
        self.seed = valid_seed(seed, "seed")
        self.cutoff = positive(cutoff, "cutoff")
        self.bandwidth_hz = self.cutoff
        if isinstance(order, bool) or int(order) != order or order < 1:
            raise InvalidParameter("order", order, "must be an integer >= 1")
        self.order = int(order)
        self.sample_rate = positive(sample_rate, "sample_rate")
        self.warmup = non_negative(warmup, "warmup")
        n = max(math.ceil(self.duration * self.sample_rate - 1e-9), 1)
        n_warm = math.ceil(self.warmup * self.sample_rate)
        check_allocation(
            16.0 * self.joints.size * (n_warm + n),
            "duration",
            self.duration,
            f"filtered noise of {n_warm + n} samples per joint",
        )
        if not self.cutoff < 0.5 * self.sample_rate:
            raise InvalidParameter(
                "cutoff",
                self.cutoff,
                f"must be below Nyquist ({0.5 * self.sample_rate} Hz)",
            )
        sos = scipy.signal.butter(
            self.order, self.cutoff, fs=self.sample_rate, output="sos"
        )
        rng = np.random.default_rng(self.seed)
        white = rng.standard_normal((self.joints.size, n_warm + n))
        samples = np.empty((n, self.joints.size))
        filtered = scipy.signal.sosfilt(sos, white, axis=1)[:, n_warm:]
        for k in range(self.joints.size):
            samples[:, k] = filtered[k] * (
                self.rms[k] / np.sqrt(np.mean(filtered[k] ** 2))
            )
        self.samples = samples  # (n, len(joints)) [N m]

    def signal(self, t: float) -> np.ndarray:
        """Held sample at ``t`` [N m]."""
        return self.signals(np.array([t]))[0]

    def signals(self, times: np.ndarray) -> np.ndarray:
        """Held samples at many times, (len(times), len(joints)) [N m]."""
        index = np.floor(np.asarray(times, dtype=float) * self.sample_rate + 1e-9)
        index = np.clip(index.astype(int), 0, self.samples.shape[0] - 1)
        return self.samples[index]
