"""The command line as a user meets it.

Options checked before any work, complete outputs, a quiet mode, help that
shows defaults, one-line errors.
"""

from __future__ import annotations

import json
import time

import pytest

from mmnn.cli import build_parser, main
from mmnn.experiments import load_scenario
from mmnn.resources import scenario_dir


def run(capsys, *argv: str) -> tuple[int, str, str]:
    """``mmnn ARGV`` in this process: exit code, stdout, stderr."""
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize(
    ("make", "argv", "message"),
    [
        (
            lambda d: (d / "afile").write_text(""),
            ["--out", "{d}/afile"],
            "is a file, not a directory",
        ),
        (
            lambda d: (d / "afile").write_text(""),
            ["--out", "{d}/afile/sub"],
            "afile is a file",
        ),
        (
            lambda d: (d / "adir").mkdir(),
            ["--out", "{d}/out", "--html", "{d}/adir"],
            "--html",
        ),
    ],
)
def test_a_bad_output_is_refused_before_any_work(tmp_path, capsys, make, argv, message):
    """One line naming the option, exit 1, within the time of loading a model.

    A 20 s scenario takes seconds to simulate; the refusal comes first.
    """
    make(tmp_path)
    argv = [a.format(d=tmp_path) for a in argv]
    start = time.perf_counter()
    code, out, err = run(capsys, "run", "paper_a", *argv)
    assert time.perf_counter() - start < 2.0
    assert code == 1 and out == ""
    assert err.startswith("mmnn: error: ") and message in err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "argv",
    [["--fps", "0"], ["--magnify", "-3"], ["--duration", "-1"], ["--fps", "nan"]],
)
def test_a_bad_number_is_an_argument_error(tmp_path, capsys, argv):
    """The parser refuses it (exit 2) naming the option, before anything runs."""
    with pytest.raises(SystemExit) as info:
        main(["run", "paper_a", "--out", str(tmp_path / "o"), *argv])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {argv[0]}" in err
    assert not (tmp_path / "o").exists()


def test_a_second_run_replaces_the_first_as_a_whole(tmp_path, capsys):
    """Files the second run does not write (the twin, the animation) go.

    The first run writes the baseline's time series and an animation inside
    --out; the second, without a twin or animation, leaves neither behind,
    and its manifest lists exactly the files there.
    """
    out = tmp_path / "run"
    common = ["run", "paper_a", "--out", str(out), "--duration", "0.2", "--quiet"]
    assert run(capsys, *common, "--html", str(out / "anim.html"))[0] == 0
    first = json.loads((out / "manifest.json").read_text())["files"]
    assert {"baseline_timeseries.npz", "anim.html", "network.png"} <= set(first)
    assert run(capsys, *common, "--no-baseline")[0] == 0
    second = json.loads((out / "manifest.json").read_text())["files"]
    assert "baseline_timeseries.npz" not in second and "anim.html" not in second
    on_disk = {
        p.relative_to(out).as_posix()
        for p in out.rglob("*")
        if p.is_file() and p.name != "manifest.json"
    }
    assert on_disk == set(second)


def test_quiet_prints_nothing_and_still_writes(tmp_path, capsys):
    """--quiet: no bar, no lines; the results are on disk."""
    code, out, err = run(
        capsys,
        "run",
        "paper_a",
        "--out",
        str(tmp_path / "q"),
        "--duration",
        "0.2",
        "--quiet",
    )
    assert code == 0 and out == "" and err == ""
    assert (tmp_path / "q" / "metrics.json").is_file()


def test_the_progress_bar_counts_every_step_of_both_runs(tmp_path, capsys):
    """One bar for the command: the run's and its twin's steps."""
    code, _, err = run(
        capsys, "run", "paper_a", "--out", str(tmp_path / "p"), "--duration", "0.2"
    )
    assert code == 0
    assert "400/400" in err  # 200 steps with the network, 200 without


def test_run_help_shows_each_options_default(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "animation frame rate [1/s] (default: 30.0)" in text
    assert "(default: None)" not in text and "(default: False)" not in text


def test_scenarios_shows_each_scenarios_own_description(capsys):
    """Every shipped scenario, with its decoupler and its whole description."""
    code, out, _ = run(capsys, "scenarios")
    assert code == 0
    flat = " ".join(out.split())
    for path in scenario_dir().glob("*.toml"):
        scenario = load_scenario(path)
        assert f"{scenario.name} [decoupler: {scenario.decoupler.kind}," in flat
        assert " ".join(scenario.description.split()) in flat


def test_a_system_error_is_one_line(tmp_path, capsys, monkeypatch):
    """An OSError from the system (here: no space left) is one line, exit 1."""
    import mmnn.outputs

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device", str(tmp_path / "q"))

    monkeypatch.setattr(mmnn.outputs.tempfile, "mkdtemp", full)
    code, _, err = run(
        capsys, "run", "paper_a", "--out", str(tmp_path / "q"), "--duration", "0.2"
    )
    assert code == 1
    assert "No space left on device" in err and "Traceback" not in err


def test_mmnn_paper_on_two_workers_writes_what_one_worker_writes(tmp_path, monkeypatch):
    """The command's own path: a cluster started before the scenarios load.

    Two scenarios and three cases (the floor among them, which the cluster
    starts first): the same files, the same summary and the same PNGs.
    """
    import mmnn.experiments.paper as paper

    monkeypatch.setattr(paper, "PAPER_SCENARIOS", ("paper_a", "paper_b_realistic"))
    monkeypatch.setattr(paper, "PAPER_CASES", ("none", "rbf", "floor"))
    outs = {}
    for workers in (1, 2):
        outs[workers] = tmp_path / f"w{workers}"
        argv = ["paper", "--duration", "0.3", "--workers", str(workers), "--quiet"]
        assert main([*argv, "--out", str(outs[workers])]) == 0
    files = {
        w: sorted(p.relative_to(o) for p in o.rglob("*") if p.is_file())
        for w, o in outs.items()
    }
    assert files[1] == files[2]
    assert len([f for f in files[1] if f.name == "metrics.json"]) == 6
    for name in files[1]:
        if name.suffix == ".png" or name.name == "summary.json":
            assert (outs[1] / name).read_bytes() == (outs[2] / name).read_bytes(), name
