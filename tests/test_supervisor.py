"""The default decoupler's supervisor: never worse than no correction."""

from __future__ import annotations

import numpy as np
import pytest

from mmnn.errors import SimulationDiverged
from mmnn.experiments import build_experiment, load_scenario
from mmnn.experiments.batch import run_experiments
from mmnn.experiments.runner import RunResult
from mmnn.experiments.sweep import patched
from mmnn.networks import Supervisor
from mmnn.networks.supervisor import describe
from mmnn.studies.run import window_metrics

#: A learning that runs away: a huge initial covariance and a memory of 20
#: ms make the least squares chase the sensor's noise (measured: without the
#: supervisor the run diverges at 1.01 s).
RUNAWAY = {
    "decoupler.type": "prediction_error",
    "decoupler.prediction_error.initial_covariance": 1e8,
    "decoupler.prediction_error.memory": 0.02,
}


def _runs(cases: list[dict], duration: float = 3.0):
    scenario = load_scenario("paper_a_realistic").with_duration(duration)
    scenario = scenario.replace(metrics_window=(duration / 2, duration))
    experiments = [build_experiment(patched(scenario, case)) for case in cases]
    return experiments, run_experiments(experiments, window=True)


def test_a_runaway_correction_is_backed_off_and_never_worse_than_none():
    """A runaway correction is backed off: never worse than none.

    Realistic A, 3 s: unsupervised the runaway learning diverges; supervised
    the correction is backed off before the divergence (measured at 0.93 s,
    the learning starts at 0.5 s) and the error over 1.5-3 s is within 2 % of
    no decoupler's (measured: 0.03 % above it).
    """
    cases = [
        {"decoupler.type": "none"},
        {**RUNAWAY, "decoupler.prediction_error.supervisor": False},
        RUNAWAY,
    ]
    experiments, outcomes = _runs(cases)
    none, unsupervised, supervised = outcomes
    assert isinstance(unsupervised, SimulationDiverged)
    assert not isinstance(supervised, SimulationDiverged)
    rms_none = window_metrics(experiments[0], none).rms_error_m
    rms = window_metrics(experiments[2], supervised).rms_error_m
    assert rms <= 1.02 * rms_none
    record = supervised.meta["supervisor"]
    first = record["actions"][0]
    assert first["action"].startswith("learned -> ")
    assert first["t"] < 1.2
    # what the runaway leaves, its size, or the coupling it makes grow
    assert first["reason"].startswith(
        ("residual coupling", "learned was", "the coupling grew")
    )
    assert record["backed_off_s"] + record["model_only_s"] > 1.0


def test_a_helpful_correction_is_left_alone():
    """A helpful correction is left alone.

    Realistic A, 3 s, the default as shipped: the supervisor applies none
    until its safety tests can judge (``safety_warm_up``, 50 ms), then never
    acts; the error over 1.5-3 s is the unsupervised run's within 1 %
    (measured: 0.1 %; what differs is the first 50 ms, whose transient
    decays).
    """
    scenario = load_scenario("paper_a_realistic").with_duration(3.0)
    scenario = scenario.replace(metrics_window=(1.5, 3.0))
    cases = [{}, {"decoupler.prediction_error.supervisor": False}]
    experiments = [build_experiment(patched(scenario, case)) for case in cases]
    supervised, unsupervised = run_experiments(experiments)
    assert supervised.meta["supervisor"]["actions"] == []
    assert supervised.meta["supervisor"]["backed_off_s"] == 0.0
    early = supervised.t < 0.05
    assert not supervised.arrays["correction"][early].any()
    assert np.abs(unsupervised.arrays["correction"][early]).max() > 0.1  # [m/s^2]
    rms = [
        window_metrics(e, o).rms_error_m
        for e, o in zip(experiments, (supervised, unsupervised), strict=True)
    ]
    assert rms[0] == pytest.approx(rms[1], rel=0.01)


def test_the_record_reaches_metrics_json():
    """metrics.json's dict holds the record.

    {"actions": [{"t", "action", "reason"}], "backed_off_s": s}, and the
    run's summary lines say when and why it acted.
    """
    from mmnn.experiments.runner import result_summary, run_scenario

    scenario = patched(
        load_scenario("paper_a_realistic").with_duration(1.5), RUNAWAY
    ).replace(metrics_window=(1.0, 1.5))
    result = run_scenario(scenario, baseline=False)
    assert isinstance(result, RunResult)
    record = result_summary(result)["supervisor"]
    assert set(record) >= {"actions", "backed_off_s"}
    for action in record["actions"]:
        assert set(action) == {"t", "action", "reason"}
    assert record["actions"], "the runaway correction must be acted on"
    lines = describe(record)
    assert lines[0].startswith(f"supervisor: acted {len(record['actions'])} time(s)")
    assert "learned -> " in lines[1]
    assert record["actions"][0]["reason"] in lines[1]
    assert describe({"actions": [], "backed_off_s": 0.0}) == []


@pytest.mark.parametrize(
    "bad",
    [
        {"window": 0.0},
        {"fast_factor": -1.0},
        {"recover": float("nan")},
        {"growth_factor": 0.0},
        {"growth_window": -1.0},
    ],
)
def test_bad_settings_are_refused(bad):
    from mmnn.errors import MmnnError

    with pytest.raises(MmnnError):
        Supervisor(400.0, 40.0, 1e-3, **bad)


def test_a_correction_that_drives_a_light_macro_is_backed_off_then_made_safe(
    tmp_path,
):
    """The growth test and the safe setting, on a light macro.

    A Blue Robotics Bravo 7 cell (the suite's ``bravo7_rtde_sine1``, its
    amplitude and posture given), 7 s. The learned correction (from 2.92 s)
    drives the macro's light wrist joints and the coupling grows under it,
    which the residual tests cannot see (they assume the coupling
    independent of the correction). Measured: unsupervised the run diverges
    at 3.7 s, and so it does supervised without the growth test
    (``growth_factor`` huge, 3.76 s). With the growth test and no safe
    setting (``safe_window = 0``) the correction is backed off 0.12 s after
    it was applied, for ``recover_max``, and the error over 3.5-7 s is 0.96x
    no decoupler's. With the safe setting (the default) the same back-off
    switches the acceleration's fit to 24 readings and restarts the
    learning; the learned correction is applied again 1 s later and the
    error is 0.42x no decoupler's (the learning starts again at 3.53 s, in
    the window; over 5-10 s of a 10 s run the cell reaches 55x). Each run alone
    gives the same numbers as in its batch, where one of them switched (the
    switched run's estimate uses 24 readings, the others' 16).
    """
    import mmnn

    out = tmp_path / "bravo7.toml"
    q0 = (1.0346, 2.0611, 1.4155, 1.6824, 1.1279, 0.6192)
    mmnn.cell(
        "bravo7_no_ee", "end_effector_ball", out, interface="rtde-e",
        disturbance="sine", frequency=1.0, amplitude=1.14, q0=q0, seed=20,
    )  # fmt: skip
    scenario = load_scenario(out).with_duration(7.0)
    scenario = scenario.replace(metrics_window=(3.5, 7.0))
    cases = [
        {"decoupler.type": "none"},
        {"decoupler.prediction_error.supervisor": False},
        {"decoupler.prediction_error.safe_window": 0},
        {},
    ]
    experiments = [build_experiment(patched(scenario, case)) for case in cases]
    none, unsupervised, unsafe, safe = run_experiments(experiments, window=True)
    assert isinstance(unsupervised, SimulationDiverged)
    rms_none = window_metrics(experiments[0], none).rms_error_m
    for outcome in (unsafe, safe):
        assert not isinstance(outcome, SimulationDiverged)
        grew = [
            a
            for a in outcome.meta["supervisor"]["actions"]
            if a["reason"].startswith("the coupling grew under")
        ]
        assert grew and grew[0]["action"].endswith("-> none")
    assert window_metrics(experiments[2], unsafe).rms_error_m <= 1.02 * rms_none
    assert unsafe.meta["supervisor"]["actions"][-1]["reason"].startswith(
        "the coupling grew under"
    )
    actions = safe.meta["supervisor"]["actions"]
    first = next(
        k for k, a in enumerate(actions) if a["reason"].startswith("the coupling")
    )
    switch = actions[first + 1]
    assert switch["action"].startswith("safe setting: ")
    assert "24 readings" in switch["action"]
    assert switch["t"] == actions[first]["t"]
    assert actions[first + 2]["action"] == "none -> learned"
    assert window_metrics(experiments[3], safe).rms_error_m <= 0.5 * rms_none
    # alone, each gives the same numbers as beside one that switched: the
    # unsupervised run learns and applies on after the switch (3.03 s) until
    # it diverges (3.7 s)
    for case, batched in zip(cases[1:], (unsupervised, unsafe, safe), strict=True):
        alone = run_experiments(
            [build_experiment(patched(scenario, case))], window=True
        )
        alone, batched = (
            getattr(alone[0], "log", alone[0]),
            getattr(batched, "log", batched),
        )
        for name, array in alone.arrays.items():
            np.testing.assert_array_equal(batched.arrays[name], array, err_msg=name)


def test_an_oversized_correction_is_named_and_made_safe(tmp_path):
    """so101 (a hobby arm's light wrist), 0.5 s: the effort test and the safe setting.

    The suite's ``so101_rtde_sine1``. Measured: at 0.14 s the learned
    correction is 93.9 m/s^2, more than 10 times the coupling's RMS (4.86
    m/s^2): it is backed off to none, the record says so in those terms,
    and the safe setting is taken at the same tick.
    """
    import mmnn

    out = tmp_path / "so101.toml"
    mmnn.cell(
        "so101", "gripper_frame_link", out, interface="rtde-e",
        disturbance="sine", frequency=1.0, seed=21,
    )  # fmt: skip
    scenario = load_scenario(out).with_duration(0.5)
    scenario = scenario.replace(metrics_window=(0.25, 0.5))
    outcome = run_experiments([build_experiment(scenario)], window=True)[0]
    assert not isinstance(outcome, SimulationDiverged)
    first, second = outcome.meta["supervisor"]["actions"][:2]
    assert first["action"] == "learned -> none"
    assert first["reason"].startswith("learned was ")
    assert "more than 10 times the coupling's RMS" in first["reason"]
    assert second["action"].startswith("safe setting: ")
    assert second["t"] == first["t"] < 0.3


#: A robustness study's cell (``mmnn/studies/robustness.toml``, sample 28 of
#: seed 2026, rounded): experiment A off its model, with payload and
#: friction. At the start of the shaking the coupling and what the model's
#: correction leaves are both the sensors' noise.
ROBUST_SAMPLE = {
    "seed": 66547,
    "sensor.end_point.noise_m": 17.5e-6,
    "sensor.end_point.latency_s": 0.004,
    "sensor.macro_joints.latency_s": 0.002,
    "plant.model_error.mass_factor.mini_link_1": 0.83,
    "plant.model_error.mass_factor.mini_link_2": 1.18,
    "plant.model_error.inertia_factor.mini_link_1": 0.94,
    "plant.model_error.inertia_factor.mini_link_2": 1.02,
    "plant.payload.mass": 0.27,
    "plant.friction.viscous.mini": 0.053,
    "plant.friction.coulomb.mini": 0.18,
    "disturbance.0.frequency": 1.6,
}


def test_noise_at_the_start_is_not_a_reason_to_back_off():
    """Before ``warm_up`` the supervisor does not judge "worse than none".

    On the robustness study's sample 28 the supervisor backed the learned
    correction off at 0.056 s, on residuals of 0.017 against 0.009 m/s^2
    (sensor noise: the shaking had just begun). The learning then ran for
    3.5 s without being applied and, applied, drove the macro: 0.69 times
    no decoupler's error over 5-10 s, where the unsupervised default reached
    50.6 times. Measured with the warm-up: no action, 51 times.
    """
    scenario = patched(load_scenario("paper_a_robust"), ROBUST_SAMPLE)
    scenario = scenario.with_duration(10.0).replace(metrics_window=(5.0, 10.0))
    cases = [{"decoupler.type": "none"}, {}]
    experiments = [build_experiment(patched(scenario, case)) for case in cases]
    none, supervised = run_experiments(experiments, window=True)
    rms_none, rms = (
        window_metrics(e, o).rms_error_m
        for e, o in zip(experiments, (none, supervised), strict=True)
    )
    actions = supervised.meta["supervisor"]["actions"]
    assert all(a["t"] >= 0.5 for a in actions), actions
    assert rms_none / rms > 10.0
