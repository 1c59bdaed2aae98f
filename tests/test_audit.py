"""The reliability audit's bad inputs (issue 26): one line each, before any work.

Each case is a command as a user types it. It must end with exactly one
non-empty stderr line, ``mmnn: error: ...`` naming the problem, exit 1 or 2,
no usage block and no traceback, and write nothing.
"""

from __future__ import annotations

import json
import shutil
import time

import pytest

from mmnn.cli import main
from mmnn.resources import urdf_dir


def _one_line(capsys, argv, code=(1, 2)) -> str:
    """Run ``mmnn ARGV``; its one stderr line (checked as the module says)."""
    try:
        returned = main(argv)
    except SystemExit as exit_:
        returned = exit_.code
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert returned in code, err
    assert len(lines) == 1, err
    assert lines[0].startswith("mmnn: error: "), err
    assert "Traceback" not in err and "usage:" not in err
    return lines[0]


def _scenario(tmp_path, text: str, name: str = "s.toml"):
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return str(path)


CASES = {
    "extends a number": (
        'extends = 5\nname = "x"\n',
        r"extends = 5: expected the name",
    ),
    "error_bound 1e300": (
        'extends = "paper_a"\nerror_bound = 1e300\n',
        r"error_bound: 1e\+300 m is past",
    ),
    "counts_per_rev 2": (
        'extends = "paper_a_realistic"\n[sensor.mini_joints]\ncounts_per_rev = 2\n',
        r"\[sensor.mini_joints\] counts_per_rev = 2",
    ),
    "counts_per_rev 15": (
        'extends = "paper_a_realistic"\n[sensor.macro_joints]\ncounts_per_rev = 15\n',
        r"\[sensor.macro_joints\] counts_per_rev = 15",
    ),
    "noise_m negative": (
        'extends = "paper_a_realistic"\n[sensor.end_point]\nnoise_m = -1.0\n',
        r"\[sensor.end_point\] noise_m = -1.0",
    ),
    "q beyond its limits": (
        'extends = "paper_a"\n[initial]\nq = [0.0, 6.0, -1.2]\n',
        r"\[initial\] q: joint 'mini_joint_1' at 6 is outside its limits",
    ),
    "a step after the end": (
        'extends = "paper_a"\n[[disturbance]]\ntype = "step"\n'
        'joints = ["macro_joint"]\namplitude = 1.0\nt_start = 50.0\n',
        r"t_start = 50 s: the step comes after the run's end",
    ),
    "filter_cutoff past Nyquist": (
        'extends = "paper_a_realistic"\n[decoupler.prediction_error]\n'
        "filter_cutoff = 600.0\n",
        r"filter_cutoff.*Nyquist",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_bad_scenario_is_one_line_before_any_run(tmp_path, capsys, case):
    text, message = CASES[case]
    out = tmp_path / "out"
    start = time.perf_counter()
    line = _one_line(capsys, ["run", _scenario(tmp_path, text), "--out", str(out)])
    assert time.perf_counter() - start < 10.0
    assert pytest.importorskip("re").search(message, line), line
    assert not out.exists() or not any(out.iterdir())


def test_an_extends_cycle_through_dot_dot_is_a_cycle(tmp_path, capsys):
    """``extends = "../s/self.toml"`` is the file itself: a cycle, named so."""
    path = _scenario(tmp_path, 'extends = "../s/self.toml"\n', "s/self.toml")
    line = _one_line(capsys, ["run", path, "--out", str(tmp_path / "o")])
    assert "extends: cycle through" in line and len(line) < 400


def test_a_zero_joint_axis_names_the_joint_and_the_axis(tmp_path, capsys):
    text = (urdf_dir() / "planar_macro_mini.urdf").read_text()
    head, sep, tail = text.partition('<joint name="mini_joint_1"')
    tail = tail.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>', 1)
    (tmp_path / "zero.urdf").write_text(head + sep + tail)
    scenario = _scenario(tmp_path, 'extends = "paper_a"\n[model]\nurdf = "zero.urdf"\n')
    line = _one_line(capsys, ["run", scenario, "--out", str(tmp_path / "o")])
    assert "'mini_joint_1'" in line and "axis" in line


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["compare", "A", "B", "--rtol", "-1"], "--rtol: -1 must be"),
        (["compare", "A", "B", "--rtol", "nan"], "--rtol: nan must be"),
        (["run"], "required: scenario"),
        (["paper", "--workers", "0"], "--workers"),
        (["run", "paper_a", "--fps", "0"], "--fps"),
    ],
)
def test_a_usage_error_is_one_line_without_the_usage_block(capsys, argv, message):
    assert message in _one_line(capsys, argv, code=(2,))


@pytest.fixture
def study_file(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(
        'scenario = "paper_a"\ndecouplers = ["none"]\n[set]\n"duration" = 0.3\n'
        '"metrics_window" = [0.1, 0.3]\n"disturbance.0.frequency" = 20.0\n'
    )
    return str(path)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--scheduler", "notaurl"], "--scheduler notaurl: expected"),
        (["--dashboard", "notanaddress"], "--dashboard notanaddress: expected"),
        (["--dashboard", "192.0.2.1:8787"], "cannot listen there"),
        (["--workers", "0"], "--workers: expected an integer >= 1"),
        (["--workers", "100000"], "--scheduler"),
    ],
)
def test_a_bad_study_option_is_one_line_before_the_cluster(
    tmp_path, capsys, study_file, options, message
):
    start = time.perf_counter()
    line = _one_line(
        capsys, ["study", study_file, "--out", str(tmp_path / "o"), *options]
    )
    assert message in line
    assert time.perf_counter() - start < 5.0
    assert not (tmp_path / "o").exists()


def test_a_study_past_the_limits_needs_force(tmp_path, capsys):
    path = tmp_path / "huge.toml"
    path.write_text(
        'scenario = "paper_a"\n[random]\nsamples = 1000000000\nseed = 1\n'
        '[random.draw]\n"seed" = { integers = [0, 1000] }\n'
    )
    line = _one_line(capsys, ["study", str(path), "--out", str(tmp_path / "o")])
    assert "--force" in line and "1,000,000,000 runs" in line


def test_a_diverging_twin_is_not_blamed_on_the_run(tmp_path, capsys):
    """The none twin diverges, the rbf run does not: exit 0, its files, no factor."""
    scenario = _scenario(
        tmp_path,
        'extends = "paper_a"\nerror_bound = 0.0003\n[decoupler]\ntype = "rbf"\n',
    )
    out = tmp_path / "out"
    code = main(
        ["run", scenario, "--duration", "1", "--out", str(out), "--no-progress"]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    said = [line for line in captured.out.splitlines() if "twin diverged" in line]
    assert len(said) == 1 and "the no-decoupler twin diverged at t = " in said[0]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["reduction_factor"] is None
    assert metrics["baseline_diverged"]["t"] > 0
    assert (out / "timeseries.npz").is_file()


# -- compare -------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper_dir(tmp_path_factory):
    """A small `mmnn paper` output: paper_a, none and rbf, 0.3 s."""
    import mmnn

    out = tmp_path_factory.mktemp("paper") / "P"
    mmnn.paper(
        out, duration=0.3, workers=1, scenarios=("paper_a",), cases=("none", "rbf")
    )
    return out


def test_compare_counts_numbers_and_finds_a_copy_identical(paper_dir, tmp_path, capsys):
    copy = tmp_path / "copy"
    shutil.copytree(paper_dir, copy)
    assert main(["compare", str(paper_dir), str(copy)]) == 0
    out = capsys.readouterr().out
    assert "compared 6 numbers" in out and "identical within tolerance" in out


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (
            lambda d: shutil.rmtree(d / "paper_a" / "rbf"),
            "paper_a/rbf/metrics.json is missing",
        ),
        (
            lambda d: (d / "paper_a" / "rbf" / "metrics.json").write_text("{}"),
            "paper_a/rbf/metrics.json has changed",
        ),
    ],
)
def test_compare_refuses_a_damaged_directory(
    paper_dir, tmp_path, capsys, damage, message
):
    """A deleted case folder or an edited metrics.json is no longer 'identical'."""
    copy = tmp_path / "copy"
    shutil.copytree(paper_dir, copy)
    damage(copy)
    line = _one_line(capsys, ["compare", str(paper_dir), str(copy)], code=(1,))
    assert message in line


# -- the "Also" list -----------------------------------------------------------


def test_an_impossible_fps_is_refused_before_the_run(tmp_path, capsys):
    """--fps 1e9 with --html: refused in the time of loading the model."""
    start = time.perf_counter()
    argv = ["run", "paper_a", "--duration", "3", "--fps", "1e9"]
    argv += ["--html", str(tmp_path / "a.html"), "--out", str(tmp_path / "o")]
    assert "--fps" in _one_line(capsys, argv)
    assert time.perf_counter() - start < 3.0
    assert not (tmp_path / "o").exists()


def test_a_missing_mesh_is_refused_before_the_run_with_html(tmp_path, capsys):
    text = (urdf_dir() / "planar_macro_mini.urdf").read_text()
    text = text.replace(
        '<geometry><cylinder radius="0.04" length="1.0"/></geometry>',
        '<geometry><mesh filename="missing_link.stl"/></geometry>',
        1,
    )
    (tmp_path / "mesh.urdf").write_text(text)
    scenario = _scenario(tmp_path, 'extends = "paper_a"\n[model]\nurdf = "mesh.urdf"\n')
    start = time.perf_counter()
    argv = ["run", scenario, "--duration", "3", "--out", str(tmp_path / "o")]
    line = _one_line(capsys, [*argv, "--html", str(tmp_path / "a.html")])
    assert "missing_link.stl" in line
    assert time.perf_counter() - start < 3.0


def test_html_inside_out_never_replaces_a_file_of_the_run(tmp_path, capsys):
    """--html D/error_norm.png or D/metrics.json: refused before the run."""
    out = tmp_path / "D"
    for name in ("metrics.json", "error_norm.png", "manifest.json"):
        argv = ["run", "paper_a", "--duration", "0.3", "--out", str(out)]
        line = _one_line(capsys, [*argv, "--html", str(out / name)])
        assert "--html" in line
    assert not out.exists()


def test_nan_in_a_timeseries_is_refused_by_view(tmp_path, capsys):
    from mmnn.simulation import SimulationLog

    out = tmp_path / "run"
    main(["run", "paper_a", "--duration", "0.3", "--out", str(out), "--quiet"])
    log = SimulationLog.load(out / "timeseries.npz")
    log.arrays["q"][5, 1] = float("nan")
    log.save(out / "timeseries.npz")
    capsys.readouterr()
    line = _one_line(capsys, ["view", str(out), "--html", str(tmp_path / "v.html")])
    assert "non-finite" in line and "t = 0.005 s" in line
    assert not (tmp_path / "v.html").exists()


def test_study_out_defaults_to_results_study_and_the_file_stem(
    tmp_path, monkeypatch, study_file
):
    from mmnn.studies import engine

    def stop(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(engine, "study_client", stop)
    code = main(["study", study_file, "--no-progress"])
    assert code == 130
    assert (tmp_path / "results" / "study" / "study").is_dir()


def test_the_correction_is_called_correction_not_nn(paper_dir):
    """Every decoupler's correction (DOB, TDE, ESO too) is headed "correction"."""
    from mmnn.experiments.tables import summary_markdown

    summary = json.loads((paper_dir / "summary.json").read_text())
    text = summary_markdown(summary)
    assert "RMS of the correction [m/s^2]" in text
    assert "NN" not in text
    assert "NN" not in (paper_dir / "summary.md").read_text()


@pytest.mark.parametrize("command", [["paper"], ["sweep-frequency", "paper_a"]])
def test_too_many_workers_are_refused_before_any_work(tmp_path, capsys, command):
    """--workers 500 on this machine: one line naming --scheduler, nothing run."""
    start = time.perf_counter()
    argv = [*command, "--workers", "500", "--out", str(tmp_path / "o")]
    assert "--scheduler" in _one_line(capsys, argv)
    assert time.perf_counter() - start < 5.0
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("kind", ["file", "loop"])
def test_a_bad_study_out_is_one_line_before_the_cluster(
    tmp_path, capsys, study_file, monkeypatch, kind
):
    from mmnn.studies import engine

    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(engine, "study_client", no_cluster)
    out = tmp_path / "o"
    if kind == "file":
        out.write_text("")
    else:
        out.symlink_to(tmp_path / "o")
    line = _one_line(capsys, ["study", study_file, "--out", str(out)])
    assert "--out" in line
