"""Disturbance rejection vs frequency (:mod:`mmnn.experiments.frequency`).

Short runs of experiment A (2 s, metrics over the second half) at a low
and a high frequency. At 0.5 Hz the macro's motion is slow and smooth: both
the adaptive network and the oracle cancel the coupling it causes, so the
error is far below the no-decoupler error (at 1 Hz the paper's 20 s run
gives a factor of about 380); we require a factor of 20.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math

import pytest

from mmnn.cli import main
from mmnn.errors import InvalidParameter, ScenarioError
from mmnn.experiments import load_scenario
from mmnn.experiments.frequency import (
    DEFAULT_FREQUENCIES,
    FrequencySweep,
    frequency_sweep,
)

LOW, HIGH = 0.5, 5.0  # [Hz]


@pytest.fixture(scope="module")
def sweep() -> FrequencySweep:
    scenario = load_scenario("paper_a")
    cases = ("none", "rbf", "prediction_error", "oracle")
    return frequency_sweep(scenario, [LOW, HIGH], cases, duration=2.0, workers=1)


def test_default_frequencies_span_0p3_to_10_hz_log_spaced():
    """12 points, 0.3 to 10 Hz, constant ratio."""
    f = DEFAULT_FREQUENCIES
    assert len(f) == 12 and f[0] == 0.3 and f[-1] == 10.0
    ratios = [b / a for a, b in itertools.pairwise(f)]
    assert max(ratios) / min(ratios) == pytest.approx(1.0, abs=2e-3)  # rounding


def test_decouplers_attenuate_the_low_frequency_disturbance(sweep):
    """RMS(none)/RMS(case) > 20 at 0.5 Hz for the networks and the oracle."""
    assert sweep.frequencies == (LOW, HIGH)
    assert sweep.window == pytest.approx((1.0, 2.0))
    assert set(sweep.rms) == {"none", "rbf", "prediction_error", "oracle"}
    attenuation = sweep.attenuation
    assert set(attenuation) == {"rbf", "prediction_error", "oracle"}
    for case in ("rbf", "prediction_error", "oracle"):
        assert attenuation[case][0] > 20.0, attenuation
        assert attenuation[case][1] > 1.0, attenuation  # still helps at 5 Hz
        assert attenuation[case][0] == pytest.approx(
            sweep.rms["none"][0] / sweep.rms[case][0]
        )


def test_sweep_writes_json_and_csv(sweep, tmp_path):
    """The files hold the same numbers as the object."""
    paths = sweep.write(tmp_path)
    data = json.loads(paths["json"].read_text())
    assert data["frequencies_hz"] == [LOW, HIGH]
    assert data["attenuation"]["rbf"] == pytest.approx(list(sweep.attenuation["rbf"]))
    with paths["csv"].open() as f:
        rows = list(csv.DictReader(f))
    assert [float(r["frequency_hz"]) for r in rows] == [LOW, HIGH]
    assert float(rows[0]["attenuation_oracle"]) == pytest.approx(
        sweep.attenuation["oracle"][0], rel=1e-5
    )
    assert float(rows[1]["rms_none_m"]) == pytest.approx(sweep.rms["none"][1], rel=1e-6)
    assert "frequency [Hz]" in sweep.table()


def test_none_is_always_run_and_divergence_gives_nan():
    """Asking only for rbf still runs none; a diverged run's RMS is NaN."""
    scenario = dataclasses.replace(load_scenario("paper_a"), error_bound=1e-9)
    sweep = frequency_sweep(scenario, [1.0], ["rbf"], duration=0.2, workers=1)
    assert list(sweep.rms) == ["none", "rbf"]
    assert math.isnan(sweep.rms["none"][0]) and math.isnan(sweep.attenuation["rbf"][0])


def test_bad_requests_are_refused():
    """No sinusoid to sweep, bad frequencies, unknown cases."""
    with pytest.raises(ScenarioError, match="not a sinusoid"):
        frequency_sweep(load_scenario("paper_b"), [1.0])
    paper_a = load_scenario("paper_a")
    with pytest.raises(ScenarioError, match="no \\[\\[disturbance\\]\\] entry 3"):
        frequency_sweep(paper_a, [1.0], disturbance=3)
    with pytest.raises(InvalidParameter, match="frequencies"):
        frequency_sweep(paper_a, [0.0, 1.0])
    with pytest.raises(InvalidParameter, match="cases"):
        frequency_sweep(paper_a, [1.0], ["magic"])


def test_cli_writes_the_plot_and_tables(tmp_path, capsys):
    """``mmnn sweep-frequency`` writes CSV, JSON and attenuation.png."""
    out = tmp_path / "freq"
    argv = ["sweep-frequency", "paper_a", "--out", str(out), "--duration", "0.5"]
    argv += ["--frequencies", "1", "--cases", "rbf", "--workers", "1", "--no-progress"]
    assert main(argv) == 0
    for name in ("frequency_sweep.json", "frequency_sweep.csv", "attenuation.png"):
        assert (out / name).stat().st_size > 0
    assert "RMS(none)/RMS(case)" in capsys.readouterr().out
