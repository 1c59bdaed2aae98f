"""``mmnn paper`` on 2 workers against 1, beside this machine's floor for it.

The command is timed as users run it, a new process each time
(``python -m mmnn paper --duration D --workers N --out DIR``), ``--rounds``
times in turn, the 1-worker run first in one round and the 2-worker run
first in the next (the machine's clock follows its load). Each round prints
both totals (the command's own, and the process's wall time) and their
ratio; the target is 2 workers <= 0.6 x 1 worker. The median over the
rounds is the figure (the machine's speed drifts, so the ratio of times
measured back to back is what compares).

Beside each round, measured right after it: what two busy processes lose to
each other here on the command's own runs. One scenario's runs of every
decoupler run on a 1-worker cluster alone, and on both workers of a
2-worker cluster at once, no Dask work inside
(``study_throughput.paired_scaling``). With that scaling ``s``, two workers
can take no less than ``1 / (2 s)`` of one worker's time before anything
the command itself costs (its start, the cluster, the client): that is the
floor printed.

    python benchmarks/paper_workers.py [--duration 4] [--rounds 3]
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from study_throughput import paired_clusters, paired_scaling  # the one measurement

TARGET = 0.6
#: The scenario whose runs measure the machine's own scaling (every
#: decoupler of ``mmnn paper``, realistic sensors and IMU).
FLOOR_SCENARIO = "paper_b_realistic_imu"


def timed_paper(workers: int, duration: float, out: Path) -> tuple[float, float]:
    """``mmnn paper`` in a new process: (its printed total, the process's wall) [s]."""
    command = [
        sys.executable,
        "-m",
        "mmnn",
        "paper",
        "--duration",
        str(duration),
        "--workers",
        str(workers),
        "--out",
        str(out),
        "--no-progress",
    ]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{done.stderr[-2000:]}")
    total = re.search(r"^total ([0-9.]+) s$", done.stdout, re.MULTILINE)
    if total is None:
        raise RuntimeError(f"no total in mmnn paper's output:\n{done.stdout[-2000:]}")
    return float(total.group(1)), wall


def paper_rate(scenario: str, duration: float) -> float:
    """Simulated seconds per wall second: the scenario's task of ``mmnn paper``.

    Every decoupler of the paper on the scenario, run together as the
    command runs them (:func:`mmnn.experiments.paper.run_paper_scenario`),
    no files written.
    """
    from mmnn.experiments import load_scenario
    from mmnn.experiments.paper import PAPER_CASES, PaperJob, run_paper_scenario

    loaded = load_scenario(scenario).with_duration(duration)
    job = PaperJob(loaded, tuple(PAPER_CASES), None, False, (), False)
    start = time.perf_counter()
    run_paper_scenario(job)
    return len(PAPER_CASES) * duration / (time.perf_counter() - start)


def machine_scaling(duration: float) -> float:
    """This machine's 1 -> 2 scaling on the paper's runs (see the module docstring).

    Its clusters are started here and closed before the next command runs,
    so that their idle workers do not share the machine with it.
    """
    with paired_clusters() as clusters:
        paired_scaling(clusters, paper_rate, (FLOOR_SCENARIO, 0.2), 1)  # warm up
        return paired_scaling(clusters, paper_rate, (FLOOR_SCENARIO, duration), 1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=4.0, help="[s] per run")
    parser.add_argument(
        "--rounds",
        type=int,
        default=3,
        help="pairs of 1- and 2-worker runs; their order alternates",
    )
    args = parser.parse_args(argv)
    print(
        f"mmnn paper --duration {args.duration:g}, --workers 2 against --workers 1 "
        f"(target <= {TARGET}); floor: 1 / (2 x this machine's 1 -> 2 scaling on "
        f"{FLOOR_SCENARIO}'s runs, measured after each round)",
        flush=True,
    )
    ratios, floors = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for round_ in range(args.rounds):
            order = (1, 2) if round_ % 2 == 0 else (2, 1)
            times = {
                n: timed_paper(n, args.duration, Path(tmp) / f"r{round_}w{n}")
                for n in order
            }
            floor = 1.0 / (2.0 * machine_scaling(args.duration))
            ratio = times[2][0] / times[1][0]
            ratios.append(ratio)
            floors.append(floor)
            print(
                f"  round {round_ + 1}: 2 workers {times[2][0]:6.1f} s "
                f"(process {times[2][1]:6.1f}), 1 worker {times[1][0]:6.1f} s "
                f"(process {times[1][1]:6.1f}): {ratio:.3f}; floor {floor:.3f}",
                flush=True,
            )
    ratio, floor = statistics.median(ratios), statistics.median(floors)
    met = "met" if ratio <= TARGET else "not met"
    print(
        f"median: 2 workers / 1 worker {ratio:.3f} (target <= {TARGET}: {met}; "
        f"met in {sum(r <= TARGET for r in ratios)} of {len(ratios)} rounds); "
        f"floor {floor:.3f}; above the floor {ratio - floor:+.3f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
