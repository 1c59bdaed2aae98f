"""The robot's side of the link: its mini drives, commanded from another process.

A served robot (:mod:`.serve`) runs the one :class:`~mmnn.simulation.Simulator`
with a :class:`RemoteMini` as the mini's side. Its :meth:`RemoteMini.tick`,
called at every step boundary with what the sensor hardware delivered:

1. takes the newest command that arrived since the last boundary (the
   drives apply it over this step: the one-step actuation delay), or lets
   the :class:`DriveWatchdog` hold the last torque or zero it;
2. acknowledges each command received (on time, late or superseded);
3. publishes the macro's joint sample over RTDE when one was delivered
   (:class:`~.rtde_server.RtdeServer`), and sends the other delivered
   samples over mmnn's UDP protocol (:mod:`.udp`).

It computes nothing of the controller: the torques come from the
:class:`mmnn.Controller` in the other process.
"""

from __future__ import annotations

import math
import socket

import numpy as np

from ..errors import ConnectionTimeout, ProtocolError
from ..signals import Measurement, Readings
from .timing import now_ns
from .udp import COMMAND, END, HELLO, LATE, ON_TIME, SUPERSEDED, Protocol

#: Steps without a new command over which the drives hold the last torque;
#: at the next they zero it (FCI stops a robot after 20 missed ticks).
WATCHDOG_STEPS = 20


class DriveWatchdog:
    """The drives' rule when no command arrives: hold, then zero (FCI-like).

    Args:
        n_mini: mini joints.
        hold_steps: steps over which the last torque is held [steps].

    Attributes:
        torque: what the drives apply over this step, (n_mini,) [N m].
        holds: steps the last torque was held.
        zeros: steps the torque was zeroed (more than ``hold_steps`` in a row
            without a command).
    """

    def __init__(self, n_mini: int, hold_steps: int = WATCHDOG_STEPS):
        self.hold_steps = int(hold_steps)
        self.torque = np.zeros(n_mini)
        self.holds = self.zeros = 0
        self._missing = 0

    def take(self, torque) -> None:
        """A new command: apply ``torque`` [N m]."""
        self.torque[:] = torque
        self._missing = 0

    def missed(self) -> None:
        """A step without a new command."""
        self._missing += 1
        if self._missing <= self.hold_steps:
            self.holds += 1
        else:
            self.zeros += 1
            self.torque[:] = 0.0

    def stop(self) -> None:
        """Zero the torque (the run was stopped)."""
        self.torque[:] = 0.0


class RobotLink:
    """The robot's UDP endpoint and its RTDE server, during a run.

    Args:
        sock: the robot's UDP socket (bound to ``HOST:PORT``).
        peer: the controller's address.
        protocol: the cell's message layout.
        dt: control period [s].
        rtde: the RTDE server of the macro's joints, or None (they go in
            the states).
        macro_reference: the macro controller's joint reference (RTDE's
            ``target_q``, ``target_qd``, ``target_qdd``).
        macro_torque: a callable giving the torque the macro's drives
            applied over the last step, (n_macro,) [N m] (RTDE's
            ``actual_current`` at 1 A per N m).
        start_ns: the run clock's origin (:func:`~.timing.now_ns`) [ns].

    Attributes:
        ended: why the controller ended the run (``"interrupted"``, ...),
            or None.
        received: commands received; late: taken late; superseded: never
            applied.
    """

    def __init__(
        self,
        sock: socket.socket,
        peer,
        protocol: Protocol,
        dt: float,
        rtde=None,
        macro_reference=None,
        macro_torque=None,
        start_ns: int = 0,
    ):
        self.sock, self.peer, self.protocol = sock, peer, protocol
        self.dt = float(dt)
        self.rtde = rtde
        self.macro_reference = macro_reference
        self.macro_torque = macro_torque
        self.start_ns = int(start_ns)
        self.macro_t = math.nan  # the newest macro sample sent over RTDE [s]
        self.ended: str | None = None
        self.received = self.late = self.superseded = 0
        self.rejected = 0  # datagrams that were not commands of this run
        self._early: list = []  # commands received, not yet taken
        sock.setblocking(False)

    def commands(self) -> list:
        """``(sequence number, Command)`` received since the last call, in order."""
        while True:
            try:
                data, address = self.sock.recvfrom(65536)
            except BlockingIOError:
                break
            except ConnectionRefusedError:  # an earlier send found no one
                continue
            self._take(data, address)
        out, self._early = self._early, []
        return out

    def await_command(self, step: int, timeout_s: float) -> None:
        """Block until the command answering ``step``'s state came (lock-step runs).

        Raises:
            ConnectionTimeout: none within ``timeout_s`` [s].
        """
        self.sock.settimeout(timeout_s)
        try:
            while self.ended is None and not any(
                command.step >= step for _, command in self._early
            ):
                try:
                    data, address = self.sock.recvfrom(65536)
                except ConnectionRefusedError:
                    continue
                self._take(data, address)
        except TimeoutError as err:
            raise ConnectionTimeout(
                f"command for step {step}", timeout_s, "the controller is gone"
            ) from err
        finally:
            self.sock.setblocking(False)

    def _take(self, data: bytes, address) -> None:
        if address != self.peer:
            self.rejected += 1
            return
        try:
            kind, seq, message = self.protocol.decode(data)
        except ProtocolError:
            self.rejected += 1
            return
        if kind == COMMAND:
            self._early.append((seq, message))
        elif kind == END:
            self.ended = message.reason
        elif kind != HELLO:  # a repeated hello is answered by nothing
            self.rejected += 1

    def acknowledge(self, step: int, commands: list) -> object | None:
        """Acknowledge the commands received at boundary ``step``; the one taken.

        The newest is taken (on time if it answers the state of the step
        before, else late); the others were superseded.
        """
        if not commands:
            return None
        self.received += len(commands)
        for seq, command in commands[:-1]:
            self.superseded += 1
            self._send(self.protocol.ack(seq, command.step, step, SUPERSEDED))
        seq, command = commands[-1]
        status = ON_TIME if command.step == step - 1 else LATE
        self.late += status == LATE
        self._send(self.protocol.ack(seq, command.step, step, status))
        return command

    def send_state(self, step: int, t: float, readings: Readings) -> None:
        """Publish the macro's sample over RTDE (if any), then the state of ``step``."""
        macro = readings.macro_joints
        if self.rtde is not None and macro.fresh[0]:
            sample_t = float(macro.t[0])
            n = macro.q.shape[1]
            values = {
                "timestamp": sample_t,
                "actual_q": macro.q[0],
                "actual_qd": macro.v[0],
            }
            if self.macro_reference is not None:
                q_r, v_r, a_r = self.macro_reference.evaluate(sample_t)
                values.update(target_q=q_r[0], target_qd=v_r[0], target_qdd=a_r[0])
            if self.macro_torque is not None:
                values["actual_current"] = self.macro_torque()[:n]
            self.rtde.update(**values)
            self.rtde.publish()
            self.macro_t = sample_t
        clock = now_ns() - self.start_ns
        self._send(self.protocol.state(step, clock, self.macro_t, readings))

    def end(self, reason: str, step: int, text: str = "") -> None:
        """Tell the controller the run is over (sent twice: UDP may drop one)."""
        message = self.protocol.end(reason, step, text)
        self._send(message)
        self._send(message)

    def _send(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.peer)
        except (BlockingIOError, ConnectionRefusedError):
            pass  # the controller is gone or slow: the watchdog handles it


class RemoteMini:
    """The mini's side of a served robot: its drives, commanded over the link.

    It has the surface the simulator steps (``tick``, ``reset``,
    ``reference``, ``measurement``, ``correction``, ...), for one
    environment.

    Args:
        link: the robot's endpoint (:class:`RobotLink`), set before the run.
        n_macro: macro joints.
        n_mini: mini joints.
        task_dim: task dimension m.
        reference: the task reference (the true error is measured against
            it: the scenario's).
        imu: whether the cell has a base IMU.
        watchdog_steps: the drives' hold limit [steps].

    Attributes:
        measurement: the samples delivered so far, held (what the robot
            sent; the controller's own estimates stay in its process).
        correction: NN of the command applied, (1, m) [m/s^2] (the
            controller's report, logged).
        watchdog: the drives' rule without commands.
    """

    def __init__(
        self,
        link: RobotLink | None,
        n_macro: int,
        n_mini: int,
        task_dim: int,
        reference,
        imu: bool = False,
        watchdog_steps: int = WATCHDOG_STEPS,
    ):
        self.link = link
        self.n_env = 1
        self.n_macro, self.n_mini, self.task_dim = n_macro, n_mini, task_dim
        self.reference = reference
        self.weights = None
        self.n_singular = 0
        self.measurement = Measurement(n_macro, n_mini, task_dim, imu)
        self.correction = np.zeros((1, task_dim))
        self.filtered_error = np.zeros((1, task_dim))
        self.condition = np.ones(1)
        self.watchdog = DriveWatchdog(n_mini, watchdog_steps)
        self._torque = self.watchdog.torque[None]  # (1, n_mini), a view
        self._singular = np.zeros(1, dtype=bool)
        self._k = 0

    def reset(self) -> None:
        """Start a run: no command yet (zero torque), counters at zero."""
        self.watchdog = DriveWatchdog(self.n_mini, self.watchdog.hold_steps)
        self._torque = self.watchdog.torque[None]
        self.correction[:] = 0.0
        self.filtered_error[:] = 0.0
        self.condition[:] = 1.0
        self._k = 0

    def tick(self, t: float, readings: Readings, strict: bool = False) -> np.ndarray:
        """Step ``k``'s boundary: take the command, send the samples (module docstring).

        Returns:
            The torque the drives apply over this step, (1, n_mini) [N m].
        """
        k, link = self._k, self.link
        self._k = k + 1
        command = link.acknowledge(k, link.commands())
        if command is not None:
            self.watchdog.take(command.torque)
            self.correction[0] = command.correction
            self.filtered_error[0] = command.filtered_error
            self.condition[0] = command.condition
        elif k > 0:  # at step 0 no command can have come: zero, by design
            self.watchdog.missed()
        if link.ended is not None:
            self.watchdog.stop()
        link.send_state(k, t, readings)
        self._hold(readings)
        readings.consumed()
        return self._torque

    def _hold(self, readings: Readings) -> None:
        """Keep the delivered samples in :attr:`measurement` (for the log)."""
        meas, nm = self.measurement, self.n_macro
        macro, mini, end_point = (
            readings.macro_joints,
            readings.mini_joints,
            readings.end_point,
        )
        if macro.fresh[0]:
            meas.q[0, :nm], meas.v[0, :nm] = macro.q[0], macro.v[0]
        if mini.fresh[0]:
            meas.q[0, nm:], meas.v[0, nm:] = mini.q[0], mini.v[0]
        if end_point.fresh[0]:
            meas.x[0], meas.xd[0] = end_point.x[0], end_point.xd[0]

    def singular(self) -> np.ndarray:
        """Never singular here: the controller's process checks its Jacobian."""
        return self._singular

    def weight_groups(self) -> list:
        """Nothing learned on this side."""
        return [(0, 1, None)]

    def keep(self, rows) -> None:
        """One environment: nothing to drop."""
