"""Sanity limits and claims of a study (:mod:`mmnn.studies.limits`, the lock).

Everything here is refused before a cluster starts: no test starts one.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time

import pytest

from mmnn.locks import LockFile
from mmnn.studies import StudyError, load_study, study
from mmnn.studies import engine as study_engine
from mmnn.studies.cluster import check_addresses, default_workers
from mmnn.studies.limits import (
    MAX_RUNS,
    WORKERS_PER_CORE,
    check_study_size,
    check_workers,
    study_size,
)

SMALL = """\
scenario = "paper_a"
decouplers = ["none", "rbf"]
[set]
"duration" = 0.3
"metrics_window" = [0.1, 0.3]
"""

HUGE = """\
scenario = "paper_a"
decouplers = ["none", "rbf"]
[random]
samples = 1000000000
seed = 1
[random.draw]
"seed" = { integers = [0, 1000] }
"""


def write(directory, text, name="study.toml"):
    path = directory / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture
def no_cluster(monkeypatch):
    """study_client raises: a test reaching it failed to refuse in time."""

    def refuse(*args, **kwargs):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(study_engine, "study_client", refuse)


def test_the_size_is_estimated_from_the_file(tmp_path):
    """2 runs of 0.3 s at the scenario's dt: runs, steps, a small disk."""
    spec = load_study(write(tmp_path, SMALL))
    size = study_size(spec)
    assert size.runs == 2
    assert size.steps == round(0.3 / spec.scenario.dt)
    assert 0 < size.core_hours < 1e-3
    assert size.disk_bytes < 1e6


def test_a_huge_study_is_refused_before_any_run_is_planned(
    tmp_path, monkeypatch, no_cluster
):
    """A billion samples: refused in well under a second, naming --force."""

    def no_plan(*args, **kwargs):
        raise AssertionError("the runs were planned")

    monkeypatch.setattr(study_engine, "plan_runs", no_plan)
    path = write(tmp_path, HUGE)
    start = time.perf_counter()
    with pytest.raises(StudyError, match=r"2,000,000,000 runs.*--force"):
        study(path, tmp_path / "out", progress=False)
    assert time.perf_counter() - start < 5.0
    assert not (tmp_path / "out").exists()
    assert check_study_size(load_study(path), force=True).runs == 2 * 10**9 > MAX_RUNS


@pytest.mark.parametrize("workers", [0, -3, 2.5, True])
def test_a_worker_count_below_one_is_refused(workers):
    with pytest.raises(StudyError, match="integer >= 1"):
        check_workers(workers)


def test_more_workers_than_four_per_core_need_a_scheduler(tmp_path, no_cluster):
    """--workers 500 on this machine: refused, naming --scheduler."""
    too_many = WORKERS_PER_CORE * default_workers() + 1
    check_workers(WORKERS_PER_CORE * default_workers())
    with pytest.raises(StudyError, match=r"per core.*--scheduler"):
        study(write(tmp_path, SMALL), tmp_path / "out", workers=too_many)
    check_workers(too_many, scheduler="tcp://10.0.0.1:8786")


@pytest.mark.parametrize(
    ("scheduler", "dashboard", "match"),
    [
        ("notaurl", None, "--scheduler notaurl: expected"),
        ("http2://host:1", None, "unknown protocol"),
        ("tcp://host:99999", None, "expected"),
        (None, "notanaddress", "--dashboard notanaddress: expected HOST:PORT"),
        (None, "192.0.2.1:8787", "cannot listen there"),
        (None, "no-such-host.invalid:8787", "unknown host"),
    ],
)
def test_bad_addresses_are_refused_before_any_work(scheduler, dashboard, match):
    with pytest.raises(StudyError, match=match):
        check_addresses(scheduler, dashboard)


def test_good_addresses_pass():
    check_addresses("tcp://127.0.0.1:8786", "127.0.0.1:0")
    check_addresses("127.0.0.1:8786", ":0")


_HOLD = """
import sys, time
from mmnn.locks import LockFile
LockFile(sys.argv[1]).acquire()
print("held", flush=True)
time.sleep(float(sys.argv[2]))
"""


def test_a_study_directory_claimed_by_a_running_study_is_refused(tmp_path, no_cluster):
    """A second study into the same --out while one runs: refused, naming it."""
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLD, str(out / study_engine.LOCK_FILE), "60"],
        stdout=subprocess.PIPE,
    )
    try:
        assert holder.stdout.readline().strip() == b"held"
        with pytest.raises(StudyError, match=rf"another study.*process {holder.pid}"):
            study(write(tmp_path, SMALL), out, progress=False)
        assert not (out / "study.json").exists()
    finally:
        holder.kill()
        holder.wait()
    with study_engine.claim_results(out):  # its holder gone: the claim is free
        assert (out / study_engine.LOCK_FILE).is_file()
    assert not (out / study_engine.LOCK_FILE).exists()


def test_of_processes_claiming_at_once_exactly_one_wins(tmp_path):
    """Eight processes claim one lock file together: one gets it."""
    path = tmp_path / ".mmnn-study.lock"
    script = textwrap.dedent(
        """
        import sys, time
        from mmnn.locks import LockFile, LockHeld
        time.sleep(max(0.0, float(sys.argv[2]) - time.time()))
        try:
            LockFile(sys.argv[1]).acquire()
        except LockHeld:
            print("refused")
        else:
            print("won", flush=True)
            time.sleep(3.0)
        """
    )
    at = time.time() + 2.0
    processes = [
        subprocess.Popen(
            [sys.executable, "-c", script, str(path), str(at)], stdout=subprocess.PIPE
        )
        for _ in range(8)
    ]
    said = [p.communicate(timeout=60)[0].decode().strip() for p in processes]
    assert sorted(said) == ["refused"] * 7 + ["won"]


def test_a_lock_is_reentrant_in_one_process(tmp_path):
    lock = LockFile(tmp_path / "lock")
    with lock, LockFile(tmp_path / "lock"):
        assert (tmp_path / "lock").is_file()
    assert not (tmp_path / "lock").exists()
