"""mmnn's UDP protocol between a served robot and its controller.

What RTDE does not carry goes here: the mini's encoders, the end-point
tracker's samples, the base IMU (and the macro's joints when RTDE cannot
carry them: a macro of more than six joints), and, the other way, the
mini's drive commands. One datagram is one message, on ``HOST:`` :data:`PORT`
(the robot's); everything is big-endian, as RTDE.

Every message starts with an 8-byte header: ``char[2]`` :data:`MAGIC`,
``uint8`` :data:`VERSION`, ``uint8`` type (an ASCII letter), ``uint32``
sequence number (each sender counts its datagrams from 0). The payloads
(``docs/real-loop.md`` has the same tables):

- ``H`` hello (controller to robot): ``uint16`` n_macro, n_mini, task_dim,
  ``uint8`` imu, ``uint8[32]`` the scenario's digest
  (:func:`scenario_digest`), then the scenario's name (UTF-8).
- ``W`` welcome (robot to controller): ``double`` dt [s], ``uint32``
  steps of the run, ``uint16`` watchdog hold limit [steps], ``uint16``
  actuation delay [steps], ``uint16`` n_macro, n_mini, task_dim, ``uint8``
  imu, ``uint8`` macro path (0: RTDE, 1: this protocol), ``int64`` the
  robot's run clock at sending [ns] (negative: the run starts that much
  later), ``uint8`` lock-step (1: the robot waits for each command, no
  wall clock).
- ``R`` refused (robot to controller): the reason (UTF-8).
- ``S`` state (robot to controller, one per control step, sent at the
  step's boundary): ``uint32`` step k, ``int64`` the robot's run clock at
  sending [ns], ``double`` the time stamp of the newest macro sample sent
  over RTDE [s] (NaN: none), ``uint8`` mask of the samples that follow
  (bit i: path i of :data:`mmnn.signals.PATHS`); per sample, in that
  order, ``double`` the time it was taken [s] and the channel's values
  (``double`` each: macro ``q``, ``v``; mini ``q``, ``v``; end-point ``x``,
  ``xd``; IMU ``accel``, ``gyro``).
- ``C`` command (controller to robot): ``uint32`` the step whose state it
  answers, then ``double`` n_mini torques [N m], task_dim correction NN
  [m/s^2], task_dim filtered error [m/s], condition number (the last three
  for the robot's log only).
- ``A`` acknowledgement (robot to controller, one per command): ``uint32``
  the command's sequence number, ``uint32`` its step, ``uint32`` the step
  at whose boundary the robot took it, ``uint8`` status (:data:`ON_TIME`,
  :data:`LATE`, :data:`SUPERSEDED`).
- ``E`` end (either way): ``uint8`` reason (:data:`END_REASONS`),
  ``uint32`` the last step, then a text (UTF-8).
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
from dataclasses import dataclass

import numpy as np

from ..errors import ProtocolError
from ..signals import PATHS

#: The robot's UDP port.
PORT = 30044

MAGIC = b"MM"
VERSION = 1

HELLO, WELCOME, REFUSED, STATE, COMMAND, ACK, END = (ord(c) for c in "HWRSCAE")

#: Acknowledgement statuses: taken at the boundary after its step (applied
#: over the next step, the one-step actuation delay); taken at a later
#: boundary (a deadline miss); never applied (a newer command arrived
#: before the same boundary).
ON_TIME, LATE, SUPERSEDED = 0, 1, 2

#: End reasons, by code.
END_REASONS = ("duration", "interrupted", "diverged", "error", "timeout")

HEADER = struct.Struct(">2sBBI")
_HELLO = struct.Struct(">HHHB32s")
_WELCOME = struct.Struct(">dIHHHHHBBqB")
_STATE = struct.Struct(">IqdB")
_ACK = struct.Struct(">IIIB")
_END = struct.Struct(">BI")


def scenario_digest(scenario) -> bytes:
    """32 bytes that both sides must share: sha256 of the scenario's settings.

    Its duration and metrics window are left out: the robot decides how
    long it plays (``mmnn serve --duration``).
    """
    from ..config import to_table

    table = to_table(scenario)
    for key in ("source", "duration", "metrics_window"):
        table.pop(key, None)
    text = json.dumps(table, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).digest()


@dataclass(frozen=True)
class Hello:
    """``H``: what the controller runs."""

    n_macro: int
    n_mini: int
    task_dim: int
    imu: bool
    digest: bytes
    scenario: str


@dataclass(frozen=True)
class Welcome:
    """``W``: the run the robot will play."""

    dt: float
    steps: int
    watchdog_steps: int
    actuation_delay_steps: int
    n_macro: int
    n_mini: int
    task_dim: int
    imu: bool
    macro_over_udp: bool
    clock_ns: int
    lockstep: bool = False


@dataclass(frozen=True)
class State:
    """``S``: one step's delivered samples, ``{path: (t, values)}``."""

    step: int
    clock_ns: int
    macro_t: float
    samples: dict


@dataclass(frozen=True)
class Command:
    """``C``: the mini's torques for a step's state (and the controller's terms)."""

    step: int
    torque: tuple
    correction: tuple
    filtered_error: tuple
    condition: float


@dataclass(frozen=True)
class Ack:
    """``A``: when the robot took a command, and whether it was in time."""

    command: int
    step: int
    taken: int
    status: int


@dataclass(frozen=True)
class End:
    """``E``: the run is over (or stopped), and why."""

    reason: str
    step: int
    text: str


class Protocol:
    """Encoding and decoding for one cell's layout.

    Args:
        n_macro: macro joints.
        n_mini: mini joints.
        task_dim: task dimension m.
        imu: whether the cell has a base IMU.
        macro_over_udp: the macro's joints come in states (not over RTDE).

    Attributes:
        widths: per path of :data:`~mmnn.signals.PATHS`, the number of
            values of its samples (0: not sent here).
    """

    def __init__(
        self,
        n_macro: int,
        n_mini: int,
        task_dim: int,
        imu: bool = False,
        macro_over_udp: bool = False,
    ):
        self.n_macro, self.n_mini, self.task_dim = n_macro, n_mini, task_dim
        self.imu, self.macro_over_udp = bool(imu), bool(macro_over_udp)
        self.widths = (
            2 * n_macro if macro_over_udp else 0,
            2 * n_mini,
            2 * task_dim,
            6 if imu else 0,
        )
        self._samples = [
            struct.Struct(f">{1 + w}d") if w else None for w in self.widths
        ]
        self._buffers = [np.empty(1 + w, dtype=">f8") for w in self.widths]
        self._command = struct.Struct(f">I{n_mini + 2 * task_dim + 1}d")
        self._seq = 0

    @classmethod
    def of(cls, welcome: Welcome) -> Protocol:
        """The protocol a welcome describes."""
        return cls(
            welcome.n_macro,
            welcome.n_mini,
            welcome.task_dim,
            welcome.imu,
            welcome.macro_over_udp,
        )

    # -- the header -------------------------------------------------------------

    def _header(self, kind: int) -> bytes:
        seq = self._seq
        self._seq = (seq + 1) & 0xFFFFFFFF
        return HEADER.pack(MAGIC, VERSION, kind, seq)

    @property
    def sent(self) -> int:
        """Datagrams encoded so far (the next sequence number)."""
        return self._seq

    # -- encoding ---------------------------------------------------------------

    def hello(self, digest: bytes, scenario: str) -> bytes:
        """``H`` for this layout."""
        return (
            self._header(HELLO)
            + _HELLO.pack(self.n_macro, self.n_mini, self.task_dim, self.imu, digest)
            + scenario.encode()
        )

    def welcome(
        self,
        dt: float,
        steps: int,
        watchdog_steps: int,
        actuation_delay_steps: int,
        clock_ns: int,
        lockstep: bool = False,
    ) -> bytes:
        """``W`` for this layout."""
        return self._header(WELCOME) + _WELCOME.pack(
            dt,
            steps,
            watchdog_steps,
            actuation_delay_steps,
            self.n_macro,
            self.n_mini,
            self.task_dim,
            self.imu,
            self.macro_over_udp,
            clock_ns,
            lockstep,
        )

    def refused(self, reason: str) -> bytes:
        """``R`` with its reason."""
        return self._header(REFUSED) + reason.encode()

    def state(self, step: int, clock_ns: int, macro_t: float, readings) -> bytes:
        """``S`` of the fresh samples of ``readings`` (environment 0)."""
        mask, parts = 0, []
        for i, path in enumerate(PATHS):
            layout = self._samples[i]
            if layout is None:
                continue
            channel = getattr(readings, path)
            if channel is None or not channel.fresh[0]:
                continue
            mask |= 1 << i
            buffer = self._buffers[i]  # big-endian doubles: time stamp, values
            buffer[0] = channel.t[0]
            buffer[1:] = channel.value[0]
            parts.append(buffer.tobytes())
        head = self._header(STATE) + _STATE.pack(step, clock_ns, macro_t, mask)
        return head + b"".join(parts)

    def command(
        self, step: int, torque, correction, filtered_error, condition: float
    ) -> bytes:
        """``C`` for the state of ``step``."""
        return self._header(COMMAND) + self._command.pack(
            step, *torque, *correction, *filtered_error, condition
        )

    def ack(self, command: int, step: int, taken: int, status: int) -> bytes:
        """``A`` of command number ``command``."""
        return self._header(ACK) + _ACK.pack(command, step, taken, status)

    def end(self, reason: str, step: int, text: str = "") -> bytes:
        """``E``: ``reason`` one of :data:`END_REASONS`."""
        code = END_REASONS.index(reason)
        return self._header(END) + _END.pack(code, max(step, 0)) + text.encode()

    # -- decoding ---------------------------------------------------------------

    def decode(self, data: bytes) -> tuple[int, int, object]:
        """``(type, sequence number, message)`` of a datagram.

        Raises:
            ProtocolError: not this protocol, another version, a type
                unknown or a payload of the wrong size.
        """
        if len(data) < HEADER.size:
            raise ProtocolError(f"a datagram of {len(data)} bytes has no header")
        magic, version, kind, seq = HEADER.unpack_from(data)
        if magic != MAGIC:
            raise ProtocolError(f"not an mmnn datagram (magic {magic!r})")
        if version != VERSION:
            raise ProtocolError(
                f"protocol version {version}, this side speaks {VERSION}"
            )
        body = memoryview(data)[HEADER.size :]
        try:
            return kind, seq, self._decode(kind, body)
        except (struct.error, UnicodeDecodeError) as err:
            raise ProtocolError(f"a {chr(kind)!r} message: {err}") from err

    def _decode(self, kind: int, body: memoryview):
        if kind == STATE:
            step, clock, macro_t, mask = _STATE.unpack_from(body)
            at, samples = _STATE.size, {}
            for i, path in enumerate(PATHS):
                if not mask >> i & 1:
                    continue
                layout = self._samples[i]
                if layout is None:
                    raise ProtocolError(f"a state carries {path}, not in this layout")
                values = layout.unpack_from(body, at)
                at += layout.size
                samples[path] = (values[0], values[1:])
            if at != len(body):
                raise ProtocolError(f"a state of {len(body)} bytes, {at} expected")
            return State(step, clock, macro_t, samples)
        if kind == COMMAND:
            values = self._command.unpack(body)
            n, m = self.n_mini, self.task_dim
            return Command(
                values[0],
                values[1 : 1 + n],
                values[1 + n : 1 + n + m],
                values[1 + n + m : 1 + n + 2 * m],
                values[-1],
            )
        if kind == ACK:
            return Ack(*_ACK.unpack(body))
        if kind == END:
            code, step = _END.unpack_from(body)
            reason = END_REASONS[code] if code < len(END_REASONS) else "error"
            return End(reason, step, bytes(body[_END.size :]).decode())
        if kind == HELLO:
            n_macro, n_mini, task_dim, imu, digest = _HELLO.unpack_from(body)
            name = bytes(body[_HELLO.size :]).decode()
            return Hello(n_macro, n_mini, task_dim, bool(imu), digest, name)
        if kind == WELCOME:
            v = _WELCOME.unpack(body)
            return Welcome(*v[:7], bool(v[7]), bool(v[8]), v[9], bool(v[10]))
        if kind == REFUSED:
            return bytes(body).decode()
        raise ProtocolError(f"unknown message type {kind}")


def nan_if_none(t: float | None) -> float:
    """A time stamp for a state's macro field: NaN for none."""
    return math.nan if t is None else float(t)
