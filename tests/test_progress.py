"""``progress=`` (:mod:`mmnn.progress`): True, False, a tqdm bar or a callback.

Every public function that reports progress takes the same four values.
"""

from __future__ import annotations

import io

import pytest
from tqdm import tqdm

from mmnn.experiments import load_scenario, run_scenario
from mmnn.experiments.frequency import frequency_sweep
from mmnn.experiments.paper import run_paper
from mmnn.experiments.sweep import patched

SHORT = {"duration": 0.05, "metrics_window": [0.0, 0.05]}


@pytest.fixture(scope="module")
def scenario():
    return patched(load_scenario("paper_a"), SHORT)


def test_run_scenario_takes_a_callback_of_done_and_total(scenario):
    """Both runs' steps counted: the last call is (100, 100)."""
    calls = []
    run_scenario(scenario, progress=lambda done, total: calls.append((done, total)))
    assert calls[-1] == (100, 100)
    assert all(done <= total for done, total in calls)


def test_run_scenario_feeds_a_tqdm_bar_and_leaves_it_open(scenario):
    bar = tqdm(total=0, file=io.StringIO())
    run_scenario(scenario, progress=bar)
    assert bar.n == 100 and not bar.disable
    bar.update(1)  # still open: the caller closes it
    bar.close()


@pytest.mark.parametrize("progress", [True, False, None])
def test_run_scenario_takes_a_bool(scenario, capsys, progress):
    run_scenario(scenario, progress=progress)
    err = capsys.readouterr().err
    assert ("100/100" in err) == bool(progress)


def test_run_scenario_still_takes_a_factory(scenario):
    labels, steps = [], []

    def factory(label):
        labels.append(label)
        return lambda step, n_steps: steps.append((step, n_steps))

    run_scenario(scenario, progress=factory)
    assert len(labels) == 1 and steps[-1] == (100, 100)  # both runs


def test_run_paper_takes_a_tqdm_bar_and_a_callback(capsys):
    bar = tqdm(total=0, file=io.StringIO())
    kwargs = {"duration": 0.05, "scenarios": ("paper_a",), "cases": ("none",)}
    run_paper(progress=bar, **kwargs)
    assert bar.n == 1
    calls = []
    run_paper(progress=lambda done, total: calls.append((done, total)), **kwargs)
    assert calls[-1] == (1, 1)
    run_paper(progress=True, **kwargs)
    assert "1/1" in capsys.readouterr().err


def test_frequency_sweep_takes_a_tqdm_bar(scenario):
    bar = tqdm(total=0, file=io.StringIO())
    frequency_sweep(scenario, [1.0, 2.0], ("none",), workers=1, progress=bar)
    assert bar.n == 2


def test_a_bar_on_a_non_terminal_is_one_line_without_carriage_returns(scenario, capsys):
    """A stderr that is no terminal (CI, `2> log`): one final line, no redraws."""
    run_scenario(scenario, progress=True)
    err = capsys.readouterr().err
    assert "\r" not in err
    assert err.count("\n") == 1 and "100/100 steps in" in err


def test_an_interrupted_bar_on_a_non_terminal_leaves_no_line(scenario, capsys):
    """The error's own line says what happened; the bar adds none."""
    from mmnn.progress import progress_bar

    with pytest.raises(KeyboardInterrupt), progress_bar(True, 10, "run", "x") as bar:
        bar.runs(3, 10)
        raise KeyboardInterrupt
    assert capsys.readouterr().err == ""
