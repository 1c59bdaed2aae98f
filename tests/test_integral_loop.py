"""The integral-loop prediction (mmnn.analysis.integral_loop) against runs.

A single wide RBF unit (phi = 1) with sigma = 0 turns the paper's network into
a pure integral of e_v; :class:`IntegralLoop` predicts the resulting true
error from the coupling r(t). The checks, from the tightest:

- the no-decoupler run is reproduced from its own coupling (the discrete
  model is the loop the simulator runs);
- the single-unit run is reproduced from its *own* coupling;
- it is predicted from the *baseline* coupling within the effect of how r
  changes when the mini moves differently, quantified first;
- the continuous closed form agrees with the discrete loop for sinusoids;
- properties that can fail: attenuation and noise grow with k, the stable
  limit is where the spectral radius crosses 1, the phase-margin bound
  matches the discrete limit.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from mmnn.analysis import (
    IntegralLoop,
    effective_gain,
    integral_attenuation,
    lag_limited_gain,
    phase_margin,
    sensor_lag,
    stable_gain_limit,
)
from mmnn.errors import InvalidParameter
from mmnn.experiments import load_scenario, run_scenario
from mmnn.experiments.sweep import patched

KP, KD, LAM, Q, DT = 400.0, 40.0, 20.0, 20.0, 1e-3  # the paper's mini gains
#: Gamma = 1e4 times the mean phi^T phi of the default 3x3 grid on A (2.91).
K_EFF = 2.9e4
WINDOW = (3.0, 6.0)  # [s]
SINGLE_UNIT = {
    "decoupler.type": "rbf",
    "decoupler.rbf.centers": "grid",
    "decoupler.rbf.grid": [1, 1],
    "decoupler.rbf.width": 1.0e3,  # phi = exp(-|z|^2 / 2e6) = 1 - O(1e-6)
    "decoupler.rbf.sigma": 0.0,
    "decoupler.rbf.order": "update_then_use",
    "decoupler.rbf.adaptation_gain": K_EFF,
}
#: Largest relative change of the coupling's RMS per axis between the
#: no-decoupler run and the single-unit run, stated from a first measurement
#: (A: 0.4 %, B: 7 %; B's broadband macro motion reacts more to the mini).
COUPLING_CHANGE = {"paper_a": 0.01, "paper_b": 0.10}


def rms(x: np.ndarray) -> np.ndarray:
    """RMS per column."""
    return np.sqrt(np.mean(np.asarray(x) ** 2, axis=0))


def short(name: str, changes: dict):
    scenario = load_scenario(name)
    scenario = dataclasses.replace(scenario, duration=WINDOW[1], metrics_window=WINDOW)
    return patched(scenario, changes)


@pytest.fixture(scope="module", params=["paper_a", "paper_b"])
def single_unit(request):
    """A 6 s single-unit run (ideal sensors) with its no-decoupler twin."""
    scenario = short(request.param, SINGLE_UNIT)
    result = run_scenario(scenario)
    return request.param, scenario, result


def test_single_unit_is_one_constant_activation(single_unit):
    """With width 1e3 the one unit's activation is 1 to within 1e-5."""
    _, _, result = single_unit
    assert result.activations.shape[1] == 1
    assert_allclose(result.activations, 1.0, atol=1e-5)
    assert_allclose(effective_gain(K_EFF, result.activations), K_EFF, rtol=1e-5)


def test_no_decoupler_run_is_the_linear_loop_at_zero_gain(single_unit):
    """NN = 0: the sampled loop reproduces the baseline's RMS error to 1e-3.

    What it neglects is the variation of the task acceleration within a
    1 ms step, a sub-step lag of r; a pure lag leaves a stationary RMS
    unchanged, so the residue is second order, ~(omega dt)^2 < 1e-4.
    """
    _, scenario, result = single_unit
    base = result.baseline
    mask = base.log.window(*WINDOW)
    loop = IntegralLoop.from_scenario(scenario, 0.0)
    predicted = loop.simulate(base.coupling)
    assert_allclose(rms(predicted[mask]), rms(base.log.error[mask]), rtol=1e-3)


def test_single_unit_run_is_the_linear_loop_of_its_own_coupling(single_unit):
    """With phi = 1 and sigma = 0 the run is the integral loop of its own r.

    Same neglected terms as at zero gain; tolerance 1e-3 relative per axis.
    """
    _, scenario, result = single_unit
    mask = result.log.window(*WINDOW)
    loop = IntegralLoop.from_scenario(scenario, K_EFF)
    predicted = loop.simulate(result.coupling)
    assert_allclose(rms(predicted[mask]), rms(result.log.error[mask]), rtol=1e-3)


def test_single_unit_run_against_the_prediction_from_the_baseline(single_unit):
    """The prediction from the no-decoupler coupling, within r's own change.

    The prediction neglects that r changes when the mini moves differently
    (the macro reacts to the mini, eq. 5). First that change is quantified:
    its RMS relative to r's stays below ``COUPLING_CHANGE``. Since e = G r
    is linear, |RMS(G r_run) - RMS(G r_base)| <= RMS(G (r_run - r_base)),
    so the run's RMS error (= RMS(G r_run) to 1e-3, previous test) must lie
    within that bound, plus 1e-3, of the prediction; and the relative
    disagreement stays below the stated coupling change.
    """
    name, scenario, result = single_unit
    base = result.baseline
    mask = result.log.window(*WINDOW)
    change = rms((result.coupling - base.coupling)[mask]) / rms(base.coupling[mask])
    assert np.all(change < COUPLING_CHANGE[name])
    loop = IntegralLoop.from_scenario(scenario, K_EFF)
    predicted = rms(loop.simulate(base.coupling)[mask])
    effect = rms(loop.simulate(result.coupling - base.coupling)[mask])
    measured = rms(result.log.error[mask])
    assert np.all(np.abs(measured - predicted) <= effect + 1e-3 * predicted)
    assert np.all(np.abs(measured / predicted - 1.0) < COUPLING_CHANGE[name])


def test_prediction_with_latency_and_estimator_against_a_run():
    """The sensor part of the loop: 2 ms latency and the differentiator.

    A 6 s single-unit run on A with the realistic sensor's lag but no noise,
    at k = 1000 (half the lag-limited limit), against the loop driven by the
    run's own coupling. The latency line and the differentiator are modelled
    exactly (same discretisation as the sensor), so the neglected terms are
    those of the ideal case: 1e-3 relative per axis.
    """
    changes = {
        **SINGLE_UNIT,
        "decoupler.rbf.adaptation_gain": 1000.0,
        "sensor.end_point.latency_s": 0.002,
        "sensor.end_point.rate_hz": 1000.0,
        "sensor.end_point.velocity": "low_pass_differentiator",
    }
    scenario = short("paper_a", changes)
    result = run_scenario(scenario, baseline=False)
    mask = result.log.window(*WINDOW)
    loop = IntegralLoop.from_scenario(scenario, 1000.0)
    assert loop.latency == 2 and loop.velocity_cutoff == 30.0
    predicted = loop.simulate(result.coupling)
    assert_allclose(rms(predicted[mask]), rms(result.log.error[mask]), rtol=1e-3)


@pytest.mark.parametrize(
    ("gain", "frequency"),
    [(K_EFF, 0.5), (K_EFF, 1.0), (K_EFF, 2.0), (K_EFF, 5.0), (1e3, 0.5), (1e3, 2.0)],
)
def test_continuous_attenuation_matches_the_discrete_loop(gain, frequency):
    r"""Closed form |(s^2 + (Q + k dt)s + k)/(s(s+Q))| vs the simulated loop.

    A sinusoidal r is run through the discrete loop with and without the
    integral for 6 s; the ratio of the RMS over the last 2 s (whole periods,
    transients decayed) is the attenuation. It must equal the discrete
    frequency response to 1e-3, and the continuous formula to within the
    relative order of the zero-order-hold lag of the PD terms it neglects,
    (K_d + omega) dt / 2 (below the resonance sqrt(k)).
    """
    omega = 2.0 * math.pi * frequency
    t = np.arange(6000) * DT
    r = np.sin(omega * t)
    last = t >= 4.0
    loop = IntegralLoop(KP, KD, LAM, gain, DT)
    simulated = rms(loop.with_gain(0.0).simulate(r)[last]) / rms(loop.simulate(r)[last])
    assert_allclose(simulated, loop.attenuation(omega), rtol=1e-3)
    closed = integral_attenuation(omega, gain, Q, DT)
    assert_allclose(closed, simulated, rtol=(KD + omega) * DT / 2.0)


def test_attenuation_grows_with_the_gain():
    """More integral gain, more attenuation below crossover (and more noise)."""
    gains = np.geomspace(1e2, 1e5, 10)
    loop = IntegralLoop(KP, KD, LAM, 1.0, DT)
    omega = 2.0 * math.pi  # 1 Hz: experiment A
    attenuation = [float(loop.with_gain(k).attenuation(omega)) for k in gains]
    assert np.all(np.diff(attenuation) > 0.0)
    assert attenuation[0] > 1.0  # already k = 100 attenuates at 1 Hz
    # with the realistic sensor the noise passed to the true error grows with k
    lagged = IntegralLoop(KP, KD, LAM, 1.0, DT, latency=2, velocity_cutoff=30.0)
    noise = [lagged.with_gain(k).noise_gain() for k in (30.0, 100.0, 300.0, 1000.0)]
    assert np.all(np.diff(noise) > 0.0)


def test_stable_limit_is_where_the_spectral_radius_crosses_one():
    """Just below the limit the loop is stable, 1 % above it is not."""
    lagged = IntegralLoop(KP, KD, LAM, 1.0, DT, latency=2, velocity_cutoff=30.0)
    limit = stable_gain_limit(lagged, high=1e6)
    assert lagged.with_gain(0.99 * limit).spectral_radius() < 1.0
    assert lagged.with_gain(1.01 * limit).spectral_radius() > 1.0
    with pytest.raises(InvalidParameter):
        lagged.with_gain(1.01 * limit).noise_gain()


def test_phase_margin_bound_matches_the_discrete_limit():
    """k_max from pi/2 - atan(w/Q) - w tau = 0 vs the discrete loop: 10 %.

    The bound treats the whole of e_v as delayed by tau (the lambda e part
    is not delayed by the differentiator) and the inner PD loop as the ideal
    1/(s+Q), ignoring the lag inside it. Both errors grow with K_d tau; the
    stated 10 % holds while K_d tau < 0.45 (latency up to 3 ms with the 30 Hz
    differentiator: tau <= 11 ms). Beyond, the bound grows optimistic (13 ms:
    +10.5 %, 18 ms: +32 %) and the discrete limit is the one to use.
    """
    for latency in (0, 1, 2, 3):
        loop = IntegralLoop(KP, KD, LAM, 1.0, DT, latency=latency, velocity_cutoff=30)
        tau = sensor_lag(DT, latency, 30.0)
        assert KD * tau < 0.45
        bound, crossover = lag_limited_gain(Q, tau)
        assert_allclose(bound, stable_gain_limit(loop, high=1e6), rtol=0.10)
        margin, at = phase_margin(bound, Q, tau)
        assert_allclose([margin, at], [0.0, crossover], atol=1e-6)


def test_from_scenario_reads_the_sensor_and_rejects_a_slow_one():
    """The realistic files give L = 2 and the 30 Hz differentiator."""
    loop = IntegralLoop.from_scenario(load_scenario("paper_b_realistic"), 500.0)
    assert (loop.latency, loop.velocity_cutoff, loop.gain) == (2, 30.0, 500.0)
    assert (loop.kp, loop.kd, loop.lam, loop.dt) == (KP, KD, LAM, DT)
    with pytest.raises(InvalidParameter):
        IntegralLoop.from_scenario(load_scenario("paper_a_stress"), 100.0)
    with pytest.raises(InvalidParameter):
        IntegralLoop(KP, KD, LAM, 1.0, DT, latency=2)  # exact velocity, late
