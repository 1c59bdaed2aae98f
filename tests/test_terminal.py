"""What a command prints: ``mmnn paper``'s headline, warnings, the compile notice.

``mmnn paper`` prints experiments A and B under realistic sensors (the
default, the best alternative, the floor), where the rest is and its time:
at most 15 lines of at most 100 characters; ``--tables`` prints every
table. A kind of warning is one line per command; a first run says, in
one line, that the kernels compile.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import subprocess
import sys
import textwrap
import warnings

import pytest

from mmnn import terminal
from mmnn.cli import main
from mmnn.decouplers import DEFAULT_DECOUPLER
from mmnn.experiments.tables import best_alternative

#: A small ``mmnn paper``: both realistic scenarios, one whose TDE diverges
#: (at 0.21 s) and one whose default's supervisor acts (at 0.9 s).
SCENARIOS = (
    "paper_a_realistic",
    "paper_b_realistic",
    "paper_a_flexible",
    "paper_b_stress",
)
CASES = ("none", "prediction_error", "dob", "tde", "floor")


def _paper(out, *flags: str) -> tuple[int, str, str]:
    """``mmnn paper`` on :data:`SCENARIOS` here: code, stdout, stderr (no tty)."""
    import mmnn.experiments.paper as paper

    stdout, stderr = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(paper, "PAPER_SCENARIOS", SCENARIOS)
        patch.setattr(paper, "PAPER_CASES", CASES)
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            argv = ["paper", "--duration", "1", "--workers", "1", "--out", str(out)]
            code = main([*argv, *flags])
    return code, stdout.getvalue(), stderr.getvalue()


@pytest.fixture(scope="module")
def headline(tmp_path_factory):
    """The default output of the small paper, and its summary."""
    out = tmp_path_factory.mktemp("paper") / "out"
    code, stdout, stderr = _paper(out)
    assert code == 0, stderr
    return stdout, stderr, json.loads((out / "summary.json").read_text()), out


def test_paper_prints_at_most_15_lines_of_at_most_100_characters(headline):
    stdout, stderr, _, _ = headline
    lines = [line for line in (stdout + stderr).splitlines() if line.strip()]
    assert len(lines) <= 15, lines
    assert max(len(line) for line in lines) <= 100, lines
    assert "\r" not in stderr  # not a terminal: no redraws


def test_the_headline_is_a_and_b_realistic_default_best_alternative_floor(headline):
    """Each row's numbers are the summary's, as summary.md writes them."""
    stdout, _, summary, out = headline
    rows = {
        line.split()[0]: line for line in stdout.splitlines() if " realistic " in line
    }
    assert set(rows) == {"A", "B"}
    for experiment, row in rows.items():
        block = summary["scenarios"][f"paper_{experiment.lower()}_realistic"]
        alternative = best_alternative(block)
        assert alternative in ("dob", "tde")  # not none, the default or the floor
        for case in ("none", DEFAULT_DECOUPLER, alternative, "floor"):
            assert f"{block['cases'][case]['rms_error_m'] * 1e6:.3g}" in row, case
        assert f"{alternative} " in row
    assert f"{out / 'summary.md'}" in stdout and f"{out / 'index.html'}" in stdout
    assert stdout.splitlines()[-1].startswith("total ")


def test_the_supervisor_and_the_divergences_are_one_line_listed_in_summary_md(
    headline,
):
    stdout, _, _, out = headline
    notes = [line for line in stdout.splitlines() if line.startswith("notes")]
    assert len(notes) == 1
    assert "1 of 20 runs diverged (tde)" in notes[0]
    assert "supervisor acted in" in notes[0]
    text = (out / "summary.md").read_text()
    assert "paper_a_flexible (tde) diverged at" in text
    assert "paper_b_stress (prediction_error): acted" in text


def test_tables_prints_every_table_of_summary_md(tmp_path):
    code, stdout, _ = _paper(tmp_path / "out", "--tables")
    assert code == 0
    tables = (tmp_path / "out" / "summary.md").read_text().split("**Notes**")[0]
    rows = [line for line in tables.splitlines() if line.startswith("|")]
    assert len(rows) > 20
    printed = stdout.splitlines()
    for line in rows:
        assert line in printed, line


def _command(argv, work) -> tuple[int, list[str]]:
    """``mmnn ARGV`` here, with ``work()`` as its workflow: code, stderr lines."""
    import mmnn.workflows as workflows

    class Done:
        def summary_lines(self, tables=False):
            return []

    def fake(*args, **kwargs):
        work()
        return Done()

    stderr = io.StringIO()
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(workflows, "paper", fake, raising=False)
        with contextlib.redirect_stderr(stderr):
            code = main(argv)
    return code, [line for line in stderr.getvalue().splitlines() if line.strip()]


def test_each_kind_of_warning_is_one_line_per_command():
    """Five window warnings, three numpy warnings: two lines, all kept."""
    import numpy as np

    kept = []

    def work():
        log = logging.getLogger("mmnn.experiments.window")
        for i in range(5):
            log.warning("%s", f"the metrics window of run {i} is short")
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            for _ in range(3):
                np.log(np.zeros(1))  # RuntimeWarning: divide by zero, one place
        kept.extend(terminal.active_digest().details())

    code, lines = _command(["paper", "--out", "unused"], work)
    assert code == 0
    assert lines == [
        "mmnn: WARNING: the metrics window of run 0 is short",
        lines[1],
    ]
    assert lines[1].startswith("mmnn: WARNING: RuntimeWarning: divide by zero")
    assert kept[0].endswith("(5 times)") and "run 4 is short" in "\n".join(kept)
    assert any("(3 times)" in line for line in kept)


def test_the_command_leaves_logging_and_warnings_as_they_were():
    shown = warnings.showwarning
    handlers = logging.getLogger("mmnn").handlers[:]
    _command(["paper", "--out", "unused"], lambda: None)
    assert warnings.showwarning is shown
    assert logging.getLogger("mmnn").handlers == handlers


def test_a_study_bar_is_drawn_with_its_total_before_the_cluster_starts(
    tmp_path, monkeypatch
):
    """The callback hears ``(0, total)`` before the cluster is asked for."""
    import mmnn.studies.engine as engine
    from mmnn import study

    events = []
    start = engine.study_client

    def client(*args, **kwargs):
        events.append("cluster")
        return start(*args, **kwargs)

    monkeypatch.setattr(engine, "study_client", client)
    path = tmp_path / "s.toml"
    path.write_text(
        textwrap.dedent(
            """\
            scenario = "paper_a"
            decouplers = ["none"]
            [set]
            "duration" = 0.05
            "metrics_window" = [0.0, 0.05]
            [grid]
            "disturbance.0.frequency" = [1.0, 2.0]
            """
        )
    )
    study(
        path, tmp_path / "out", workers=1, progress=lambda d, t: events.append((d, t))
    )
    assert events[0] == (0, 2) and events[1] == "cluster", events
    assert events[-1] == (2, 2)


def test_map_runs_reports_its_total_before_the_first_run():
    from mmnn.studies.parallel import map_runs

    events = []
    map_runs(
        events.append, [1, 2], workers=1, progress=lambda d, t: events.append((d, t))
    )
    assert events == [(0, 2), 1, (1, 2), 2, (2, 2)]


_FRESH = textwrap.dedent(
    """
    import mmnn
    from mmnn import _jit
    print(len(_jit.KERNELS), len(_jit.uncached_kernels()))
    mmnn.Controller.from_scenario("paper_a")
    """
)


def _python(code: str, cache, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    return subprocess.run(
        [sys.executable, "-c", code, *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )


def test_a_new_cache_says_in_one_line_that_the_kernels_compile(tmp_path):
    """``Controller.from_scenario`` alone, no logging set up: the notice is seen."""
    done = _python(_FRESH, tmp_path / "cache")
    assert done.returncode == 0, done.stderr
    loaded, uncached = map(int, done.stdout.split())
    assert loaded > 20 and uncached == loaded
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("compiling kernels (about "), lines
    assert lines[0].endswith(" s, once per install)")
    assert list((tmp_path / "cache").rglob("*.nbi"))  # numba's cache is there


_PAPER = textwrap.dedent(
    """
    import sys
    from mmnn import terminal, workflows
    with terminal.command_output():
        workflows.paper(
            sys.argv[1], duration=0.1, workers=2, scenarios=("paper_a",),
            cases=("none", "rbf"),
        )
    """
)


@pytest.mark.slow
def test_the_compile_notice_is_one_line_on_a_first_paper_and_none_after(tmp_path):
    """Two workers compile; the client says so once; the second run is silent."""
    cache = tmp_path / "cache"
    first = _python(_PAPER, cache, str(tmp_path / "one"))
    assert first.returncode == 0, first.stderr
    notices = [line for line in first.stderr.splitlines() if "compiling" in line]
    assert len(notices) == 1, first.stderr
    assert notices[0].startswith("mmnn: compiling kernels (about ")
    second = _python(_PAPER, cache, str(tmp_path / "two"))
    assert second.returncode == 0, second.stderr
    assert "compiling" not in second.stderr


def test_a_local_workers_warning_is_one_line(capfd):
    """A run's warning on a worker: ``UserWarning: ... (where)``, no source line."""
    from mmnn.studies.parallel import map_runs

    map_runs(warnings.warn, ["careful now", "careful now"], workers=2)
    said = [line for line in capfd.readouterr().err.splitlines() if line.strip()]
    careful = [line for line in said if "careful now" in line]
    assert 1 <= len(careful) <= 2, said  # once per worker that ran one
    assert all(line.startswith("UserWarning: careful now (") for line in careful), said
    assert not [line for line in said if "warnings.warn" in line or "warn(" in line]


def test_the_headline_says_when_the_default_diverged(headline):
    import copy

    from mmnn.experiments.tables import headline_lines

    summary = copy.deepcopy(headline[2])
    block = summary["scenarios"]["paper_b_realistic"]
    del block["cases"][DEFAULT_DECOUPLER]
    block["diverged"][DEFAULT_DECOUPLER] = {"t": 0.25, "reason": "x", "state_t": 0.25}
    row = next(line for line in headline_lines(summary) if line.startswith("B "))
    assert "diverged at 0.25 s" in row
