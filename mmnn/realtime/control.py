"""The deployed controller against a served robot (``mmnn control``).

The scenario's :class:`mmnn.Controller` (:meth:`~mmnn.Controller.from_scenario`)
runs in its own process, as it would on a cell's mini computer:

- the macro's joints come through ur_rtde's ``RTDEReceiveInterface`` (PyPI
  ``ur-rtde``, ``pip install 'mmnn[rtde]'``), the other samples in the
  robot's UDP states (:mod:`.udp`);
- it ticks once per state, at the robot's control rate in wall-clock time,
  and answers each with a command; of the states that queued up while it
  was late, the last :data:`CATCH_UP` are ticked too, in order (its filters
  see their samples, as in simulation), and only the newest is answered
  (the older ones are misses);
- before it connects it warms up (every compiled kernel compiled, every
  buffer allocated: a few hundred ticks on the scenario's start, then
  :meth:`~mmnn.Controller.reset`) and moves what exists to the collector's
  permanent generation with the collector off (:func:`.timing.no_collection`).

A deadline miss is a tick whose command the robot did not take at the
boundary after its state (its acknowledgement says late or superseded, or
none came, or the state was never answered). ``docs/real-loop.md`` has the
figures' definitions.
"""

from __future__ import annotations

import math
import socket
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConnectionTimeout, ProtocolError, RealtimeError
from ..signals import PATHS
from . import rtde, udp
from .timing import (
    longest_run,
    now_ns,
    percentiles,
    tighten_timer_slack,
    yield_processor,
)

#: Warm-up ticks before connecting.
WARM_UP_TICKS = 300

#: How long the controller waits for the macro's RTDE sample a state
#: announces before ticking with the one it holds [s].
MACRO_WAIT_S = 300e-6

#: At most this many queued states before the newest are ticked (not
#: answered) when the controller was late.
CATCH_UP = 2

#: Without any datagram for this long, the robot is taken as gone [s].
SILENCE_S = 2.0


def rtde_receive_interface():
    """ur_rtde's ``RTDEReceiveInterface`` class.

    Raises:
        RealtimeError: ur_rtde is not installed, with how to install it.
    """
    try:
        from rtde_receive import RTDEReceiveInterface
    except ImportError as err:
        raise RealtimeError(
            "mmnn control reads the macro through ur_rtde, which is not installed: "
            "pip install 'mmnn[rtde]' (ur-rtde 1.6)"
        ) from err
    return RTDEReceiveInterface


@dataclass
class ControlResult:
    """What a controller's run did.

    Attributes:
        ended: why it stopped: ``"robot: <reason>"`` (the robot's end
            message: ``duration``, ``interrupted``, ...), ``"interrupted"``
            (Ctrl-C here), ``"timeout"`` (the robot went silent).
        metrics: the loop's figures (``metrics.json``).
        series: per step, ``tick_us``, ``loop_us``, ``status`` (the
            acknowledgement's, -1 for none) and ``age_<path>_us``
            (``timing.npz``).
    """

    ended: str
    metrics: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict)


class ControllerLoop:
    """The scenario's controller in wall-clock time against a served robot.

    Args:
        scenario: the loaded scenario (the robot's, without its duration).
        robot: the robot's address.
        port: the robot's UDP port (RTDE's is 30004, as ur_rtde requires).
        connect_timeout: how long to wait for the robot [s].
    """

    def __init__(
        self,
        scenario,
        robot: str = "127.0.0.1",
        port: int = udp.PORT,
        connect_timeout: float = 30.0,
    ):
        from ..controllers import Controller

        self.scenario = scenario
        self.robot, self.port = robot, int(port)
        self.connect_timeout = float(connect_timeout)
        self.controller = Controller.from_scenario(scenario)
        self.readings = self.controller.readings()
        readings = self.readings
        self.n_macro = readings.macro_joints.q.shape[1]
        self.n_mini = readings.mini_joints.q.shape[1]
        self.task_dim = readings.end_point.x.shape[1]
        self.imu = readings.imu is not None
        self.macro_over_udp = self.n_macro > 6  # the robot's rule too
        self.protocol = udp.Protocol(
            self.n_macro, self.n_mini, self.task_dim, self.imu, self.macro_over_udp
        )
        self.receiver = None
        self.sock: socket.socket | None = None
        self.welcome: udp.Welcome | None = None

    # -- before connecting -----------------------------------------------------

    def warm_up(self, ticks: int = WARM_UP_TICKS) -> None:
        """Tick on the scenario's start state, then forget it (JIT, buffers)."""
        controller, readings = self.controller, self.readings
        q0 = np.asarray(self.scenario.initial.q, dtype=float)
        x_r = controller.reference.evaluate(0.0)[0][0]
        dt = self.scenario.dt
        for k in range(ticks):
            t = k * dt
            readings.macro_joints.receive(
                t, q=q0[: self.n_macro], v=np.zeros(self.n_macro)
            )
            readings.mini_joints.receive(
                t, q=q0[self.n_macro :], v=np.zeros(self.n_mini)
            )
            readings.end_point.receive(t, x=x_r, xd=np.zeros(self.task_dim))
            if readings.imu is not None:
                readings.imu.receive(t, accel=np.zeros(3), gyro=np.zeros(3))
            controller.tick(t, readings, strict=False)
            self.protocol.command(
                k,
                controller.torque[0],
                controller.correction[0],
                controller.filtered_error[0],
                float(controller.condition[0]),
            )
        controller.reset()
        readings.consumed()
        self.protocol = udp.Protocol(
            self.n_macro, self.n_mini, self.task_dim, self.imu, self.macro_over_udp
        )

    # -- connecting --------------------------------------------------------------

    def connect(self, pending: list | None = None) -> udp.Welcome | None:
        """RTDE first, then hello until the robot's welcome (None: a signal came).

        Raises:
            RealtimeError: ur_rtde missing, RTDE refused, or the robot
                refused this controller (another cell or scenario).
            ConnectionTimeout: no welcome within the timeout.
        """
        deadline = now_ns() + int(self.connect_timeout * 1e9)
        if not self.macro_over_udp:
            interface = rtde_receive_interface()
            frequency = 500.0  # the client's own e-Series rate; the robot's rules
            while self.receiver is None:
                try:
                    self.receiver = interface(self.robot, frequency)
                except RuntimeError as err:  # not listening yet: try again
                    if pending:
                        return None
                    if now_ns() > deadline:
                        raise ConnectionTimeout(
                            f"RTDE at {self.robot}:{rtde.PORT} ({err})",
                            self.connect_timeout,
                            "is `mmnn serve` running there?",
                        ) from err
                    time.sleep(0.5)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.connect((self.robot, self.port))
        self.sock = sock
        hello = self.protocol.hello(
            udp.scenario_digest(self.scenario), self.scenario.name
        )
        while now_ns() < deadline and not pending:
            try:
                sock.send(hello)
            except ConnectionRefusedError:
                pass
            sock.settimeout(0.2)
            try:
                data = sock.recv(65536)
            except (TimeoutError, ConnectionRefusedError):
                continue
            kind, _, message = self.protocol.decode(data)
            if kind == udp.REFUSED:
                raise RealtimeError(f"the robot at {self.robot} refused: {message}")
            if kind == udp.WELCOME:
                self.welcome = message
                return message
        if pending:
            return None
        raise ConnectionTimeout(
            f"welcome from the robot at {self.robot}:{self.port}/udp",
            self.connect_timeout,
            "is `mmnn serve` running there?",
        )

    def close(self) -> None:
        """Disconnect RTDE, close the socket."""
        if self.receiver is not None:
            try:
                self.receiver.disconnect()
            except RuntimeError:
                pass
            self.receiver = None
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    # -- the run -----------------------------------------------------------------

    def run(
        self, pending: list | None = None, duration: float | None = None
    ) -> ControlResult:
        """Tick once per state until the robot's end (or Ctrl-C, or silence).

        Args:
            pending: signals received (:func:`mmnn.interrupts.deferred`).
            duration: stop after the state of this run time [s] (the robot
                is told, and stops too); None: as long as the robot plays.
        """
        tighten_timer_slack()
        welcome, sock, protocol = self.welcome, self.sock, self.protocol
        controller, readings = self.controller, self.readings
        steps, dt = welcome.steps, welcome.dt
        stop_at = steps if duration is None else min(round(duration / dt), steps)
        # lock-step: no deadline, the announced macro sample is always awaited
        wait_s = SILENCE_S if welcome.lockstep else MACRO_WAIT_S
        tick_us = np.full(steps, np.nan)
        loop_us = np.full(steps, np.nan)
        ages = {p: np.full(steps, np.nan) for p in PATHS[:3]}
        status = np.full(steps, -1, dtype=np.int64)
        receiver = self.receiver
        macro_t = -math.inf  # the newest macro sample read [s]
        sock.settimeout(0.1)
        silent_since = now_ns()
        ended, last, catch_up = None, -1, 0
        while ended is None:
            if pending:
                pending.clear()
                ended = "interrupted"
                self._send_end("interrupted", last, "Ctrl-C on the controller")
                break
            try:
                data = sock.recv(65536)
            except (TimeoutError, ConnectionRefusedError):
                if (now_ns() - silent_since) * 1e-9 > SILENCE_S:
                    ended = "timeout"
                continue
            arrived = silent_since = now_ns()
            states = []  # (state, arrival) in order
            sock.setblocking(False)
            while data is not None:
                try:
                    kind, _, message = protocol.decode(data)
                except ProtocolError:
                    kind = None
                if kind == udp.STATE and 0 <= message.step < steps:
                    states.append((message, arrived))
                elif kind == udp.ACK:
                    if 0 <= message.step < steps:
                        status[message.step] = message.status
                elif kind == udp.END:
                    ended = f"robot: {message.reason}"
                try:
                    data = sock.recv(65536)
                    arrived = now_ns()
                except (BlockingIOError, ConnectionRefusedError):
                    data = None
            sock.settimeout(0.1)
            if ended is not None:
                continue
            # The last states that queued up while the controller was late
            # (at most CATCH_UP before the newest) are ticked in order: its
            # filters and differences see their samples, as in simulation.
            # Only the newest is answered: the older ones are misses. More
            # would make a late controller later still.
            states = states[-(CATCH_UP + 1) :]
            for i, (state, state_arrived) in enumerate(states):
                k = state.step
                newest = i == len(states) - 1
                for path, (sample_t, values) in state.samples.items():
                    channel = getattr(readings, path)
                    channel.value[0] = values
                    channel.t[0] = sample_t
                    channel.fresh[0] = True
                if receiver is not None and newest:  # RTDE holds the newest only
                    macro_t = self._read_macro(receiver, state.macro_t, macro_t, wait_s)
                # the robot's run clock now: its stamp on the state, plus the
                # time since it arrived (the processes' clocks are not compared)
                now_run = (state.clock_ns + now_ns() - state_arrived) * 1e-9
                for path, table in ages.items():
                    table[k] = (now_run - getattr(readings, path).t[0]) * 1e6
                began = now_ns()
                torque = controller.tick(k * dt, readings, strict=False)
                tick_us[k] = (now_ns() - began) * 1e-3
                if not newest:
                    catch_up += 1
                    continue
                sock.send(
                    protocol.command(
                        k,
                        torque,
                        controller.correction[0],
                        controller.filtered_error[0],
                        float(controller.condition[0]),
                    )
                )
                loop_us[k] = (now_ns() - state_arrived) * 1e-3
                last = k
            if states and last + 1 >= stop_at and stop_at < steps:
                ended = "duration"
                self._send_end("duration", last, "the controller's --duration")
        series = {"tick_us": tick_us, "loop_us": loop_us, "status": status}
        series.update({f"age_{p}_us": v for p, v in ages.items()})
        metrics = self._metrics(tick_us, loop_us, ages, status, last)
        metrics["catch_up_ticks"] = catch_up
        metrics["ended"] = ended
        return ControlResult(ended, metrics, series)

    def _send_end(self, reason: str, step: int, text: str) -> None:
        try:
            self.sock.send(self.protocol.end(reason, step, text))
        except ConnectionRefusedError:
            pass  # the robot is gone

    def _read_macro(
        self, receiver, announced: float, held: float, wait_s: float
    ) -> float:
        """The macro's newest RTDE sample into the readings; its time stamp [s].

        Waits up to ``wait_s`` [s] for the sample the state announces (it
        left the robot with the state, over TCP).
        """
        if not math.isnan(announced) and announced > held:
            give_up = now_ns() + int(wait_s * 1e9)
            while receiver.getTimestamp() < announced and now_ns() < give_up:
                yield_processor()  # ur_rtde's thread needs the processor
        stamp = receiver.getTimestamp()
        if stamp > held:
            n = self.n_macro
            self.readings.macro_joints.receive(
                stamp,
                q=receiver.getActualQ()[:n],
                v=receiver.getActualQd()[:n],
            )
            return stamp
        return held

    def _metrics(self, tick_us, loop_us, ages, status, last: int) -> dict:
        """``metrics.json``: the loop's percentiles, misses and reading ages."""
        # the last state's command can never be applied: ticks before it count
        counted = status[: max(last, 0)]
        missed = counted != udp.ON_TIME
        keys = ("p50", "p99", "p99_9", "max")
        return {
            "scenario": self.scenario.name,
            "robot": self.robot,
            "ticks": int(np.count_nonzero(np.isfinite(tick_us))),
            "steps_planned": int(status.size),
            "tick_us": percentiles(tick_us, keys),
            "loop_us": percentiles(loop_us, keys),
            "deadline_misses": int(np.count_nonzero(missed)),
            "deadline_ticks": int(counted.size),
            "late": int(np.count_nonzero(counted == udp.LATE)),
            "superseded": int(np.count_nonzero(counted == udp.SUPERSEDED)),
            "unacknowledged": int(np.count_nonzero(counted == -1)),
            "longest_miss_run": longest_run(missed),
            "reading_age_us": {p: percentiles(v) for p, v in ages.items()},
            "macro_interface": "udp" if self.macro_over_udp else "rtde",
            "supervisor": self.controller.report().get("supervisor"),
        }
