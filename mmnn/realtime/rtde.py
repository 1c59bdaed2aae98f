"""UR's RTDE protocol: packets, types and outputs (served by :mod:`.rtde_server`).

RTDE (Real-Time Data Exchange, UR's "RTDE guide") runs over TCP on port
30004. Every packet is a big-endian ``uint16`` size (header included), a
``uint8`` type and a payload:

==========  =========================================  ==============================
type        request (client to robot)                  answer (robot to client)
==========  =========================================  ==============================
``V``       ``uint16`` protocol version (2)            ``uint8`` accepted
``v``       (empty)                                    4 x ``uint32``: major, minor,
                                                       bugfix, build
``O``       ``double`` frequency [Hz], then the        ``uint8`` recipe id, then one
            comma-separated output names               type per name, comma-separated
``I``       comma-separated input names                ``uint8`` recipe id (0 here)
                                                       and ``NOT_FOUND`` per name
``S``       (empty): start streaming                   ``uint8`` accepted
``P``       (empty): pause                             ``uint8`` accepted
``U``       (inputs: ignored here)                     ``uint8`` recipe id, then the
                                                       values of the recipe, in order
``M``       text message (logged)                      ``uint8`` length, message,
                                                       ``uint8`` length, source,
                                                       ``uint8`` warning level
==========  =========================================  ==============================

The types and their encodings (:data:`TYPES`): ``BOOL`` and ``UINT8`` one
byte, ``UINT32``, ``INT32`` four, ``UINT64`` and ``DOUBLE`` eight,
``VECTOR3D`` three doubles, ``VECTOR6D`` six, ``VECTOR6INT32`` and
``VECTOR6UINT32`` six 4-byte integers. A name the robot does not have is
answered ``NOT_FOUND`` (with recipe id 0, as UR's controller does).

``VECTOR6D`` carries six joints: a macro of more than six cannot be served
(:func:`check_joints`).
"""

from __future__ import annotations

import socket
import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property

from ..errors import RtdeError

#: RTDE's TCP port (fixed by the protocol: a client names only the host).
PORT = 30004

#: The protocol version served (frequency in the output setup).
PROTOCOL_VERSION = 2

#: The controller version reported (``v``): an e-Series controller (major
#: above 3, so that a client uses 500 Hz), recent enough that a client asks
#: for every output it knows.
CONTROLLER_VERSION = (5, 23, 0, 0)

#: Packet types (``ord`` of their letters).
REQUEST_PROTOCOL_VERSION = ord("V")
GET_URCONTROL_VERSION = ord("v")
TEXT_MESSAGE = ord("M")
DATA_PACKAGE = ord("U")
SETUP_OUTPUTS = ord("O")
SETUP_INPUTS = ord("I")
START = ord("S")
PAUSE = ord("P")

HEADER = struct.Struct(">HB")

#: Each RTDE type: its struct format and its number of values.
TYPES = {
    "BOOL": ("B", 1),
    "UINT8": ("B", 1),
    "UINT32": ("I", 1),
    "UINT64": ("Q", 1),
    "INT32": ("i", 1),
    "DOUBLE": ("d", 1),
    "VECTOR3D": ("3d", 3),
    "VECTOR6D": ("6d", 6),
    "VECTOR6INT32": ("6i", 6),
    "VECTOR6UINT32": ("6I", 6),
}

NOT_FOUND = "NOT_FOUND"


def _outputs() -> dict[str, str]:
    """The RTDE guide's outputs and their types."""
    table = {
        "timestamp": "DOUBLE",
        "target_q": "VECTOR6D",
        "target_qd": "VECTOR6D",
        "target_qdd": "VECTOR6D",
        "target_current": "VECTOR6D",
        "target_moment": "VECTOR6D",
        "actual_q": "VECTOR6D",
        "actual_qd": "VECTOR6D",
        "actual_current": "VECTOR6D",
        "actual_current_window": "VECTOR6D",
        "actual_current_as_torque": "VECTOR6D",
        "joint_control_output": "VECTOR6D",
        "actual_TCP_pose": "VECTOR6D",
        "actual_TCP_speed": "VECTOR6D",
        "actual_TCP_force": "VECTOR6D",
        "target_TCP_pose": "VECTOR6D",
        "target_TCP_speed": "VECTOR6D",
        "actual_digital_input_bits": "UINT64",
        "joint_temperatures": "VECTOR6D",
        "actual_execution_time": "DOUBLE",
        "robot_mode": "INT32",
        "joint_mode": "VECTOR6INT32",
        "safety_mode": "INT32",
        "safety_status": "INT32",
        "actual_tool_accelerometer": "VECTOR3D",
        "speed_scaling": "DOUBLE",
        "target_speed_fraction": "DOUBLE",
        "actual_momentum": "DOUBLE",
        "actual_main_voltage": "DOUBLE",
        "actual_robot_voltage": "DOUBLE",
        "actual_robot_current": "DOUBLE",
        "actual_joint_voltage": "VECTOR6D",
        "actual_digital_output_bits": "UINT64",
        "runtime_state": "UINT32",
        "elbow_position": "VECTOR3D",
        "elbow_velocity": "VECTOR3D",
        "robot_status_bits": "UINT32",
        "safety_status_bits": "UINT32",
        "analog_io_types": "UINT32",
        "standard_analog_input0": "DOUBLE",
        "standard_analog_input1": "DOUBLE",
        "standard_analog_output0": "DOUBLE",
        "standard_analog_output1": "DOUBLE",
        "io_current": "DOUBLE",
        "euromap67_input_bits": "UINT32",
        "euromap67_output_bits": "UINT32",
        "euromap67_24V_voltage": "DOUBLE",
        "euromap67_24V_current": "DOUBLE",
        "tool_mode": "UINT32",
        "tool_analog_input_types": "UINT32",
        "tool_analog_input0": "DOUBLE",
        "tool_analog_input1": "DOUBLE",
        "tool_output_voltage": "INT32",
        "tool_output_current": "DOUBLE",
        "tool_temperature": "DOUBLE",
        "tcp_force_scalar": "DOUBLE",
        "output_bit_registers0_to_31": "UINT32",
        "output_bit_registers32_to_63": "UINT32",
        "input_bit_registers0_to_31": "UINT32",
        "input_bit_registers32_to_63": "UINT32",
        "tool_output_mode": "UINT8",
        "tool_digital_output0_mode": "UINT8",
        "tool_digital_output1_mode": "UINT8",
        "payload": "DOUBLE",
        "payload_cog": "VECTOR3D",
        "payload_inertia": "VECTOR6D",
        "script_control_line": "UINT32",
        "ft_raw_wrench": "VECTOR6D",
        "joint_position_deviation_ratio": "DOUBLE",
        "collision_detection_ratio": "DOUBLE",
        "time_scale_source": "UINT32",
    }
    for i in range(64, 128):
        table[f"output_bit_register_{i}"] = "BOOL"
        table[f"input_bit_register_{i}"] = "BOOL"
    for i in range(48):
        table[f"output_int_register_{i}"] = "INT32"
        table[f"output_double_register_{i}"] = "DOUBLE"
        table[f"input_int_register_{i}"] = "INT32"
        table[f"input_double_register_{i}"] = "DOUBLE"
    return table


#: Every output a UR controller serves (the RTDE guide), and its type.
OUTPUTS = _outputs()

#: The joint vectors a served robot fills (the others are zeros).
JOINT_FIELDS = (
    "actual_q",
    "actual_qd",
    "target_q",
    "target_qd",
    "target_qdd",
    "actual_current",
    "actual_current_as_torque",
    "target_current",
    "target_moment",
)

#: The modes and status words of a robot that runs (the RTDE guide's codes):
#: ROBOT_MODE_RUNNING, JOINT_MODE_RUNNING, SAFETY_MODE_NORMAL, runtime state
#: PLAYING, status bits "power on" and "program running", safety bit
#: "normal mode", full speed.
RUNNING = {
    "robot_mode": (7,),
    "joint_mode": (253,) * 6,
    "safety_mode": (1,),
    "safety_status": (1,),
    "runtime_state": (2,),
    "robot_status_bits": (0b11,),
    "safety_status_bits": (0b1,),
    "speed_scaling": (1.0,),
    "target_speed_fraction": (1.0,),
}


def check_joints(n_macro: int) -> None:
    """Refuse a macro of more than six joints (``VECTOR6D`` carries six).

    Raises:
        RtdeError: ``n_macro`` > 6, with what to do instead.
    """
    if n_macro > 6:
        raise RtdeError(
            f"a macro of {n_macro} joints cannot be served over RTDE: its joint "
            "vectors (VECTOR6D) carry six; it is served over mmnn's UDP protocol "
            "(docs/real-loop.md), as an FCI-like interface"
        )


# -- packets --------------------------------------------------------------------


def encode_packet(kind: int, payload: bytes = b"") -> bytes:
    """One packet: ``uint16`` size (header included), ``uint8`` type, payload."""
    size = HEADER.size + len(payload)
    if size > 0xFFFF:
        raise RtdeError(f"an RTDE packet of {size} bytes exceeds 65535")
    return HEADER.pack(size, kind) + payload


def decode_packet(data: bytes) -> tuple[int, bytes, bytes]:
    """``(type, payload, rest)`` of the first whole packet in ``data``.

    Raises:
        RtdeError: ``data`` does not hold a whole packet.
    """
    if len(data) < HEADER.size:
        raise RtdeError(f"{len(data)} bytes are not an RTDE header")
    size, kind = HEADER.unpack_from(data)
    if size < HEADER.size or len(data) < size:
        raise RtdeError(f"an RTDE packet of size {size} in {len(data)} bytes")
    return kind, bytes(data[HEADER.size : size]), bytes(data[size:])


def read_packet(sock: socket.socket) -> tuple[int, bytes] | None:
    """The next packet from a stream socket, or None at its end."""
    header = _read_exactly(sock, HEADER.size)
    if header is None:
        return None
    size, kind = HEADER.unpack(header)
    if size < HEADER.size:
        raise RtdeError(f"an RTDE packet declares size {size}")
    payload = _read_exactly(sock, size - HEADER.size)
    if payload is None:
        return None
    return kind, payload


def _read_exactly(sock: socket.socket, n: int) -> bytes | None:
    chunks, have = [], 0
    while have < n:
        chunk = sock.recv(n - have)
        if not chunk:
            return None
        chunks.append(chunk)
        have += len(chunk)
    return b"".join(chunks)


def encode_protocol_request(version: int = PROTOCOL_VERSION) -> bytes:
    """``V``: the protocol version a client asks for."""
    return encode_packet(REQUEST_PROTOCOL_VERSION, struct.pack(">H", version))


def encode_accepted(kind: int, accepted: bool) -> bytes:
    """The answer to ``V``, ``S`` or ``P``: ``uint8`` accepted."""
    return encode_packet(kind, struct.pack(">B", 1 if accepted else 0))


def encode_controller_version(version: Sequence[int] = CONTROLLER_VERSION) -> bytes:
    """The answer to ``v``: major, minor, bugfix, build (``uint32`` each)."""
    return encode_packet(GET_URCONTROL_VERSION, struct.pack(">4I", *version))


def decode_controller_version(payload: bytes) -> tuple[int, int, int, int]:
    """The four ``uint32`` of a ``v`` answer."""
    return struct.unpack(">4I", payload[:16])


def encode_setup_outputs(frequency: float, names: Iterable[str]) -> bytes:
    """``O``: the frequency [Hz] and the output names a client asks for."""
    text = ",".join(names).encode("ascii")
    return encode_packet(SETUP_OUTPUTS, struct.pack(">d", frequency) + text)


def decode_setup_outputs(payload: bytes) -> tuple[float, list[str]]:
    """``(frequency, names)`` of an ``O`` request (protocol version 2)."""
    if len(payload) < 8:
        raise RtdeError("an output setup without its frequency")
    (frequency,) = struct.unpack_from(">d", payload)
    return frequency, _names(payload[8:])


def decode_setup_inputs(payload: bytes) -> list[str]:
    """The names of an ``I`` request."""
    return _names(payload)


def _names(text: bytes) -> list[str]:
    return [name.strip() for name in text.decode("ascii").split(",") if name.strip()]


def encode_setup_reply(kind: int, recipe_id: int, types: Sequence[str]) -> bytes:
    """The answer to ``O`` or ``I``: recipe id, one type per name."""
    return encode_packet(
        kind, struct.pack(">B", recipe_id) + ",".join(types).encode("ascii")
    )


def decode_setup_reply(payload: bytes) -> tuple[int, list[str]]:
    """``(recipe id, types)`` of an ``O`` or ``I`` answer."""
    return payload[0], payload[1:].decode("ascii").split(",")


def encode_text(message: str, source: str = "mmnn", level: int = 1) -> bytes:
    """``M``: a text message (version 2: message, source, warning level)."""
    text, origin = message.encode()[:255], source.encode()[:255]
    payload = bytes([len(text)]) + text + bytes([len(origin)]) + origin
    return encode_packet(TEXT_MESSAGE, payload + bytes([level]))


@dataclass(frozen=True)
class Recipe:
    """One output setup: its id, names and types, and their encoding.

    Attributes:
        recipe_id: the id the answer gave it (1 and up).
        names: the outputs, in the order they are packed.
        types: their RTDE types.
        frequency: what the client asked for [Hz].
    """

    recipe_id: int
    names: tuple[str, ...]
    types: tuple[str, ...]
    frequency: float

    @cached_property
    def layout(self) -> struct.Struct:
        """The data package's payload: the recipe id, then each value."""
        return struct.Struct(">B" + "".join(TYPES[t][0] for t in self.types))

    def pack(self, values: dict[str, tuple]) -> bytes:
        """A ``U`` package of ``values`` (per name, a tuple of its values)."""
        flat = [self.recipe_id]
        for name in self.names:
            flat.extend(values[name])
        return encode_packet(DATA_PACKAGE, self.layout.pack(*flat))

    def unpack(self, payload: bytes) -> dict[str, tuple]:
        """Per name, the values of a ``U`` package's payload (the client's side)."""
        flat = self.layout.unpack(payload)
        if flat[0] != self.recipe_id:
            raise RtdeError(f"data of recipe {flat[0]}, expected {self.recipe_id}")
        out, at = {}, 1
        for name, kind in zip(self.names, self.types, strict=True):
            count = TYPES[kind][1]
            out[name] = tuple(flat[at : at + count])
            at += count
        return out


def zero_state() -> dict[str, tuple]:
    """Every output at zero (its type's zero), then the modes of a running robot."""
    state = {}
    for name, kind in OUTPUTS.items():
        fmt, count = TYPES[kind]
        zero = 0.0 if fmt.endswith("d") else 0
        state[name] = (zero,) * count
    state.update(RUNNING)
    return state
