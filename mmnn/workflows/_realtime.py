"""``mmnn serve`` and ``mmnn control``: the real loop, each side written to its output.

:func:`serve` plays a scenario's robot in wall-clock time
(:class:`mmnn.realtime.serve.ServedRobot`) and writes the true end-point
error of the run (the keys of ``mmnn run --no-baseline``), its log and the
loop's figures; :func:`control` runs the scenario's deployed controller
against it (:class:`mmnn.realtime.control.ControllerLoop`) and writes its
timing. Both write through :class:`mmnn.outputs.OutputDirectory`: complete
files, also after Ctrl-C (the run stops cleanly at the next step, then its
files are written).
"""

from __future__ import annotations

import gc
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import interrupts
from ..config import json_safe, to_table
from ..outputs import OutputDirectory, check_output_directory, write_text_atomic
from ..realtime.timing import (
    REALTIME_PRIORITY,
    check_cpu,
    check_priority,
    no_collection,
    realtime_scheduling,
)
from ._run import default_out, scenario_with


@dataclass
class ServeOutcome:
    """What :func:`serve` did: its ``metrics.json`` content and where it is."""

    metrics: dict
    out: Path

    @property
    def ended(self) -> str:
        """Why the run stopped (``"duration"``, ``"interrupted"``, ...)."""
        return self.metrics["realtime"]["ended"]

    def summary_lines(self) -> list[str]:
        """What the command prints."""
        m, rt = self.metrics, self.metrics["realtime"]
        lag = m["plant_lag_us"]
        lines = [f"{m['scenario']} served on {rt['host']}: ended by {rt['ended']}"]
        if m.get("rms_error_m") is not None:
            lines.append(
                f"  true end-point RMS {m['rms_error_m'] * 1e6:.4g} um, max "
                f"{m['max_error_m'] * 1e6:.4g} um over {m['window_s'][0]:g}-"
                f"{m['window_s'][1]:g} s"
            )
        lines += [
            f"  {rt['steps_played']} of {rt['steps_planned']} steps; plant lag p50 "
            f"{_us(lag['p50'])}, p99 {_us(lag['p99'])}, max {_us(lag['max'])}",
            f"  watchdog: {m['watchdog_holds']} holds, {m['watchdog_zeros']} zeros; "
            f"{rt['commands_late']} late commands; results in {self.out}/",
        ]
        return lines + _scheduling_lines(rt.get("scheduling"))


@dataclass
class ControlOutcome:
    """What :func:`control` did: its ``metrics.json`` content and where it is."""

    metrics: dict
    out: Path

    @property
    def ended(self) -> str:
        """Why the loop stopped (``"robot: duration"``, ``"interrupted"``, ...)."""
        return self.metrics["ended"]

    def summary_lines(self) -> list[str]:
        """What the command prints."""
        m = self.metrics
        tick, loop = m["tick_us"], m["loop_us"]
        return [
            f"{m['scenario']} controlled at {m['robot']}: ended by {m['ended']}",
            f"  {m['ticks']} ticks; tick p50 {_us(tick['p50'])}, p99.9 "
            f"{_us(tick['p99_9'])}, max {_us(tick['max'])}; loop p50 "
            f"{_us(loop['p50'])}, p99.9 {_us(loop['p99_9'])}",
            f"  deadline misses {m['deadline_misses']} of {m['deadline_ticks']} "
            f"(longest run {m['longest_miss_run']}); results in {self.out}/",
            *_scheduling_lines(m.get("scheduling")),
        ]


def _scheduling_lines(scheduling: dict | None) -> list[str]:
    """A warning line when the real-time priority asked for was refused."""
    if not scheduling or "refused" not in scheduling:
        return []
    return [
        f"  warning: ran under the normal scheduler ({scheduling['refused']}); "
        "deadline misses come with the machine's load (--priority 0 to ask for none)"
    ]


def _us(value) -> str:
    return "-" if value is None else f"{value:.0f} us"


def serve(
    scenario,
    out: str | Path | None = None,
    *,
    host: str = "127.0.0.1",
    duration: float | None = None,
    connect_timeout: float = 30.0,
    lockstep: bool = False,
    priority: int | None = None,
    cpu: int | None = None,
    ready: Callable | None = None,
) -> ServeOutcome:
    """Serve a scenario's robot until its duration, and write what it did.

    ``out`` gets ``metrics.json`` (the true end-point error over the
    metrics window, as ``mmnn run --no-baseline`` writes it, then
    ``watchdog_holds``, ``watchdog_zeros``, ``plant_lag_us`` and the
    ``realtime`` record) and ``timeseries.npz`` (the run's log).

    Args:
        scenario: a shipped scenario's name, a file, or a loaded scenario.
        out: the output directory (default ``results/serve/<name>``).
        host: the address to serve on (any loopback address).
        duration: the run time [s] (default: the scenario's).
        connect_timeout: how long to wait for the controller [s].
        lockstep: no wall clock: each step waits for its command (a check
            of the link against the simulation with a one-step delay).
        priority: the robot's SCHED_FIFO priority, 1-99, or 0 for the normal
            scheduler (default: ``timing.REALTIME_PRIORITY``), as
            :func:`mmnn.realtime.timing.realtime_scheduling` gets it;
            ``realtime.scheduling`` records what the run ran under.
        cpu: pin the loop to this processor (default: no pinning).
        ready: called with the robot once it listens (to say so).

    Raises:
        ConnectionTimeout: no controller came.
        KeyboardInterrupt: Ctrl-C before the run started (nothing written).
    """
    from ..realtime.serve import ServedRobot

    priority = REALTIME_PRIORITY if priority is None else check_priority(priority)
    cpu = check_cpu(cpu)
    scenario = scenario_with(scenario, duration=duration)
    out = check_output_directory(out or default_out("serve", scenario.name))
    with (
        realtime_scheduling(priority, cpu) as scheduling,
        ServedRobot(scenario, host, connect_timeout=connect_timeout) as robot,
    ):
        if ready is not None:
            ready(robot)
        with interrupts.deferred() as pending, no_collection():  # no 50 ms pauses
            peer = robot.wait_for_controller(pending)
            if peer is not None:
                result = robot.run(peer, pending, lockstep)
    result.realtime["scheduling"] = scheduling
    metrics, coupling = served_metrics(robot, result)
    with OutputDirectory(out, settings=to_table(scenario)) as output:
        write_text_atomic(
            output.staging / "metrics.json", json.dumps(metrics, indent=2) + "\n"
        )
        if result.log is not None and result.log.steps:
            extras = dict(result.series)
            if coupling is not None:
                extras["coupling"] = coupling
            result.log.save(output.staging / "timeseries.npz", extras)
    return ServeOutcome(metrics, out)


def served_metrics(robot, result) -> tuple[dict, np.ndarray | None]:
    """``metrics.json`` of a served run (see :func:`serve`), and its true coupling.

    The coupling, (steps, m) [m/s^2], is None when no step was played.
    """
    from ..analysis.coupling import coupling_and_flange_series
    from ..experiments.build import sensor_record
    from ..experiments.metrics import compute_metrics
    from ..experiments.runner import RunResult, result_summary

    experiment, log, rt = result.experiment, result.log, result.realtime
    out: dict = {}
    coupling = None
    if log is not None and log.steps:
        truth = experiment.plant.truth
        coupling, flange = coupling_and_flange_series(
            truth.model, log, truth.passive_names
        )
        start, stop = robot.scenario.metrics_window
        if stop > log.duration:  # stopped early: the window up to where it got
            stop = log.duration
            start = min(start, stop / 2)
            rt["metrics_window_clipped"] = True
        metrics = compute_metrics(log, (start, stop), coupling, flange)
        run = RunResult(
            robot.scenario, log, metrics, coupling, sensor=sensor_record(experiment)
        )
        out = result_summary(run)
    else:
        out = {"scenario": robot.scenario.name, "rms_error_m": None}
    if result.diverged is not None:
        out["diverged"] = {"t": result.diverged.t, "reason": result.diverged.reason}
    for key in ("watchdog_holds", "watchdog_zeros", "plant_lag_us"):
        out[key] = rt[key]
    out["realtime"] = rt
    return json_safe(out), coupling


def control(
    scenario,
    robot: str = "127.0.0.1",
    out: str | Path | None = None,
    *,
    duration: float | None = None,
    connect_timeout: float = 30.0,
    priority: int | None = None,
    cpu: int | None = None,
    ready: Callable | None = None,
) -> ControlOutcome:
    """Run a scenario's deployed controller against a served robot; write its timing.

    ``out`` gets ``metrics.json`` (``tick_us``, ``loop_us``,
    ``deadline_misses``, ``longest_miss_run``, ``reading_age_us``, ...)
    and ``timing.npz`` (the same per tick).

    Args:
        scenario: the robot's scenario (a name, a file, or loaded).
        robot: the robot's address.
        out: the output directory (default ``results/control/<name>``).
        duration: stop after this run time [s] (default: the robot's).
        connect_timeout: how long to wait for the robot [s].
        priority: the loop's SCHED_FIFO priority, 1-99, or 0 for the normal
            scheduler (default: ``timing.REALTIME_PRIORITY``), as
            :func:`mmnn.realtime.timing.realtime_scheduling` gets it;
            ``scheduling`` records what the loop ran under.
        cpu: pin the loop to this processor (default: no pinning).
        ready: called with the loop once it is connected.

    Raises:
        RealtimeError: ur_rtde missing, or the robot refused.
        ConnectionTimeout: no robot answered.
    """
    from ..realtime.control import ControllerLoop

    priority = REALTIME_PRIORITY if priority is None else check_priority(priority)
    cpu = check_cpu(cpu)
    scenario = scenario_with(scenario)
    out = check_output_directory(out or default_out("control", scenario.name))
    loop = ControllerLoop(scenario, robot, connect_timeout=connect_timeout)
    loop.warm_up()
    gc.collect()
    try:
        with (
            realtime_scheduling(priority, cpu) as scheduling,
            interrupts.deferred() as pending,
            no_collection(),
        ):
            welcome = loop.connect(pending)  # ur_rtde's receiver inherits it
            if welcome is not None:
                if ready is not None:
                    ready(loop)
                result = loop.run(pending, duration)
    finally:
        loop.close()
    result.metrics["scheduling"] = scheduling
    with OutputDirectory(out, settings=to_table(scenario)) as output:
        write_text_atomic(
            output.staging / "metrics.json",
            json.dumps(json_safe(result.metrics), indent=2) + "\n",
        )
        np.savez(output.staging / "timing.npz", **result.series)
    return ControlOutcome(result.metrics, out)
