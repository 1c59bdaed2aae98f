"""Studies on Dask: persisted rows, resume, a killed worker, an interrupted client.

Every cluster here is on 127.0.0.1; runs are a few tenths of a simulated
second so that a study of a few dozen runs takes seconds.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import pyarrow.parquet as pq
import pytest

from mmnn.studies import StudyError, load_study, plan_runs, study
from mmnn.studies import engine as study_engine
from mmnn.studies.cluster import study_client

STUDY = """\
scenario = "paper_a_realistic"
decouplers = ["none", "rbf"]
[set]
"duration" = 0.3
"metrics_window" = [0.1, 0.3]
[grid]
"disturbance.0.frequency" = [1.0, 2.0]
[random]
samples = 2
seed = 7
[random.draw]
"seed" = { integers = [0, 1000] }
"sensor.end_point.noise_m" = { uniform = [0.0, 2e-5] }
"""

#: Enough runs that a worker can be killed, or the client interrupted, midway.
LONG_STUDY = """\
scenario = "paper_a"
decouplers = ["none", "rbf"]
[set]
"duration" = 1.0
"metrics_window" = [0.5, 1.0]
[random]
samples = 20
seed = 3
[random.draw]
"disturbance.0.frequency" = { uniform = [0.5, 3.0] }
"""


def write(directory: Path, text: str, name: str = "study.toml") -> Path:
    path = directory / name
    path.write_text(textwrap.dedent(text))
    return path


def same_rows(a, b) -> bool:
    """Equal in every column but the wall time."""
    return a.drop_columns(["wall_time_s"]).equals(b.drop_columns(["wall_time_s"]))


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """STUDY run once on a 2-worker local cluster: (study file, out dir, table)."""
    root = tmp_path_factory.mktemp("study")
    path = write(root, STUDY)
    out = root / "out"
    table = study(path, out, workers=2, progress=False)
    return path, out, table


def test_every_run_is_one_row_of_the_dataset(local_run):
    """8 runs, 8 parts, each run once; read_table reads what study returned."""
    path, out, table = local_run
    runs = plan_runs(load_study(path))
    assert table.num_rows == len(runs) == 8
    assert sorted(table["run_id"].to_pylist()) == sorted(r.run_id for r in runs)
    parts = sorted(p.name for p in (out / "results.parquet").iterdir())
    assert parts == sorted(f"{r.run_id}.parquet" for r in runs)
    on_disk = pq.read_table(out / "results.parquet")
    assert on_disk.num_rows == 8
    assert set(on_disk.schema.names) == set(table.schema.names)
    assert not any(table["diverged"].to_pylist())
    assert json.loads((out / "study.json").read_text())["columns"] == table.schema.names


def test_the_reduction_pairs_each_run_with_its_none_run(local_run):
    """reduction_factor = RMS(none) / RMS(rbf) of the same point and sample."""
    rows = local_run[2].to_pylist()
    none = {(r["point"], r["sample"]): r for r in rows if r["decoupler"] == "none"}
    for r in rows:
        base = none[(r["point"], r["sample"])]
        assert r["seed"] == base["seed"]
        assert r["sensor.end_point.noise_m"] == base["sensor.end_point.noise_m"]
        assert r["reduction_factor"] == base["rms_error_m"] / r["rms_error_m"]
    assert all(r["reduction_factor"] > 1.0 for r in rows if r["decoupler"] == "rbf")


def test_a_finished_study_reruns_nothing(local_run, monkeypatch):
    """All runs persisted: no cluster is started, the same rows come back."""
    path, out, table = local_run

    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started for a finished study")

    monkeypatch.setattr(study_engine, "study_client", no_cluster)
    assert same_rows(study(path, out, progress=False), table)


def test_a_changed_study_file_is_refused(local_run, tmp_path):
    """Another study into the same directory: refused, naming what changed."""
    _, out, _ = local_run
    changed = write(tmp_path, STUDY.replace("samples = 2", "samples = 3"))
    with pytest.raises(StudyError, match=r"different study.*random.*--restart"):
        study(changed, out, progress=False)


def test_a_rerun_runs_only_the_missing_runs(local_run, tmp_path):
    """Two parts removed: the rerun writes those two, leaves the rest untouched."""
    path, out, table = local_run
    copy = tmp_path / "out"
    copy.mkdir()
    (copy / "results.parquet").mkdir()
    (copy / "study.json").write_text((out / "study.json").read_text())
    parts = sorted((out / "results.parquet").iterdir())
    for part in parts[2:]:
        (copy / "results.parquet" / part.name).write_bytes(part.read_bytes())
    kept = {p.name: p.stat().st_mtime_ns for p in (copy / "results.parquet").iterdir()}
    (copy / "results.parquet" / ".p9-s9-x.parquet.tmp").write_bytes(b"half")
    again = study(path, copy, workers=1, progress=False)
    assert same_rows(again, table)
    now = {p.name: p.stat().st_mtime_ns for p in (copy / "results.parquet").iterdir()}
    assert set(now) == {p.name for p in parts}  # the stale temporary part is gone
    assert all(now[name] == mtime for name, mtime in kept.items())


def test_a_truncated_part_is_run_again(local_run, tmp_path):
    """A part cut to half its size: detected, rerun, the same rows as before."""
    path, out, table = local_run
    copy = tmp_path / "out"
    copy.mkdir()
    (copy / "study.json").write_text((out / "study.json").read_text())
    (copy / "results.parquet").mkdir()
    parts = sorted((out / "results.parquet").iterdir())
    for part in parts:
        (copy / "results.parquet" / part.name).write_bytes(part.read_bytes())
    broken = copy / "results.parquet" / parts[3].name
    broken.write_bytes(parts[3].read_bytes()[: parts[3].stat().st_size // 2])
    again = study(path, copy, workers=1, progress=False)
    assert same_rows(again, table)
    assert broken.read_bytes() != parts[3].read_bytes()[: parts[3].stat().st_size // 2]
    assert pq.read_table(copy / "results.parquet").num_rows == table.num_rows


def test_the_same_rows_from_an_explicit_scheduler_and_workers(local_run, tmp_path):
    """`dask scheduler` + 2 `dask worker` processes on 127.0.0.1: identical rows."""
    path, _, table = local_run
    dask = Path(sys.executable).with_name("dask")
    file = tmp_path / "scheduler.json"
    log = (tmp_path / "dask.log").open("w")
    common = {"stdout": log, "stderr": subprocess.STDOUT}
    procs = [
        subprocess.Popen(
            [
                dask,
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                file,
            ],
            **common,
        )
    ]
    try:
        address = _wait_for_address(file)
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        dask,
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--host",
                        "127.0.0.1",
                        "--no-dashboard",
                        "--no-nanny",
                    ],
                    **common,
                )
            )
        _wait_for_workers(address, 2)
        remote = study(path, tmp_path / "out", scheduler=address, progress=False)
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=20)
    assert same_rows(remote, table)


def _wait_for_address(file: Path, timeout: float = 60.0) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if file.is_file():
            try:
                return json.loads(file.read_text())["address"]
            except (json.JSONDecodeError, KeyError):
                pass
        time.sleep(0.1)
    raise TimeoutError("the scheduler did not start")


def _wait_for_workers(address: str, n: int) -> None:
    from distributed import Client

    with Client(address, timeout=30) as client:
        client.wait_for_workers(n, timeout=60)


def test_a_killed_worker_loses_no_run_and_repeats_none(tmp_path):
    """A worker process killed mid-study: every run lands, exactly once."""
    from distributed import Client, LocalCluster

    path = write(tmp_path, LONG_STUDY)
    out = tmp_path / "out"
    total = load_study(path).n_runs
    killed = {}
    with (
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
        ) as cluster,
        Client(cluster) as client,
    ):
        pids = list(client.run(os.getpid).values())

        def kill_when_running():
            parts = out / "results.parquet"
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                done = len(list(parts.glob("*.parquet"))) if parts.is_dir() else 0
                if done >= 4:
                    killed["done"] = done
                    os.kill(pids[0], signal.SIGKILL)
                    return
                time.sleep(0.005)

        killer = threading.Thread(target=kill_when_running)
        killer.start()
        table = study(path, out, scheduler=cluster.scheduler_address, progress=False)
        killer.join()
    assert 4 <= killed["done"] < total  # the worker died with runs still to do
    assert not psutil.pid_exists(pids[0]) or psutil.Process(pids[0]).status() in (
        psutil.STATUS_ZOMBIE,
        psutil.STATUS_DEAD,
    )
    ids = table["run_id"].to_pylist()
    assert len(ids) == len(set(ids)) == total
    assert pq.read_table(out / "results.parquet").num_rows == total


def test_an_interrupted_client_leaves_a_valid_dataset_and_resumes(tmp_path):
    """Ctrl-C on `mmnn study`: complete parts only; the rerun finishes the rest."""
    path = write(tmp_path, LONG_STUDY)
    out = tmp_path / "out"
    total = load_study(path).n_runs
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mmnn.cli",
            "study",
            str(path),
            "--out",
            str(out),
            "--workers",
            "2",
            "--no-progress",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    parts = out / "results.parquet"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if parts.is_dir() and len(list(parts.glob("*.parquet"))) >= 3:
            break
        time.sleep(0.005)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    partial = pq.read_table(parts)
    assert 3 <= partial.num_rows < total
    table = study(path, out, workers=2, progress=False)
    ids = table["run_id"].to_pylist()
    assert len(ids) == len(set(ids)) == total
    assert not list(parts.glob(".*"))


def _profiler_enabled() -> bool:
    """Whether this worker process samples its stack (Dask's configuration)."""
    import dask

    return dask.config.get("distributed.worker.profile.enabled")


def _intervals(dask_worker=None, dask_scheduler=None) -> dict:
    """A server's housekeeping intervals as its timers run them [ms]."""
    server = dask_worker if dask_scheduler is None else dask_scheduler
    timers = server.periodic_callbacks
    names = ("tick", "monitor", "memory_monitor")
    return {name: timers[name].callback_time for name in names if name in timers}


def _cluster_intervals(client) -> list[dict]:
    """The intervals of the scheduler, every nanny and every worker [ms]."""
    return [
        client.run_on_scheduler(_intervals),
        *client.run(_intervals, nanny=True).values(),
        *client.run(_intervals).values(),
    ]


def test_the_local_cluster_listens_on_127_0_0_1_only():
    """Scheduler, workers, nannies and dashboard: every listening socket is local."""
    with study_client(workers=2) as client:
        link = client.dashboard_link
        me = psutil.Process()
        procs = [me, *me.children(recursive=True)]
        listening = [
            c.laddr
            for p in procs
            for c in p.net_connections(kind="inet")
            if c.status == psutil.CONN_LISTEN
        ]
        workers = client.scheduler_info()["workers"]
        profiler = set(client.run(_profiler_enabled).values())
        intervals = _cluster_intervals(client)
    assert profiler == {False}  # no dashboard asked for: nobody sees its samples
    # every server's timers at QUIET_TIMERS: the scheduler, 2 nannies, 2 workers
    assert len(intervals) == 5
    assert all(i["tick"] == 1000 and i["monitor"] == 2000 for i in intervals)
    assert [i["memory_monitor"] for i in intervals[1:]] == [1000] * 4
    assert link.startswith("http://127.0.0.1:")
    assert len(workers) == 2
    assert all(address.startswith("tcp://127.0.0.1:") for address in workers)
    assert len(listening) >= 4  # the scheduler, its dashboard, two workers
    assert {addr.ip for addr in listening} == {"127.0.0.1"}


def _imported(module: str) -> bool:
    import sys

    return module in sys.modules


def test_a_cluster_started_in_the_background_preloads_its_workers():
    """wait=False: the workers join in the background and import ``preload``.

    What ``mmnn paper`` starts before loading its scenarios; the work given to
    it before the workers join waits for them (``map_grouped``).
    """
    from mmnn.studies.parallel import map_grouped

    with study_client(2, preload=("mmnn.experiments.paper",), wait=False) as client:
        results, _ = map_grouped(abs, [-1, -2, 3], (), None, client=client)
        client.wait_for_workers(2, timeout=120)
        loaded = client.run(_imported, "mmnn.experiments.paper")
        workers = client.scheduler_info()["workers"]
        intervals = _cluster_intervals(client)
    assert results == [1, 2, 3]
    # the nannies started in the background read the quiet timers too
    assert [i["tick"] for i in intervals] == [1000] * 5
    assert len(loaded) == 2 and all(loaded.values())
    assert all(address.startswith("tcp://127.0.0.1:") for address in workers)


def test_the_dashboard_opens_where_asked():
    """--dashboard ADDRESS binds the dashboard there (another loopback address)."""
    with study_client(workers=1, dashboard="127.0.0.2:0") as client:
        profiler = set(client.run(_profiler_enabled).values())
        intervals = _cluster_intervals(client)
        listening = {
            c.laddr.ip
            for c in psutil.Process().net_connections(kind="inet")
            if c.status == psutil.CONN_LISTEN
        }
    assert listening == {"127.0.0.1", "127.0.0.2"}  # the dashboard, and the rest
    assert profiler == {True}  # Dask's default: the dashboard's profile page
    # Dask's defaults too, for the dashboard's plots: 20 ms, 500 ms, 100 ms
    assert all(i["tick"] == 20 and i["monitor"] == 500 for i in intervals)
    assert [i["memory_monitor"] for i in intervals[1:]] == [100, 100]


def test_workers_with_a_scheduler_are_refused():
    """--workers belongs to the local cluster: with --scheduler it is an error."""
    with pytest.raises(StudyError, match="local cluster"):
        with study_client(workers=2, scheduler="tcp://127.0.0.1:1"):
            pass


def test_a_run_that_cannot_be_built_stops_the_study_before_any_run(tmp_path):
    """A latency longer than the run, at one grid point: refused, nothing written."""
    text = """\
    scenario = "paper_a_realistic"
    decouplers = ["none"]
    [set]
    "duration" = 0.3
    "metrics_window" = [0.1, 0.3]
    [grid]
    "sensor.end_point.latency_s" = [0.001, 0.5]
    """
    out = tmp_path / "out"
    with pytest.raises(StudyError, match=r"1 of 2 runs cannot be built.*outlasts"):
        study(write(tmp_path, text), out, workers=1, progress=False)
    assert not (out / "study.json").exists()
    assert not list(out.rglob("*.parquet"))


def _runs(pairs: int, decouplers=("none", "rbf")) -> list:
    from mmnn.studies.plan import RunSpec

    return [
        RunSpec(f"p{p}-s0-{d}", p, 0, d, {}) for p in range(pairs) for d in decouplers
    ]


@pytest.mark.parametrize(
    ("pairs", "workers", "sizes"),
    [
        (32, 2, [32, 32]),  # a small study: one batch per worker
        (32, 1, [32, 32]),  # never past BATCH_RUNS
        (5, 2, [6, 4]),  # whole pairs: 10 runs on 2 workers
        (100, 2, [32] * 6 + [8]),
    ],
)
def test_batches_hold_whole_pairs_of_one_key(pairs, workers, sizes):
    runs = _runs(pairs)
    keys = {run.run_id: "arm" for run in runs}
    grouped, single = study_engine.batches(runs, keys, workers)
    assert [len(b) for b in grouped] == sizes
    assert not single
    assert sorted(r.run_id for b in grouped for r in b) == sorted(keys)
    for batch in grouped:
        assert len(batch) <= study_engine.BATCH_RUNS
        assert all(sum(r.pair == run.pair for r in batch) == 2 for run in batch)


def test_a_pair_with_a_run_the_batch_cannot_model_goes_alone():
    runs = _runs(4)
    keys = {run.run_id: "arm" for run in runs}
    keys["p1-s0-rbf"] = None  # e.g. a sensor model the batched loop lacks
    keys["p2-s0-rbf"] = "another arm"
    grouped, single = study_engine.batches(runs, keys, 2)
    assert sorted(r.run_id for r in single) == [
        "p1-s0-none",
        "p1-s0-rbf",
        "p2-s0-none",
        "p2-s0-rbf",
    ]
    assert [[r.run_id for r in b] for b in grouped] == [
        ["p0-s0-none", "p0-s0-rbf"],
        ["p3-s0-none", "p3-s0-rbf"],
    ]


def test_a_study_that_asks_keeps_each_runs_log_equal_to_the_single_run(tmp_path):
    """``timeseries = true``: one log per run, the single run's log exactly.

    paper_a's runs would otherwise go through the batched loop, which keeps
    the metrics window only; asked for logs they run one by one, and each
    ``timeseries/<run_id>.npz`` equals the log of that run's scenario run
    alone (every array). Without the key, no log is written.
    """
    from mmnn.experiments import build_experiment
    from mmnn.experiments.sweep import patched
    from mmnn.simulation import SimulationLog

    text = LONG_STUDY.replace(
        'decouplers = ["none", "rbf"]',
        'decouplers = ["none", "rbf"]\ntimeseries = true',
    ).replace("samples = 20", "samples = 2")
    spec = load_study(write(tmp_path, text))
    out = tmp_path / "out"
    table = study(spec, out, workers=1, progress=False)
    logs = sorted(p.name for p in (out / "timeseries").iterdir())
    assert logs == sorted(f"{r}.npz" for r in table["run_id"].to_pylist())
    for run in plan_runs(spec):
        alone = build_experiment(patched(spec.scenario, run.changes)).run()
        kept = SimulationLog.load(out / "timeseries" / f"{run.run_id}.npz")
        assert kept.steps == alone.steps > 0
        for name in alone.arrays:
            np.testing.assert_array_equal(getattr(kept, name), getattr(alone, name))
    plain = study(
        write(
            tmp_path, LONG_STUDY.replace("samples = 20", "samples = 1"), "plain.toml"
        ),
        tmp_path / "plain",
        workers=1,
        progress=False,
    )
    assert plain.num_rows == 2 and not (tmp_path / "plain" / "timeseries").exists()


def test_the_table_and_the_dataset_open_as_dataframes(local_run):
    """Both read as DataFrames (pandas is a dependency), one row per run."""
    _, out, table = local_run
    frame = table.to_pandas()
    assert len(frame) == table.num_rows and "rms_error_m" in frame
    on_disk = pq.read_table(out / "results.parquet").to_pandas()
    assert sorted(on_disk["run_id"]) == sorted(frame["run_id"])


def test_study_progress_takes_a_callback(local_run, tmp_path):
    """progress=callback(done, total): from the runs kept to all of them."""
    path, out, _ = local_run
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    next(iter(sorted((copy / "results.parquet").iterdir()))).unlink()
    calls = []
    study(path, copy, workers=1, progress=lambda d, t: calls.append((d, t)))
    assert calls[0] == (7, 8) and calls[-1] == (8, 8)


def test_a_terminal_ctrl_c_is_one_line_and_keeps_the_finished_runs(tmp_path):
    """SIGINT to the whole process group (a terminal's Ctrl-C), workers included.

    The workers leave it to the client (no traceback of theirs), the client
    prints one line that counts the runs kept, and exits 130.
    """
    path = write(tmp_path, LONG_STUDY.replace("samples = 20", "samples = 200"))
    out = tmp_path / "out"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mmnn",
            "study",
            str(path),
            "--out",
            str(out),
            "--workers",
            "2",
            "--no-progress",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    deadline = time.monotonic() + 240.0
    parts = out / "results.parquet"
    while not (parts.is_dir() and any(parts.glob("*.parquet"))):
        assert time.monotonic() < deadline and process.poll() is None
        time.sleep(0.2)
    os.killpg(process.pid, signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    lines = [
        line
        for line in stderr.decode().splitlines()
        if line.strip()
        and not line.startswith("mmnn: WARNING: the metrics window")
        and not line.startswith("mmnn: compiling kernels")  # a new cache's notice
    ]
    assert process.returncode == 130, stderr
    assert len(lines) == 1 and lines[0].startswith("mmnn: interrupted; "), lines
    kept = len(list((out / "results.parquet").glob("*.parquet")))
    assert f"{kept} of 400 runs are in" in lines[0]
