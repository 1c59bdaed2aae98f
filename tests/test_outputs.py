"""Output directories (:mod:`mmnn.outputs`): complete files or none, no stale mix."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from mmnn.experiments import load_scenario, run_scenario
from mmnn.experiments.sweep import patched
from mmnn.outputs import (
    MANIFEST,
    OutputDirectory,
    OutputError,
    check_output_directory,
    check_output_file,
    sha256_of,
    write_atomic,
    write_text_atomic,
)


def test_a_committed_directory_lists_every_file_with_its_hash(tmp_path):
    """Staged files move into place; the manifest has their size and sha256."""
    with OutputDirectory(tmp_path / "out", settings={"a": 1}) as out:
        (out.staging / "one.txt").write_text("one")
        (out.staging / "sub").mkdir()
        (out.staging / "sub" / "two.txt").write_text("two")
    folder = tmp_path / "out"
    manifest = json.loads((folder / MANIFEST).read_text())
    assert set(manifest["files"]) == {"one.txt", "sub/two.txt"}
    for name, entry in manifest["files"].items():
        assert entry["sha256"] == sha256_of(folder / name)
        assert entry["size"] == (folder / name).stat().st_size
    assert manifest["settings_sha256"] and manifest["mmnn_version"]
    assert not [p for p in folder.iterdir() if p.name.startswith(".mmnn-staging")]


def test_files_the_next_run_does_not_write_are_removed_and_nothing_else(tmp_path):
    """Only files the previous manifest lists go; a user's own file stays."""
    folder = tmp_path / "out"
    with OutputDirectory(folder) as out:
        (out.staging / "kept.txt").write_text("1")
        (out.staging / "stale.txt").write_text("1")
    (folder / "mine.txt").write_text("not mmnn's")
    with OutputDirectory(folder) as out:
        (out.staging / "kept.txt").write_text("2")
    assert (folder / "kept.txt").read_text() == "2"
    assert not (folder / "stale.txt").exists()
    assert (folder / "mine.txt").read_text() == "not mmnn's"


def test_a_failed_command_leaves_the_previous_output_as_it_was(tmp_path):
    """An exception (or Ctrl-C) inside the block discards what was staged."""
    folder = tmp_path / "out"
    with OutputDirectory(folder) as out:
        (out.staging / "result.txt").write_text("old")
    before = (folder / MANIFEST).read_text()
    with pytest.raises(KeyboardInterrupt), OutputDirectory(folder) as out:
        (out.staging / "result.txt").write_text("new")
        (out.staging / "more.txt").write_text("new")
        raise KeyboardInterrupt
    assert (folder / "result.txt").read_text() == "old"
    assert not (folder / "more.txt").exists()
    assert (folder / MANIFEST).read_text() == before
    assert sorted(p.name for p in folder.iterdir()) == [MANIFEST, "result.txt"]


def test_an_interrupted_write_leaves_no_file(tmp_path):
    """write_atomic: a writer that fails leaves neither the file nor a temporary."""

    def failing(path):
        path.write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_atomic(tmp_path / "file.json", failing)
    assert list(tmp_path.iterdir()) == []


def test_output_paths_are_checked_before_any_work(tmp_path):
    """A file where a directory is wanted, a file as a parent, a directory as a file."""
    a_file = tmp_path / "file"
    a_file.write_text("x")
    with pytest.raises(OutputError, match="is a file"):
        check_output_directory(a_file)
    with pytest.raises(OutputError, match="is a file"):
        check_output_directory(a_file / "below")
    with pytest.raises(OutputError, match="is a directory"):
        check_output_file(tmp_path, "--html")
    assert check_output_directory(tmp_path / "new" / "dir") == tmp_path / "new" / "dir"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_an_unwritable_directory_is_refused(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="not writable"):
            check_output_directory(locked / "out")
    finally:
        locked.chmod(0o700)


def test_a_second_run_without_baseline_drops_the_first_ones_twin(tmp_path):
    """run_scenario into the same directory: baseline_timeseries.npz goes."""
    scenario = patched(
        load_scenario("paper_a"), {"duration": 0.3, "metrics_window": [0.1, 0.3]}
    )
    run_scenario(scenario, out_dir=tmp_path)
    assert (tmp_path / "baseline_timeseries.npz").is_file()
    run_scenario(scenario, out_dir=tmp_path, baseline=False)
    assert not (tmp_path / "baseline_timeseries.npz").exists()
    files = json.loads((tmp_path / MANIFEST).read_text())["files"]
    assert set(files) == {"metrics.json", "timeseries.npz"}


def _signal_mid_run(tmp_path, signum):
    """A 0.5 s `mmnn run` into ``run/``, then a 20 s one sent ``signum`` mid-run.

    Returns the output directory, the first run's files' digests, the
    stopped process and its stderr.
    """
    out = tmp_path / "run"
    command = [sys.executable, "-m", "mmnn", "run", "paper_a", "--out", str(out)]
    subprocess.run(
        [*command, "--duration", "0.5", "--no-progress"],
        check=True,
        capture_output=True,
    )
    before = {p.name: sha256_of(p) for p in out.iterdir() if p.is_file()}
    process = subprocess.Popen(
        [*command, "--duration", "20", "--no-progress"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 60.0
    while not any(p.name.startswith(".mmnn-staging") for p in out.iterdir()):
        assert time.monotonic() < deadline, "the run never started"
        time.sleep(0.05)
    time.sleep(0.5)  # inside the 20 s run
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    return out, before, process, stderr


def test_sigint_during_a_run_leaves_the_previous_output(tmp_path):
    """Ctrl-C in the middle of `mmnn run`: the previous run's files, unchanged."""
    out, before, process, stderr = _signal_mid_run(tmp_path, signal.SIGINT)
    assert process.returncode == 130
    assert b"Traceback" not in stderr and b"interrupted" in stderr
    after = {p.name: sha256_of(p) for p in out.iterdir() if p.is_file()}
    assert after == before
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_files_get_the_mode_open_would_give(tmp_path):
    """Not the temporary file's 0600: readable by others as umask allows."""
    import os
    import stat

    umask = os.umask(0)
    os.umask(umask)
    path = write_text_atomic(tmp_path / "metrics.json", "{}\n")
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


# -- the commit as a whole ---------------------------------------------------


def _tree(folder) -> dict[str, bytes]:
    """Every file under ``folder`` (hidden ones too) with its bytes."""
    return {
        p.relative_to(folder).as_posix(): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _old_output(folder) -> None:
    """A previous output of three files, and a file of the user's beside it."""
    with OutputDirectory(folder, settings={"run": "old"}) as out:
        (out.staging / "a.txt").write_text("old a")
        (out.staging / "sub").mkdir()
        (out.staging / "sub" / "b.txt").write_text("old b")
        (out.staging / "stale.txt").write_text("old only")
    (folder / "mine.txt").write_text("the user's")


def _new_output(folder) -> None:
    """The next output: a.txt and sub/b.txt again, two new files, no stale.txt."""
    last = ("summary.json",)
    with OutputDirectory(folder, settings={"run": "new"}, last=last) as out:
        (out.staging / "a.txt").write_text("new a")
        (out.staging / "sub").mkdir()
        (out.staging / "sub" / "b.txt").write_text("new b")
        (out.staging / "figures").mkdir()
        (out.staging / "figures" / "c.png").write_text("new c")
        (out.staging / "summary.json").write_text("{}")


NEW_FILES = {"a.txt", "sub/b.txt", "figures/c.png", "summary.json"}


def _counting_moves(monkeypatch, fail_at: int, fault):
    """os.rename and os.replace that raise ``fault`` at call ``fail_at`` (1-based)."""
    calls = [0]
    real = {"rename": os.rename, "replace": os.replace}

    def patched(kind):
        def move(source, target, *args, **kwargs):
            calls[0] += 1
            if calls[0] == fail_at:
                raise fault()
            return real[kind](source, target, *args, **kwargs)

        return move

    monkeypatch.setattr(os, "rename", patched("rename"))
    monkeypatch.setattr(os, "replace", patched("replace"))
    return calls


def _steps_of_a_commit(tmp_path, monkeypatch) -> int:
    folder = tmp_path / "count"
    _old_output(folder)
    with monkeypatch.context() as patch:
        calls = _counting_moves(patch, 0, KeyboardInterrupt)
        _new_output(folder)
    return calls[0]


@pytest.mark.parametrize(
    "fault", [KeyboardInterrupt, lambda: OSError(28, "No space left on device")]
)
def test_a_commit_interrupted_at_any_step_leaves_the_previous_output(
    tmp_path, monkeypatch, fault
):
    """A fault at rename k, for every k of the commit: the old files, whole.

    Every file of the previous output with its bytes (its manifest among
    them), the user's own file untouched (the same inode), nothing of the
    new output and no staging folder; past the last step, the new output
    whole.
    """
    steps = _steps_of_a_commit(tmp_path, monkeypatch)
    assert steps >= 5
    for k in range(1, steps + 1):
        folder = tmp_path / f"k{k}"
        _old_output(folder)
        before = _tree(folder)
        inode = (folder / "mine.txt").stat().st_ino
        with monkeypatch.context() as patch:
            _counting_moves(patch, k, fault)
            with pytest.raises((KeyboardInterrupt, OSError)):
                _new_output(folder)
        assert _tree(folder) == before, f"interrupted at step {k} of {steps}"
        assert (folder / "mine.txt").stat().st_ino == inode
    folder = tmp_path / "whole"
    _old_output(folder)
    _new_output(folder)
    files = _tree(folder)
    listed = set(json.loads(files.pop(MANIFEST))["files"])
    assert files.pop("mine.txt") == b"the user's"
    assert (
        set(files) == listed == {"a.txt", "sub/b.txt", "figures/c.png", "summary.json"}
    )
    assert files["a.txt"] == b"new a"


_KILL_AT_STEP = """
import os, shutil, sys
from pathlib import Path
from mmnn.outputs import OutputDirectory
folder, step = Path(sys.argv[1]), int(sys.argv[2])
calls = [0]
real = {"rename": os.rename, "replace": os.replace, "rmtree": shutil.rmtree}
def rmtree(path, *args, **kwargs):  # step 0: killed once the files are in place
    if step == 0 and ".mmnn-staging" in str(path):
        os._exit(9)
    real["rmtree"](path, *args, **kwargs)
shutil.rmtree = rmtree
def patched(kind):
    def move(source, target, *args, **kwargs):
        calls[0] += 1
        if calls[0] == step:
            os._exit(9)  # as SIGKILL: no cleanup of any kind
        return real[kind](source, target, *args, **kwargs)
    return move
os.rename, os.replace = patched("rename"), patched("replace")
with OutputDirectory(folder, settings={"run": "new"}, last=("summary.json",)) as out:
    (out.staging / "a.txt").write_text("new a")
    (out.staging / "sub").mkdir()
    (out.staging / "sub" / "b.txt").write_text("new b")
    (out.staging / "figures").mkdir()
    (out.staging / "figures" / "c.png").write_text("new c")
    (out.staging / "summary.json").write_text("{}")
"""


def test_a_commit_killed_midway_is_undone_by_the_next_command(tmp_path, monkeypatch):
    """A process killed at rename k of its commit; the next command restores.

    The killed commit leaves its journal; the next command writing to the
    directory puts the previous output back whole before it starts (or, past
    the commit point, keeps the new one whole), and leaves no staging folder.
    """
    steps = _steps_of_a_commit(tmp_path, monkeypatch)
    for k in range(steps + 1):
        folder = tmp_path / f"k{k}"
        _old_output(folder)
        before = _tree(folder)
        done = subprocess.run(
            [sys.executable, "-c", _KILL_AT_STEP, str(folder), str(k)],
            capture_output=True,
        )
        assert done.returncode == 9, done.stderr
        OutputDirectory(folder).__enter__().discard()  # the next command, failing
        after = _tree(folder)
        if k > 0:
            assert after == before, f"killed at step {k} of {steps}"
        else:  # killed after its commit point: the new output, whole
            listed = set(json.loads(after.pop(MANIFEST))["files"])
            assert after.pop("mine.txt") == b"the user's"
            assert set(after) == listed == NEW_FILES


def test_stale_staging_folders_go_unless_their_process_lives(tmp_path):
    """The next command removes the staging folders of processes that are gone."""
    folder = tmp_path / "out"
    folder.mkdir()
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        for pid in (gone.pid, alive.pid):
            staged = folder / f".mmnn-staging-{pid}-x1y2"
            staged.mkdir()
            (staged / "metrics.json").write_text("{}")
        with OutputDirectory(folder) as running:  # a live one of this process
            (running.staging / "a.txt").write_text("a")
            with OutputDirectory(folder) as out:
                (out.staging / "b.txt").write_text("b")
            names = sorted(p.name for p in folder.iterdir())
            assert f".mmnn-staging-{gone.pid}-x1y2" not in names
            assert f".mmnn-staging-{alive.pid}-x1y2" in names
            assert running.staging.is_dir()
    finally:
        alive.kill()
        alive.wait()


def test_sigterm_during_a_run_is_an_interrupt(tmp_path):
    """SIGTERM (`timeout`, a batch system): exit 143, one line, no staging folder."""
    out, before, process, stderr = _signal_mid_run(tmp_path, signal.SIGTERM)
    lines = [line for line in stderr.decode().splitlines() if line.strip()]
    assert process.returncode == 143, stderr
    assert len(lines) == 1 and lines[0].startswith("mmnn: terminated"), lines
    assert "previous files" in lines[0]
    assert {p.name: sha256_of(p) for p in out.iterdir() if p.is_file()} == before
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_paper_stops_its_workers_before_it_discards(tmp_path, monkeypatch):
    """Ctrl-C in `mmnn paper`: the cluster closes while the staging folder lives.

    So no worker writes into a staging folder after it is removed (a worker
    finishing a run writes its files there).
    """
    import contextlib

    from mmnn.studies import cluster
    from mmnn.workflows import _paper

    out = tmp_path / "paper"
    seen = {}

    @contextlib.contextmanager
    def client(*args, **kwargs):
        try:
            yield object()
        finally:
            seen["staging at close"] = [
                p.name for p in out.iterdir() if p.name.startswith(".mmnn-staging")
            ]

    def interrupted(**kwargs):
        (kwargs["out_dir"] / "late.txt").write_text("a worker's file")
        raise KeyboardInterrupt

    monkeypatch.setattr(cluster, "study_client", client)
    monkeypatch.setattr(_paper, "run_paper", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _paper.paper(out, workers=2, scenarios=("paper_a",))
    assert len(seen["staging at close"]) == 1
    assert not out.exists()  # it made the folder: none is left


def test_a_failed_first_output_leaves_no_empty_directory(tmp_path):
    """A command that fails before its first commit leaves --out as it found it."""
    with pytest.raises(KeyboardInterrupt), OutputDirectory(tmp_path / "new") as out:
        (out.staging / "a.txt").write_text("a")
        raise KeyboardInterrupt
    assert not (tmp_path / "new").exists()
    (tmp_path / "kept").mkdir()
    with pytest.raises(KeyboardInterrupt), OutputDirectory(tmp_path / "kept") as out:
        raise KeyboardInterrupt
    assert (tmp_path / "kept").is_dir()
