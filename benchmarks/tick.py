"""The controller's tick: p50, p99, p99.9 and max of ``Controller.tick`` [us].

For each scenario, the readings the hardware delivers are recorded from one
closed-loop run of the scenario (its own decoupler, its sensors: values,
sample times and which paths are new at each tick). Each non-privileged
decoupler's :class:`mmnn.Controller` (``Controller.from_scenario`` with
that decoupler) is then fed those readings tick after tick, as a real cell
would feed it, and every ``tick`` is timed on its own
(``time.perf_counter_ns`` around the call; copying the readings in is not
timed). The controller runs open loop here, its torques go nowhere: the
cost of a tick does not depend on what it commands. The readings are taken
as the run's controller was handed them (before its tick cleared their
``fresh`` flags), and the replay of the scenario's own decoupler must
compute the run's torques bit for bit, or the benchmark stops: a replay
that feeds the controller something else times something else.

The percentiles are of all ticks after a warm-up (the first
``--warmup`` ticks, numba's loading among them). The replay runs with the
cyclic collector off, as ``mmnn control`` runs its loop, optionally pinned
to ``--cpu`` and under SCHED_FIFO at ``--priority`` (default 0: the normal
scheduler). The replay never sleeps, so under SCHED_FIFO the kernel's
real-time throttling (5 % of each second left to normal processes) stalls
it for about 50 ms once a second: that shows in ``max``, not in p99.9 of a
run of more than 20 s. This machine is shared: compare the percentiles of
one run with each other, and p50 across runs.

    python benchmarks/tick.py [--scenarios paper_a_realistic ur5_rtde]
        [--ticks 100000] [--priority 0] [--cpu N] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from mmnn import Controller
from mmnn.decouplers import DECOUPLERS
from mmnn.experiments import build_experiment, load_scenario
from mmnn.outputs import write_text_atomic
from mmnn.realtime.timing import no_collection, realtime_scheduling


def record_readings(scenario, ticks: int) -> tuple[list[list[tuple]], np.ndarray]:
    """What the hardware delivered at each of ``ticks`` ticks of one closed-loop run.

    Taken as the controller is handed them, after the sensors have measured
    and before the tick reads (and clears) them.

    Returns:
        Per tick, per channel, ``(value, t, fresh)`` copies of environment
        0; and the mini torques the run's controller computed from them,
        (ticks, n_mini) [N m].
    """
    experiment = build_experiment(scenario.with_duration(ticks * scenario.dt))
    sim = experiment.simulator
    sim.start(experiment.q0, experiment.v0, ticks * scenario.dt)
    side = sim.parts[0].side
    recorded, torques = [], []
    tick = side.tick

    def recording_tick(t, readings, strict=True):
        recorded.append(
            [
                (c.value[0].copy(), float(c.t[0]), bool(c.fresh[0]))
                for c in readings.channels()
            ]
        )
        torque = tick(t, readings, strict=strict)
        torques.append(np.array(torque, dtype=float).reshape(-1))
        return torque

    side.tick = recording_tick
    try:
        for _ in range(ticks):
            sim.step()
    finally:
        del side.tick
    return recorded, np.array(torques)


def time_ticks(
    controller: Controller, recorded: list, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Each tick's time [us] with the recorded readings fed in order.

    Returns:
        The times (ticks,) [us] and the torques computed (ticks, n_mini)
        [N m].
    """
    readings = controller.readings()
    channels = readings.channels()
    times = np.empty(len(recorded))
    torques = np.empty((len(recorded), controller.torque.shape[-1]))
    clock = time.perf_counter_ns
    for k, snapshot in enumerate(recorded):
        for channel, (value, t, fresh) in zip(channels, snapshot, strict=True):
            channel.value[0] = value
            channel.t[0] = t
            channel.fresh[0] = fresh
        start = clock()
        torque = controller.tick(k * dt, readings, strict=False)
        times[k] = clock() - start
        torques[k] = torque
    return times / 1e3, torques


def check_replay(kind: str, torques: np.ndarray, logged: np.ndarray) -> None:
    """Stop unless the replay computed the closed-loop run's torques, bit for bit.

    Raises:
        SystemExit: a torque differs (the replay does not feed the
            controller what the run did) or is not finite.
    """
    if not np.all(np.isfinite(torques)):
        raise SystemExit(f"{kind}: the replay's torques are not finite")
    if not np.array_equal(torques, logged):
        worst = float(np.max(np.abs(torques - logged)))
        raise SystemExit(
            f"{kind}: the replay's torques differ from the run's (by {worst:.3g} N m)"
        )
    print(f"  {kind}: the replay's torques equal the run's, bit for bit")


def percentiles(times: np.ndarray) -> dict[str, float]:
    """p50, p99, p99.9 and max [us]."""
    p50, p99, p999 = np.percentile(times, [50.0, 99.0, 99.9])
    return {
        "p50": float(p50),
        "p99": float(p99),
        "p99_9": float(p999),
        "max": float(times.max()),
    }


def main(argv=None) -> None:
    """Record, replay, print (and write) the percentiles."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--scenarios", nargs="+", default=["paper_a_realistic", "ur5_rtde"]
    )
    parser.add_argument("--ticks", type=int, default=100_000)
    parser.add_argument("--warmup", type=int, default=2_000)
    parser.add_argument("--priority", type=int, default=0, help="SCHED_FIFO, 1-99")
    parser.add_argument("--cpu", type=int, help="pin the replay to this processor")
    parser.add_argument("--json", type=Path, help="also write the table here")
    args = parser.parse_args(argv)
    kinds = [kind for kind, entry in DECOUPLERS.items() if not entry.privileged]
    table: dict = {}
    for name in args.scenarios:
        scenario = load_scenario(name)
        recorded, logged = record_readings(scenario, args.warmup + args.ticks)
        print(
            f"{scenario.name}: {args.ticks} ticks (after {args.warmup} warm-up) "
            f"at {1.0 / scenario.dt:g} Hz, readings of a closed-loop run with "
            f"{scenario.decoupler.kind}"
        )
        header = ("p50", "p99", "p99.9")
        print(f"  {'decoupler':18s}", *(f"{h:>8s}" for h in header), f"{'max':>9s} us")
        table[scenario.name] = {}
        for kind in kinds:
            own = kind == scenario.decoupler.kind
            controller = (
                Controller.from_scenario(scenario)
                if own
                else Controller.from_scenario(scenario, decoupler__type=kind)
            )
            with (
                realtime_scheduling(args.priority, args.cpu) as scheduling,
                no_collection(),
            ):
                times, torques = time_ticks(controller, recorded, scenario.dt)
            if own:
                check_replay(kind, torques, logged)
            times = times[args.warmup :]
            row = table[scenario.name][kind] = percentiles(times)
            print(
                f"  {kind:18s} {row['p50']:8.1f} {row['p99']:8.1f} "
                f"{row['p99_9']:8.1f} {row['max']:9.1f}"
            )
    print(f"ran under {scheduling}, the cyclic collector off")
    table["scheduling"] = scheduling
    if args.json is not None:
        write_text_atomic(args.json, json.dumps(table, indent=2) + "\n")
        print(f"written to {args.json}")


if __name__ == "__main__":
    main()
