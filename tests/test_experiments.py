"""Scenarios, experiments and results (:mod:`mmnn.experiments`).

Shipped scenarios load into the settings their TOML declares; malformed
files raise ScenarioError naming the key; a short run of experiment A shows
the decoupler's benefit and writes results that read back identically.
Closed-loop runs are 2 s (the paper's are 20 s) with the metrics over the
second half.
"""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np
import pytest

from mmnn.decouplers import DEFAULT_DECOUPLER
from mmnn.disturbances import FilteredNoiseDisturbance, SinusoidalDisturbance
from mmnn.errors import ScenarioError, SimulationDiverged
from mmnn.experiments.build import build_disturbance, build_experiment, with_decoupler
from mmnn.experiments.runner import run_scenario
from mmnn.experiments.scenario import DisturbanceSettings, load_scenario
from mmnn.resources import scenario_dir
from mmnn.simulation import SimulationLog

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SHORT = {"duration": 2.0, "metrics_window": (1.0, 2.0)}  # [s]
METRICS_KEYS = {
    "rms_error_m",
    "max_error_m",
    "window_s",
    "macro_amplitude_rad",
    "weights_norm_max",
    "steps",
    "wall_time_s",
    "seed",
}

MINIMAL = """
name = "tiny"
duration = 0.05
metrics_window = [0.0, 0.05]

[initial]
q = [0.0, 0.6, -1.2]
"""


def write(tmp_path, text: str, name: str = "scenario.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def short(name: str, **changes):
    """A shipped scenario cut to 2 s (metrics over [1, 2) s)."""
    return dataclasses.replace(load_scenario(name), **{**SHORT, **changes})


# -- loading ------------------------------------------------------------


@pytest.mark.parametrize("name", ["paper_a", "paper_b"])
def test_shipped_scenarios_hold_what_their_toml_declares(name):
    """load_scenario gives the values of the TOML file, parsed independently."""
    path = scenario_dir() / f"{name}.toml"
    with path.open("rb") as handle:
        raw = tomllib.load(handle)
    scenario = load_scenario(name)
    assert scenario == load_scenario(path)
    assert scenario.name == raw["name"] == name
    assert (scenario.duration, scenario.dt, scenario.seed) == (
        raw["duration"],
        raw["dt"],
        raw["seed"],
    )
    assert scenario.metrics_window == tuple(raw["metrics_window"])
    assert scenario.initial.q == tuple(raw["initial"]["q"])
    mini = raw["mini_controller"]
    assert (scenario.mini_controller.kp, scenario.mini_controller.kd) == (
        mini["kp"],
        mini["kd"],
    )
    assert scenario.mini_controller.lam == mini["lam"]
    assert scenario.decoupler.type == raw["decoupler"]["type"]
    assert [d.type for d in scenario.disturbance] == [
        d["type"] for d in raw["disturbance"]
    ]


def test_experiment_a_builds_the_papers_loop(model):
    """paper_a: held end-point reference, 20 N m 1 Hz sinusoid on the macro."""
    experiment = build_experiment(load_scenario("paper_a"), model)
    np.testing.assert_array_equal(experiment.q0, [0.0, 0.6, -1.2])
    np.testing.assert_array_equal(experiment.v0, 0.0)
    x_r, xd_r, _ = experiment.simulator.controller.reference.evaluate(3.0)
    assert x_r.shape == xd_r.shape == (1, model.task_dim)  # one environment
    np.testing.assert_allclose(x_r[0], model.task_position(experiment.q0), rtol=1e-15)
    np.testing.assert_array_equal(xd_r, 0.0)
    (dist,) = experiment.simulator.disturbances
    assert isinstance(dist, SinusoidalDisturbance)
    np.testing.assert_allclose(dist.torque(0.25), [20.0, 0.0, 0.0], rtol=1e-15)


def test_experiment_b_noise_is_seeded_by_the_scenario(model):
    """paper_b's noise: RMS 14.1 N m over the run; the scenario seed sets it."""
    scenario = short("paper_b")
    dist = build_disturbance(scenario, model)
    assert isinstance(dist, FilteredNoiseDisturbance)
    assert dist.seed == scenario.seed
    torque = dist.sample(np.arange(2000) * scenario.dt)
    np.testing.assert_allclose(np.sqrt(np.mean(torque[:, 0] ** 2)), 14.1, rtol=1e-12)
    again = build_disturbance(scenario, model).samples
    other = build_disturbance(dataclasses.replace(scenario, seed=2), model).samples
    np.testing.assert_array_equal(dist.samples, again)
    assert not np.allclose(dist.samples, other)


def test_minimal_scenario_takes_the_defaults(tmp_path):
    """Only name and [initial] are required; the rest are the documented defaults."""
    scenario = load_scenario(write(tmp_path, MINIMAL))
    assert scenario.name == "tiny"
    assert scenario.dt == 0.001 and scenario.integrator == "rk4"
    assert scenario.decoupler.type is None  # not given: mmnn's default runs
    assert scenario.decoupler.kind == DEFAULT_DECOUPLER == "prediction_error"
    assert scenario.disturbance == ()


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        (
            MINIMAL + "[decoupler.rbf]\nadaptation_gian = 1.0\n",
            ["[decoupler.rbf] adaptation_gian", "unknown key", "adaptation_gain"],
        ),
        (
            MINIMAL + "[decoupler]\nadaptation_gain = 1.0\n",
            ["decoupler adaptation_gain", "unknown key", "[decoupler.rbf]"],
        ),
        (
            MINIMAL + "[decoupler.prediction_error]\nadaptation_gain = 1.0\n",
            ["[decoupler.prediction_error] adaptation_gain", "unknown key"],
        ),
        (MINIMAL + "colour = 'red'\n", ["colour", "unknown key"]),
        (
            MINIMAL.replace("duration = 0.05", 'duration = "long"'),
            ["duration", "expected a number", "'long'"],
        ),
        (
            MINIMAL + "[mini_controller]\ncondition_limit = true\n",
            ["mini_controller condition_limit", "expected a number"],
        ),
        (
            MINIMAL + "[[disturbance]]\nsample_rate = 1000.0\n",
            ["disturbance[0] type", "required key is missing"],
        ),
        (
            MINIMAL.replace("[initial]\nq = [0.0, 0.6, -1.2]\n", ""),
            ["initial", "required key is missing"],
        ),
        (MINIMAL.replace('name = "tiny"', ""), ["name", "required key is missing"]),
        (
            MINIMAL + "[decoupler]\ntype = 'magic'\n",
            [
                "[decoupler] type",
                "'magic'",
                "none, rbf, prediction_error, oracle, floor, dob, tde, eso, "
                "feedforward",
            ],
        ),
        (MINIMAL + "[model\n", ["not valid TOML"]),
    ],
    ids=[
        "unknown-key-in-table",
        "type-key-in-the-shared-table",
        "key-of-another-type",
        "unknown-top-level-key",
        "wrong-type",
        "bool-for-number",
        "missing-key-in-array-of-tables",
        "missing-table",
        "missing-name",
        "unknown-decoupler",
        "bad-toml",
    ],
)
def test_malformed_scenario_raises_scenario_error_naming_the_key(
    tmp_path, text, fragments
):
    """Typos, wrong types and missing keys raise ScenarioError naming them."""
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, text))
    for fragment in fragments:
        assert fragment in str(info.value)


def test_missing_scenario_lists_the_shipped_ones(tmp_path):
    """An unknown name raises ScenarioError listing paper_a and paper_b."""
    with pytest.raises(ScenarioError, match="paper_z") as err:
        load_scenario("paper_z")
    assert "paper_a" in str(err.value) and "paper_b" in str(err.value)


def test_unknown_decoupler_swap_raises_scenario_error():
    """with_decoupler accepts only registered types and names them when not."""
    with pytest.raises(ScenarioError, match="'adaptive'"):
        with_decoupler(load_scenario("paper_a"), "adaptive")


# -- a short run of experiment A ----------------------------------------


@pytest.fixture(scope="module")
def run_a(tmp_path_factory, model):
    """paper_a for 2 s with the RBF decoupler and its no-decoupler twin, written out."""
    out = tmp_path_factory.mktemp("paper_a")
    result = run_scenario(short("paper_a", seed=7), out_dir=out, model=model)
    return result, out


def test_decoupler_reduces_the_error_of_experiment_a(run_a):
    """Under the 1 Hz disturbance the RBF decoupler beats no decoupler >= 10x.

    The paper's claim is that the end-point "remains almost stationary"
    with the network and vibrates without it; an order of magnitude over
    the second half of a 2 s run is the stated factor. The macro is shaken
    alike in both runs (same amplitude to 10 %): the gain is the mini's.
    """
    result, _ = run_a
    assert result.baseline is not None
    assert result.baseline.metrics.rms_error_m > 0.0
    assert result.reduction > 10.0
    assert result.reduction == pytest.approx(
        result.baseline.metrics.rms_error_m / result.metrics.rms_error_m
    )
    amplitude, base = (
        result.metrics.macro_amplitude_rad,
        result.baseline.metrics.macro_amplitude_rad,
    )
    assert amplitude == pytest.approx(base, rel=0.1)


def test_metrics_are_the_windowed_error_of_the_log(run_a):
    """rms/max error and macro amplitude, recomputed from the logged arrays."""
    result, _ = run_a
    log = result.log
    window = (log.t >= 1.0 - 1e-9) & (log.t < 2.0 - 1e-9)
    assert window.sum() == 1000
    norm = np.linalg.norm(log.x_ref[window] - log.x[window], axis=1)
    assert result.metrics.rms_error_m == pytest.approx(
        np.sqrt(np.mean(norm**2)), rel=1e-12
    )
    assert result.metrics.max_error_m == pytest.approx(norm.max(), rel=1e-12)
    macro = log.q[window, 0]
    assert result.metrics.macro_amplitude_rad == pytest.approx(
        0.5 * (macro.max() - macro.min()), rel=1e-12
    )
    assert result.metrics.steps == 2000


def test_logged_coupling_closes_the_loop_identity(run_a, model):
    """Along the run, xdd = a_des + NN - coupling at every sampled step (1e-9).

    xdd from the logged plant acceleration (J a + Jdot v), a_des from the
    logged error, NN from the logged correction, the coupling from the
    result: eq. (17)'s accounting holds in the closed loop, not only at
    random states.
    """
    result, _ = run_a
    log, kp, kd = result.log, 400.0, 40.0
    for k in range(0, log.steps, 97):
        xdd = model.task_jacobian(log.q[k]) @ log.a[
            k
        ] + model.task_jacobian_dot_times_v(log.q[k], log.v[k])
        a_des = kd * (0.0 - log.xd[k]) + kp * (log.x_ref[k] - log.x[k])
        expected = a_des + log.correction[k] - result.coupling[k]
        scale = max(np.abs(xdd).max(), np.abs(result.coupling[k]).max(), 1e-6)
        np.testing.assert_allclose(xdd, expected, rtol=0, atol=1e-9 * scale)


def test_seed_is_recorded_in_the_metrics(run_a):
    """The scenario's seed (7 here, not the file's 1) is in metrics and the log."""
    result, out = run_a
    assert result.metrics.seed == 7
    assert result.log.meta["seed"] == 7
    assert json.loads((out / "metrics.json").read_text())["seed"] == 7


def test_run_writes_metrics_json_with_the_figures_of_merit(run_a):
    """metrics.json holds the documented keys, the baseline and the settings."""
    result, out = run_a
    metrics = json.loads((out / "metrics.json").read_text())
    assert METRICS_KEYS <= metrics.keys()
    assert metrics["window_s"] == [1.0, 2.0]
    assert metrics["steps"] == 2000
    assert metrics["rms_error_m"] == result.metrics.rms_error_m
    assert metrics["reduction_factor"] == pytest.approx(result.reduction)
    assert metrics["settings"]["duration"] == 2.0
    assert metrics["wall_time_s"] > 0.0


def test_timeseries_reads_back_identically(run_a):
    """timeseries.npz, read with SimulationLog.load, equals the run's log."""
    result, out = run_a
    back = SimulationLog.load(out / "timeseries.npz")
    log = result.log
    assert (back.dt, back.joint_names, back.n_macro, back.task_axes, back.steps) == (
        log.dt,
        log.joint_names,
        log.n_macro,
        log.task_axes,
        log.steps,
    )
    assert back.arrays.keys() == log.arrays.keys()
    for name in log.arrays:
        np.testing.assert_array_equal(back.arrays[name], log.arrays[name], err_msg=name)
    np.testing.assert_array_equal(back.weights, log.weights)
    np.testing.assert_array_equal(back.weights_t, log.weights_t)
    np.testing.assert_array_equal(back.q_final, log.q_final)
    np.testing.assert_array_equal(back.extra["coupling"], result.coupling)
    assert back.meta == log.meta
    baseline = SimulationLog.load(out / "baseline_timeseries.npz")
    np.testing.assert_array_equal(baseline.x, result.baseline.log.x)


def test_diverging_scenario_writes_the_partial_time_series(tmp_path, model):
    """A 1e6 N m step on the macro diverges; timeseries_partial.npz is kept.

    (50 000 times the paper's disturbance: the mini cannot follow and the
    error bound or the state blows.) The partial file reads back as the
    error's log; metrics.json records the divergence (the previous run's
    metrics and time series, written into the same directory before, are
    gone: nothing stale is left beside the partial log); the message points
    at the file.
    """
    run_scenario(short("paper_a"), out_dir=tmp_path, model=model, baseline=False)
    assert (tmp_path / "timeseries.npz").is_file()
    scenario = short(
        "paper_a",
        disturbance=(DisturbanceSettings(type="step", amplitude=1e6, t_start=0.1),),
    )
    with pytest.raises(SimulationDiverged) as info:
        run_scenario(scenario, out_dir=tmp_path, model=model)
    partial = tmp_path / "timeseries_partial.npz"
    assert partial.is_file()
    assert str(partial) in str(info.value)
    assert f"t = {info.value.t:.4f} s" in str(info.value)
    assert not (tmp_path / "timeseries.npz").exists()
    record = json.loads((tmp_path / "metrics.json").read_text())
    assert record["diverged"]["t"] == pytest.approx(info.value.t)
    assert "rms_error_m" not in record
    back = SimulationLog.load(partial)
    assert 100 <= back.steps == info.value.log.steps < 2000  # after the step at 0.1 s
    np.testing.assert_array_equal(back.q, info.value.log.q)
    assert np.all(np.isfinite(back.q))
    assert back.meta["diverged"]["t"] == pytest.approx(info.value.t)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "duration", "window", "target"),
    [("paper_a", 6.0, (3.0, 6.0), 100.0), ("paper_b", 8.0, (4.0, 8.0), 15.0)],
)
def test_default_network_meets_the_reproduction_targets(name, duration, window, target):
    """Default network settings: RMS(none)/RMS(rbf) >= 100 on A and >= 15 on B.

    Shortened seeded runs: A is periodic after its 1 s transient, so a 3-6 s
    window measures what the 10-20 s one does (`mmnn paper` reports 376x);
    B's noise is seeded, and its 4-8 s window has the same statistics as the
    full run's (37x). The targets are the issue's, with no margin taken off.
    """
    scenario = dataclasses.replace(
        load_scenario(name), duration=duration, metrics_window=window
    )
    assert scenario.decoupler.type == "rbf"
    assert run_scenario(scenario).reduction >= target


def test_a_diverged_case_is_a_result_of_the_paper_not_its_end(tmp_path):
    """With a 0.2 mm error bound the undecoupled A stops; the oracle does not.

    run_paper keeps going: the diverged case is recorded with its time and
    reason (summary.json, summary.md, summary.csv and its own metrics.json
    with the partial log), the other case's figures are as usual.
    """
    from mmnn.experiments.paper import paper_summary, run_paper, write_paper

    path = tmp_path / "tight.toml"
    text = (scenario_dir() / "paper_a.toml").read_text()
    path.write_text(
        text.replace("duration = 20.0 ", "duration = 2.0 ")
        .replace("metrics_window = [10.0, 20.0]", "metrics_window = [1.0, 2.0]")
        .replace('name = "paper_a"', 'name = "paper_a"\nerror_bound = 2e-4')
    )
    results = run_paper(scenarios=[path], cases=("none", "oracle"), workers=1)
    assert set(results.runs["paper_a"]) == {"oracle"}
    stopped = results.diverged["paper_a"]["none"]
    assert 0.0 < stopped.t < 2.0 and "exceeds the bound 0.0002 m" in stopped.reason
    summary = paper_summary(results)
    block = summary["scenarios"]["paper_a"]
    assert block["diverged"]["none"]["t"] == stopped.t
    assert block["cases"]["oracle"]["max_error_m"] < 2e-4  # it ran to the end
    paths = write_paper(results, tmp_path / "out")
    assert f"diverged at {stopped.t:.3g} s" in paths["summary_md"].read_text()
    csv_rows = paths["summary_csv"].read_text().splitlines()
    assert any(row.startswith("paper_a,A,ideal,none,") for row in csv_rows)
    record = json.loads(
        (tmp_path / "out" / "paper_a" / "none" / "metrics.json").read_text()
    )
    assert record["diverged"]["t"] == stopped.t
    assert (tmp_path / "out" / "paper_a" / "none" / "timeseries_partial.npz").is_file()
