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


def test_sigint_during_a_run_leaves_the_previous_output(tmp_path):
    """Ctrl-C in the middle of `mmnn run`: the previous run's files, unchanged."""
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
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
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
