"""Disturbance torques (:mod:`mmnn.disturbances`).

The noise disturbance is checked against its contract (exact RMS, seeded,
held between samples, band-limited as its Butterworth filter predicts).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal as scipy_signal

from mmnn.disturbances import (
    FilteredNoiseDisturbance,
    NoDisturbance,
    SinusoidalDisturbance,
    StepDisturbance,
    SumDisturbance,
)
from mmnn.errors import InvalidParameter, MmnnError

EPS = np.finfo(float).eps


# -- sinusoid, step, sum --------------------------------------------------------------


def test_sinusoid_is_a_sin_2pi_f_t_plus_phase():
    """The torque is A sin(2 pi f t + phi) on the chosen joint, zero elsewhere."""
    dist = SinusoidalDisturbance(3, [0], amplitude=20.0, frequency=1.0, phase=0.3)
    for t in np.linspace(0.0, 2.0, 17):
        expected = 20.0 * math.sin(2 * math.pi * t + 0.3)
        torque = dist.torque(float(t))
        assert torque[0] == pytest.approx(expected, rel=0, abs=8 * EPS * 20.0)
        np.testing.assert_array_equal(torque[1:], 0.0)


def test_sinusoid_vectorised_sample_equals_scalar_evaluation():
    """sample(times) row i equals torque(times[i]), per joint amplitude and phase.

    Vectorised and scalar sine may differ by an ulp: 4 eps * A.
    """
    dist = SinusoidalDisturbance(
        3, [0, 2], amplitude=[20.0, 5.0], frequency=2.5, phase=[0.0, 1.0]
    )
    times = np.arange(0, 1500) * 1e-3
    samples = dist.sample(times)
    assert samples.shape == (times.size, 3)
    rows = np.array([dist.torque(float(t)) for t in times])
    np.testing.assert_allclose(samples, rows, rtol=0, atol=4 * EPS * 20.0)
    np.testing.assert_array_equal(samples[:, 1], 0.0)


def test_step_jumps_at_t_start():
    """0 before t_start, the amplitude from t_start on; sample agrees."""
    dist = StepDisturbance(3, [1], amplitude=7.5, t_start=0.25)
    times = np.array([0.0, 0.2499, 0.25, 0.3, 10.0])
    expected = np.zeros((5, 3))
    expected[2:, 1] = 7.5
    np.testing.assert_array_equal(dist.sample(times), expected)
    np.testing.assert_array_equal([dist.torque(t) for t in times], expected)


def test_sum_is_the_sum_of_the_parts():
    """SumDisturbance (and +) adds the parts' torques; joints are their union."""
    sine = SinusoidalDisturbance(3, [0], 20.0, 1.0)
    step = StepDisturbance(3, [0, 2], [1.0, -2.0], t_start=0.1)
    total = sine + step
    assert isinstance(total, SumDisturbance)
    np.testing.assert_array_equal(total.joints, [0, 2])
    times = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(
        total.sample(times), sine.sample(times) + step.sample(times), rtol=0, atol=1e-14
    )
    for t in times[::10]:
        np.testing.assert_allclose(
            total.torque(t), sine.torque(t) + step.torque(t), rtol=0, atol=1e-14
        )


def test_no_disturbance_is_zero():
    """NoDisturbance gives zeros of the right shape."""
    dist = NoDisturbance(3)
    np.testing.assert_array_equal(dist.sample(np.arange(4) * 0.1), np.zeros((4, 3)))
    np.testing.assert_array_equal(dist.torque(1.0), np.zeros(3))


@pytest.mark.parametrize(
    "build",
    [
        lambda: SinusoidalDisturbance(3, [3], 1.0, 1.0),
        lambda: SinusoidalDisturbance(3, [], 1.0, 1.0),
        lambda: SinusoidalDisturbance(3, [0], -1.0, 1.0),
        lambda: SinusoidalDisturbance(3, [0], 1.0, 0.0),
        lambda: SumDisturbance([]),
        lambda: SumDisturbance([NoDisturbance(3), NoDisturbance(2)]),
        lambda: FilteredNoiseDisturbance(3, [0], 0.0, 1.0, seed=0),
        lambda: FilteredNoiseDisturbance(3, [0], 1.0, 1.0, seed=0, cutoff=600.0),
    ],
    ids=[
        "joint-out-of-range",
        "no-joint",
        "negative-amplitude",
        "zero-frequency",
        "empty-sum",
        "sum-of-different-sizes",
        "zero-rms",
        "cutoff-above-nyquist",
    ],
)
def test_invalid_settings_raise_invalid_parameter(build):
    """Inconsistent settings raise InvalidParameter in the constructor."""
    with pytest.raises(InvalidParameter):
        build()


def test_negative_warmup_raises_invalid_parameter():
    """A negative warmup (a settling time) must raise InvalidParameter."""
    with pytest.raises(InvalidParameter, match="warmup"):
        FilteredNoiseDisturbance(1, [0], 1.0, duration=2.0, seed=0, warmup=-0.5)


def test_non_integer_filter_order_raises_invalid_parameter():
    """A non-integer filter order is rejected with InvalidParameter."""
    with pytest.raises(InvalidParameter, match="order"):
        FilteredNoiseDisturbance(1, [0], 1.0, duration=1.0, seed=0, order=2.5)


def test_non_finite_step_amplitude_raises():
    """A NaN amplitude is rejected at construction with an MmnnError."""
    with pytest.raises(MmnnError):
        StepDisturbance(3, [0], amplitude=float("nan"))


# -- filtered noise (experiment B) --------------------------------------------------


def noise(seed=1, rms=14.1, duration=20.0, **kwargs) -> FilteredNoiseDisturbance:
    return FilteredNoiseDisturbance(3, [0], rms, duration, seed=seed, **kwargs)


def test_filtered_noise_rms_is_exactly_the_target():
    """Each joint's samples have RMS exactly the target over the run (1e-12)."""
    dist = FilteredNoiseDisturbance(3, [0, 2], [14.1, 3.0], duration=5.0, seed=3)
    assert dist.samples.shape == (5000, 2)
    rms = np.sqrt(np.mean(dist.samples**2, axis=0))
    np.testing.assert_allclose(rms, [14.1, 3.0], rtol=1e-12)
    # what the simulator sees: one sample per 1 ms control step
    held = dist.sample(np.arange(5000) * 1e-3)
    np.testing.assert_allclose(np.sqrt(np.mean(held[:, 0] ** 2)), 14.1, rtol=1e-12)


def test_filtered_noise_is_seeded():
    """Same seed, same samples; another seed, other samples; joints independent."""
    a, b, c = (
        noise(seed=7, duration=2.0),
        noise(seed=7, duration=2.0),
        noise(seed=8, duration=2.0),
    )
    np.testing.assert_array_equal(a.samples, b.samples)
    assert not np.allclose(a.samples, c.samples)
    two = FilteredNoiseDisturbance(2, [0, 1], 1.0, 2.0, seed=7)
    assert not np.allclose(two.samples[:, 0], two.samples[:, 1])


def test_filtered_noise_is_held_between_samples():
    """Between k/fs and (k+1)/fs the torque is sample k; past the end, the last."""
    dist = noise(duration=0.5)
    fs = dist.sample_rate
    for k in (0, 1, 17, 250, 499):
        for fraction in (0.0, 0.25, 0.5, 0.999):
            torque = dist.torque((k + fraction) / fs)
            assert torque[0] == dist.samples[k, 0]
            np.testing.assert_array_equal(torque[1:], 0.0)
    assert dist.torque(10.0)[0] == dist.samples[-1, 0]


def test_filtered_noise_power_lies_below_twice_the_cutoff():
    """The noise spectrum follows |H|^2: >90 % of its power is below 2 fc.

    For white noise through the 2nd-order Butterworth at 5 Hz the expected
    fraction of power below 10 Hz is the integral of |H|^2, ~0.964 (for the
    analog prototype 1 - int_2^inf dx/(1+x^4) / (pi/(2 sqrt 2))). The
    periodogram of 20 s (20000 samples, 0.05 Hz bins) estimates the power
    above 10 Hz from ~100 effective chi^2(2) bins, a ~10 % relative error
    on a ~3.6 % share, i.e. +-0.004 on the fraction: the measured fraction
    must be within 0.02 (5 sigma) of the theoretical one, and above 0.9.
    """
    dist = noise(seed=11, duration=20.0)
    x = dist.samples[:, 0]
    power = np.abs(np.fft.rfft(x)) ** 2
    freqs = np.fft.rfftfreq(x.size, d=1.0 / dist.sample_rate)
    measured = power[freqs < 2 * dist.cutoff].sum() / power.sum()
    grid = np.linspace(0.0, dist.sample_rate / 2, 200001)
    sos = scipy_signal.butter(2, dist.cutoff, fs=dist.sample_rate, output="sos")
    _, h = scipy_signal.sosfreqz(sos, worN=grid, fs=dist.sample_rate)
    density = np.abs(h) ** 2
    theory = density[grid < 2 * dist.cutoff].sum() / density.sum()
    assert theory == pytest.approx(0.964, abs=0.003)
    assert measured > 0.9
    assert abs(measured - theory) < 0.02
