"""A metrics window too short for its sinusoid (:mod:`mmnn.experiments.window`)."""

from __future__ import annotations

import pytest

from mmnn.cli import main
from mmnn.experiments.frequency import DEFAULT_FREQUENCIES
from mmnn.experiments.scenario import shipped_scenarios
from mmnn.experiments.window import short_window, sinusoid_frequencies
from mmnn.studies import load_study, parallel
from mmnn.studies.limits import warn_short_window
from mmnn.workflows import _run


def test_half_a_period_is_named_with_window_frequency_and_period():
    text = short_window((1.0, 2.0), [8.0, 0.5, 2.0])
    assert "1-2 s" in text and "0.5 Hz" in text and "period 2 s" in text


@pytest.mark.parametrize(
    ("window", "frequencies"),
    [((10.0, 20.0), [1.0]), ((10.0, 20.0), [0.3]), ((0.0, 1.0), []), ((0, 3), [1.0])],
)
def test_three_periods_or_no_sinusoid_pass(window, frequencies):
    assert short_window(window, frequencies) is None


def test_the_sweeps_defaults_do_not_warn_on_a_shipped_scenario():
    for scenario in shipped_scenarios():
        if sinusoid_frequencies(scenario):
            assert short_window(scenario.metrics_window, DEFAULT_FREQUENCIES) is None


def test_the_shipped_robustness_study_does_not_warn(caplog):
    assert warn_short_window(load_study("robustness")) is None
    assert not caplog.records


def _stderr_lines(capsys):
    return [line for line in capsys.readouterr().err.splitlines() if line.strip()]


def test_sweep_frequency_warns_once_before_any_run(tmp_path, capsys, monkeypatch):
    """`--frequencies 0.5 2 8 --duration 2`: one line, then (here) no run at all."""

    def no_run(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(parallel, "map_runs", no_run)
    argv = ["sweep-frequency", "paper_a", "--frequencies", "0.5", "2", "8"]
    code = main([*argv, "--duration", "2", "--out", str(tmp_path / "o")])
    lines = _stderr_lines(capsys)
    assert code == 130
    warnings = [line for line in lines if line.startswith("mmnn: WARNING:")]
    assert len(warnings) == 1 and lines[0] == warnings[0]
    assert "1-2 s" in warnings[0] and "0.5 Hz" in warnings[0] and "2 s" in warnings[0]
    assert not (tmp_path / "o").exists()


def test_run_warns_before_the_output_directory(tmp_path, capsys, monkeypatch):
    def no_run(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(_run, "run_scenario", no_run)
    code = main(["run", "paper_a", "--duration", "2", "--out", str(tmp_path / "o")])
    lines = _stderr_lines(capsys)
    assert code == 130 and lines[0].startswith("mmnn: WARNING: the metrics window 1-2")
    assert sum("WARNING" in line for line in lines) == 1


def test_a_studys_drawn_frequency_replaces_the_scenarios(tmp_path):
    """A 1 s window, the sinusoid drawn over 3-5 Hz: no warning (1 Hz is gone)."""
    text = """\
scenario = "paper_a"
[set]
"duration" = 1.0
"metrics_window" = [0.0, 1.0]
[random]
samples = 2
seed = 3
[random.draw]
"disturbance.0.frequency" = { uniform = [3.0, 5.0] }
"""
    path = tmp_path / "study.toml"
    path.write_text(text)
    assert warn_short_window(load_study(path)) is None
    path.write_text(text.replace("[3.0, 5.0]", "[0.5, 5.0]"))
    assert "0.5 Hz" in warn_short_window(load_study(path))
