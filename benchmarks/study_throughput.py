"""Study throughput on Dask vs a bare RK4 + ABA loop, measured in one run.

Throughput is simulated seconds per wall-clock second (x real time). For
each scenario, a study of about ``--points`` runs of ``--duration``
simulated seconds that mixes every non-privileged decoupler (none, rbf,
prediction_error, dob, tde, eso, feedforward: grid points differ by the
disturbance frequency, each point runs every decoupler) is timed on a
warmed-up local cluster of 1 worker and of 2 workers (one thread each),
with the engine as ``mmnn study`` uses it: build check, runs batched on the
one engine (:mod:`mmnn.experiments.batch`), one Parquet part per batch. The
bare loop is ``benchmarks/step_time.py``'s textbook RK4 over Pinocchio's
ABA on the scenario's arm, one core. The three are measured back to back,
``--repeats`` times in turn (the 1-worker study first in one round, the
2-worker study first in the next: the machine's clock follows its load);
each round's ratios are printed, and their medians (the machine's speed
drifts, so the ratio of figures measured back to back is the figure; the
ratio of the separate medians is printed beside it):

- aggregate throughput on 2 workers / the bare loop's single-core throughput
  (targets: >= 2.2 for paper_a, >= 1.1 for paper_a_realistic);
- scaling efficiency, throughput(2 workers) / (2 x throughput(1 worker))
  (target: >= 0.85), beside the machine's own: two bare loops run at once
  on the 2-worker cluster against one alone (what two busy processes lose
  to each other here, the ceiling of a study's scaling), and the engine's
  own: one batch of the mixed runs on each worker at once against one
  alone, without the study around it.

The privileged references (the oracle, the floor) are a study of their own,
timed on 2 workers in each round and reported separately. Whether the
compiled helper (:mod:`mmnn.model._native`) makes Pinocchio's
per-environment calls is printed first; ``MMNN_NATIVE=0`` measures without
it. Then what one run's time is made of (build, the closed loop per step
and its plant share, the window analysis) and the engine's cost per
environment-step by batch size.

    python benchmarks/study_throughput.py [--duration 20] [--points 63 63] [--repeats 4]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from step_time import bare_rk4_aba, mmnn_rk4_aba  # the one bare loop

from mmnn.experiments import build_experiment, load_scenario
from mmnn.model import native_status
from mmnn.studies import study
from mmnn.studies.cluster import local_cluster

SCENARIOS = ("paper_a", "paper_a_realistic")
#: The mixed study's decouplers: every non-privileged one.
MIXED = ("none", "rbf", "prediction_error", "dob", "tde", "eso", "feedforward")
#: The privileged references, timed apart.
PRIVILEGED = ("oracle", "floor")
TARGETS = {"paper_a": 2.2, "paper_a_realistic": 1.1}
EFFICIENCY_TARGET = 0.85


def study_file(
    directory: Path, scenario: str, points: int, duration: float, decouplers=MIXED
) -> Path:
    """A study of about ``points`` runs of ``duration`` s: frequencies x decouplers."""
    count = max(1, round(points / len(decouplers)))
    frequencies = ", ".join(f"{f:.4f}" for f in np.linspace(0.8, 1.2, count))
    start, stop = load_scenario(scenario).metrics_window
    scale = duration / load_scenario(scenario).duration
    listed = ", ".join(f'"{d}"' for d in decouplers)
    path = directory / f"{scenario}_{points}_{len(decouplers)}.toml"
    path.write_text(
        f'scenario = "{scenario}"\ndecouplers = [{listed}]\n[set]\n'
        f'"duration" = {duration}\n'
        f'"metrics_window" = [{start * scale}, {stop * scale}]\n'
        f'[grid]\n"disturbance.0.frequency" = [{frequencies}]\n'
    )
    return path


def runs_of(path: Path) -> int:
    """How many runs the study file holds."""
    from mmnn.studies import load_study
    from mmnn.studies.plan import plan_runs

    return len(plan_runs(load_study(path)))


def timed_study(path: Path, address: str, out: Path) -> float:
    """Wall seconds for the whole study on the cluster at ``address``."""
    start = time.perf_counter()
    table = study(path, out, scheduler=address, restart=True, progress=False)
    wall = time.perf_counter() - start
    if table.num_rows == 0 or any(table["diverged"].to_pylist()):
        raise RuntimeError(f"{path.name}: a run diverged or none ran")
    return wall


def bare_throughput(scenario: str, seconds: float) -> float:
    """The bare loop's x real time on the scenario's arm, one core."""
    experiment = build_experiment(load_scenario(scenario))
    model = experiment.model.pinocchio_model
    dt = experiment.scenario.dt
    steps = round(seconds / dt)
    return steps * dt / bare_rk4_aba(model, experiment.q0, steps, dt)


def batched_rate(scenario: str, n: int, duration: float, decouplers=MIXED) -> float:
    """The engine's environment-steps per second: ``n`` runs of ``duration`` s.

    The runs differ by their disturbance frequency and cycle through the
    decouplers; all in one :func:`~mmnn.experiments.batch.run_experiments`
    (no study around them: no check, no rows, no window analysis).
    """
    from mmnn.experiments import with_decoupler
    from mmnn.experiments.batch import run_experiments
    from mmnn.experiments.sweep import patched

    start, stop = load_scenario(scenario).metrics_window
    scale = duration / load_scenario(scenario).duration
    runs = [
        with_decoupler(
            patched(
                load_scenario(scenario),
                {
                    "duration": duration,
                    "metrics_window": (start * scale, stop * scale),
                    "disturbance.0.frequency": float(f),
                },
            ),
            decouplers[k % len(decouplers)],
        )
        for k, f in enumerate(np.linspace(0.8, 1.2, n))
    ]
    experiments = [build_experiment(r) for r in runs]
    t0 = time.perf_counter()
    run_experiments(experiments, window=True)
    wall = time.perf_counter() - t0
    return n * experiments[0].simulator.steps_for(duration) / wall


@contextmanager
def paired_clusters() -> Iterator[dict]:
    """Local clusters of 1 and 2 workers, started as ``mmnn study`` starts its own.

    Closed last in, first out: each restores the log level it found, so the
    other order would let Dask's closing messages print.
    """
    clusters = {n: local_cluster(n) for n in (1, 2)}
    try:
        yield clusters
    finally:
        for n in (2, 1):
            clusters[n].close()


def paired_scaling(clusters, task, args: tuple, repeats: int) -> float:
    """1 -> 2 scaling of ``task(*args)`` alone: on both workers at once vs one alone.

    ``task`` returns a rate. It runs on the 1-worker cluster, and on both
    workers of the 2-worker cluster at the same time (no Dask work inside),
    in alternating order: (sum of the two rates) / (2 x alone), median of
    ``repeats``. With the bare loop, what two busy processes lose to each
    other on this machine (shared caches, memory bandwidth, clock); with the
    batched loop, what its own arithmetic loses: the ceiling of a study's
    scaling, without the study.
    """
    import cloudpickle
    import step_time
    from distributed import Client

    cloudpickle.register_pickle_by_value(step_time)  # the workers lack its path
    ratios = []
    with Client(clusters[1]) as one, Client(clusters[2]) as two:
        workers = list(two.scheduler_info()["workers"])
        for repeat in range(repeats):
            measured = {}
            for kind in ("alone", "pair") if repeat % 2 == 0 else ("pair", "alone"):
                if kind == "alone":
                    measured[kind] = one.submit(task, *args, pure=False).result()
                else:
                    pair = [
                        two.submit(task, *args, workers=[w], pure=False)
                        for w in workers
                    ]
                    measured[kind] = sum(f.result() for f in pair)
            ratios.append(measured["pair"] / (2.0 * measured["alone"]))
    return statistics.median(ratios)


def run_breakdown(scenario: str, duration: float) -> None:
    """Where one study run's wall time goes, on this process."""
    from mmnn.experiments.sweep import patched
    from mmnn.studies.run import window_metrics

    start, stop = load_scenario(scenario).metrics_window
    scale = duration / load_scenario(scenario).duration
    changes = {"duration": duration, "metrics_window": (start * scale, stop * scale)}
    base = patched(load_scenario(scenario), changes)
    build_experiment(base).run()  # warm-up
    t0 = time.perf_counter()
    experiment = build_experiment(base)
    t1 = time.perf_counter()
    log = experiment.run()
    t2 = time.perf_counter()
    window_metrics(experiment, log)
    t3 = time.perf_counter()
    steps = log.steps
    plant = mmnn_rk4_aba(experiment, steps, base.dt)
    loop = (t2 - t1) / steps * 1e6
    print(f"{scenario} [{base.decoupler.kind}], one run of {duration:g} s:")
    print(f"  build                       : {(t1 - t0) * 1e3:7.1f} ms")
    print(
        f"  closed loop                 : {t2 - t1:7.2f} s = {loop:5.1f} us/step, of "
        f"which the plant (mmnn's RK4 + ABA) {plant / steps * 1e6:5.1f} us"
    )
    print(
        f"  window analysis (coupling, flange over {stop * scale - start * scale:g}"
        f" s): {t3 - t2:5.2f} s = {(t3 - t2) / (t3 - t1) * 100:3.0f} % of the run"
    )


def batched_loop(scenario: str, duration: float, sizes=(1, 7, 14, 28)) -> None:
    """The engine's wall time per environment-step, by batch size (mixed runs)."""
    print(f"one engine ({scenario}, mixed runs of {duration:g} s, analysis excluded):")
    for n in sizes:
        us = 1e6 / batched_rate(scenario, n, duration)
        print(f"  {n:3d} environments: {us:6.1f} us per env-step")


def _listed(values) -> str:
    return " ".join(f"{v:.2f}" for v in values)


def main(argv=None) -> None:
    """Run the benchmark and print medians, ratios and the targets."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="[s] per run")
    parser.add_argument(
        "--points",
        type=int,
        nargs=2,
        default=(63, 63),
        help="runs per mixed study for paper_a and paper_a_realistic (a "
        "multiple of 7: each frequency runs every decoupler)",
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=4,
        help="rounds; the order of the 1- and 2-worker studies alternates",
    )
    parser.add_argument("--bare-seconds", type=float, default=5.0)
    args = parser.parse_args(argv)

    points = dict(zip(SCENARIOS, args.points, strict=True))
    rates: dict[tuple[str, str], list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        with paired_clusters() as clusters:
            for n, cluster in clusters.items():  # warm up: imports, compiled kernels
                for name in SCENARIOS:
                    warm = study_file(tmp, name, 2 * n, 0.2)
                    timed_study(warm, cluster.scheduler_address, tmp / f"warm{n}")
            bare_throughput("paper_a", 0.5)
            for repeat in range(args.repeats):
                # 1 then 2 workers, then 2 then 1: the machine's clock follows
                # its load, so whichever goes second would inherit the first's
                order = (1, 2) if repeat % 2 == 0 else (2, 1)
                for name in SCENARIOS:
                    file = study_file(tmp, name, points[name], args.duration)
                    simulated = runs_of(file) * args.duration
                    rates.setdefault((name, "bare"), []).append(
                        bare_throughput(name, args.bare_seconds)
                    )
                    for n in order:
                        address = clusters[n].scheduler_address
                        wall = timed_study(file, address, tmp / "o")
                        rates.setdefault((name, f"{n}w"), []).append(simulated / wall)
                    file = study_file(tmp, name, 8, args.duration, PRIVILEGED)
                    wall = timed_study(file, clusters[2].scheduler_address, tmp / "p")
                    rates.setdefault((name, "privileged"), []).append(
                        runs_of(file) * args.duration / wall
                    )
            machine = paired_scaling(
                clusters,
                bare_throughput,
                ("paper_a", 4.0 * args.bare_seconds),
                args.repeats,
            )
            loops = {  # one batch of mixed runs per worker, as the studies above
                name: paired_scaling(
                    clusters, batched_rate, (name, 28, 4.0), args.repeats
                )
                for name in SCENARIOS
            }
    print(
        f"study throughput, x real time (median of {args.repeats}); runs of "
        f"{args.duration:g} s; one thread per worker"
    )
    print(f"Pinocchio's per-row calls: {native_status()}")
    print(
        f"this machine's own scaling (two bare loops at once / twice one): "
        f"{machine:.2f}, the ceiling of a study's"
    )
    for name in SCENARIOS:
        rounds = {k: rates[(name, k)] for k in ("bare", "1w", "2w")}
        med = {k: statistics.median(v) for k, v in rounds.items()}
        # each round's three figures were measured back to back
        ratios = [w2 / b for w2, b in zip(rounds["2w"], rounds["bare"], strict=True)]
        scaling = [
            w2 / (2.0 * w1) for w2, w1 in zip(rounds["2w"], rounds["1w"], strict=True)
        ]
        ratio, efficiency = statistics.median(ratios), statistics.median(scaling)
        print(f"{name} (mixed study of {points[name]} runs: {', '.join(MIXED)}):")
        print(f"  bare RK4 + ABA loop, 1 core : {med['bare']:7.1f} x")
        print(f"  study, 1 worker             : {med['1w']:7.1f} x")
        print(f"  study, 2 workers            : {med['2w']:7.1f} x")
        print(
            f"  2 workers / bare loop       : {ratio:7.2f}  (target >= "
            f"{TARGETS[name]}: {'met' if ratio >= TARGETS[name] else 'NOT met'}; "
            f"rounds {_listed(ratios)}; ratio of the medians "
            f"{med['2w'] / med['bare']:.2f})"
        )
        print(
            f"  scaling efficiency 1 -> 2   : {efficiency:7.2f}  (target >= "
            f"{EFFICIENCY_TARGET}: "
            f"{'met' if efficiency >= EFFICIENCY_TARGET else 'NOT met'}; rounds "
            f"{_listed(scaling)}; ratio of the medians "
            f"{med['2w'] / (2.0 * med['1w']):.2f})"
        )
        print(
            f"  1 worker / bare loop        : {med['1w'] / med['bare']:7.2f}  (the "
            "closed loop's cost per process)"
        )
        print(
            f"  the engine's own 1 -> 2 scaling (28 mixed runs of 4 s on each "
            f"worker at once / one alone, no study): {loops[name]:.2f}"
        )
        privileged = statistics.median(rates[(name, "privileged")])
        print(
            f"  oracle + floor study, 2 workers: {privileged:7.1f} x = "
            f"{privileged / med['bare']:.2f} x the bare loop (reported apart)"
        )
    for name in SCENARIOS:
        run_breakdown(name, args.duration)
    for name in SCENARIOS:
        batched_loop(name, min(args.duration, 4.0))


if __name__ == "__main__":
    main()
