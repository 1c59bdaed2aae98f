"""An RTDE server of one robot's state: what a UR controller does on port 30004.

The packets and the outputs table are :mod:`.rtde`'s. :class:`RtdeServer`
serves every output of :data:`~.rtde.OUTPUTS`, with the values its owner
sets (:meth:`RtdeServer.update`) and zeros for the rest. It takes no inputs
(``I`` is answered ``NOT_FOUND``). It streams when its owner publishes a
sample (:meth:`RtdeServer.publish`: a served robot at its macro
interface's rate), whatever frequency the client asked for, and between
runs every :attr:`RtdeServer.idle_period` (the held state), so that a
client waiting for data is never left without.
"""

from __future__ import annotations

import logging
import socket
import struct
import threading
from collections.abc import Sequence

import numpy as np

from ..errors import RtdeError
from .rtde import (
    CONTROLLER_VERSION,
    DATA_PACKAGE,
    GET_URCONTROL_VERSION,
    NOT_FOUND,
    OUTPUTS,
    PAUSE,
    PORT,
    PROTOCOL_VERSION,
    REQUEST_PROTOCOL_VERSION,
    SETUP_INPUTS,
    SETUP_OUTPUTS,
    START,
    TEXT_MESSAGE,
    TYPES,
    Recipe,
    decode_setup_inputs,
    decode_setup_outputs,
    encode_accepted,
    encode_controller_version,
    encode_setup_reply,
    read_packet,
    zero_state,
)

log = logging.getLogger(__name__)


class _Client:
    """One connected client: its socket, recipe and state."""

    def __init__(self, sock: socket.socket, address):
        self.sock = sock
        self.address = address
        self.recipe: Recipe | None = None
        self.started = False
        self.lock = threading.Lock()
        self.closed = False
        self.requests: list[str] = []  # the types of packets received, in order

    def send(self, data: bytes) -> bool:
        with self.lock:
            if self.closed:
                return False
            try:
                self.sock.sendall(data)
            except OSError:
                self.closed = True
                return False
        return True


class RtdeServer:
    """An RTDE server of one robot's state (see the module docstring).

    Args:
        host: the address to listen on (any loopback address, for several
            robots on one machine).
        port: the TCP port (RTDE's 30004 unless testing).
        version: the controller version reported (major > 3: e-Series).
        idle_period: the period of the stream between runs [s].

    Attributes:
        clients: the clients connected so far.
        state: the values served, per output name (a tuple each).
    """

    def __init__(
        self,
        host: str,
        port: int = PORT,
        version: Sequence[int] = CONTROLLER_VERSION,
        idle_period: float = 0.002,
    ):
        self.host, self.port = host, int(port)
        self.version = tuple(int(v) for v in version)
        self.idle_period = float(idle_period)
        self.state = zero_state()
        self.clients: list[_Client] = []
        self._next_recipe = 1
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._idle = threading.Event()
        self._stop = threading.Event()
        self._listener: socket.socket | None = None
        self._threads: list[threading.Thread] = []

    # -- life ---------------------------------------------------------------

    def start(self) -> RtdeServer:
        """Listen, and serve every client that connects (threads)."""
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            listener.bind((self.host, self.port))
        except OSError as err:
            listener.close()
            raise RtdeError(
                f"cannot listen for RTDE on {self.host}:{self.port} "
                f"({err.strerror or err}); is another robot served there?"
            ) from err
        listener.listen(4)
        listener.settimeout(0.2)
        self._listener = listener
        self._spawn(self._accept, "rtde-accept")
        self._spawn(self._stream_idle, "rtde-idle")
        self._idle.set()
        return self

    def close(self) -> None:
        """Stop streaming, close every connection and the listener."""
        self._stop.set()
        self._idle.set()
        for client in list(self.clients):
            self._drop(client)
        if self._listener is not None:
            self._listener.close()
        for thread in self._threads:
            thread.join(timeout=1.0)

    def __enter__(self) -> RtdeServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def _spawn(self, target, name: str, *args) -> None:
        thread = threading.Thread(target=target, args=args, name=name, daemon=True)
        thread.start()
        self._threads.append(thread)

    # -- what the owner does --------------------------------------------------

    def update(self, **values) -> None:
        """Set outputs: per name, a number or a vector (padded with zeros to six)."""
        state = self.state
        for name, value in values.items():
            kind = OUTPUTS[name]
            count = TYPES[kind][1]
            if count == 1:
                state[name] = (value,)
            else:
                items = tuple(np.asarray(value, dtype=float).tolist())[:count]
                state[name] = items + (0.0,) * (count - len(items))

    def publish(self) -> int:
        """Send the state to every started client now; how many got it."""
        sent = 0
        for client in self.clients:
            if client.started and not client.closed:
                sent += client.send(client.recipe.pack(self.state))
        return sent

    def streaming(self, idle: bool) -> None:
        """Stream the held state every :attr:`idle_period` (True), or on publish."""
        if idle:
            self._idle.set()
        else:
            self._idle.clear()

    def wait_started(self, timeout: float) -> _Client | None:
        """The first client that started streaming, waiting up to ``timeout`` [s]."""
        with self._changed:
            self._changed.wait_for(self.started_client, timeout)
            return self.started_client()

    def started_client(self) -> _Client | None:
        """A client that is streaming, or None."""
        for client in self.clients:
            if client.started and not client.closed:
                return client
        return None

    def wait_disconnected(self, timeout: float) -> bool:
        """Wait until every client has gone (True), or ``timeout`` [s] passed."""
        with self._changed:
            return self._changed.wait_for(
                lambda: all(c.closed for c in self.clients), timeout
            )

    # -- the threads ----------------------------------------------------------

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                sock, address = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            client = _Client(sock, address)
            with self._changed:
                self.clients.append(client)
                self._changed.notify_all()
            self._spawn(self._serve, "rtde-client", client)

    def _stream_idle(self) -> None:
        while not self._stop.is_set():
            self._idle.wait()
            if self._stop.wait(self.idle_period):
                return
            if self._idle.is_set():
                self.publish()

    def _drop(self, client: _Client) -> None:
        with client.lock:
            client.closed = True
            client.started = False
            try:
                client.sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            client.sock.close()
        with self._changed:
            self._changed.notify_all()

    def _serve(self, client: _Client) -> None:
        """Answer one client's requests until it goes."""
        try:
            while not self._stop.is_set():
                packet = read_packet(client.sock)
                if packet is None:
                    break
                self._answer(client, *packet)
        except (OSError, RtdeError, struct.error, UnicodeDecodeError) as err:
            log.warning("RTDE client %s: %s", client.address, err)
        finally:
            self._drop(client)

    def _answer(self, client: _Client, kind: int, payload: bytes) -> None:
        client.requests.append(chr(kind))
        if kind == REQUEST_PROTOCOL_VERSION:
            (version,) = struct.unpack(">H", payload[:2])
            client.send(encode_accepted(kind, version == PROTOCOL_VERSION))
        elif kind == GET_URCONTROL_VERSION:
            client.send(encode_controller_version(self.version))
        elif kind == SETUP_OUTPUTS:
            frequency, names = decode_setup_outputs(payload)
            types = [OUTPUTS.get(name, NOT_FOUND) for name in names]
            missing = [n for n, t in zip(names, types, strict=True) if t == NOT_FOUND]
            if missing:
                log.warning("RTDE: outputs not served: %s", ", ".join(missing))
                recipe_id = 0
            else:
                with self._lock:
                    recipe_id = self._next_recipe
                    self._next_recipe = self._next_recipe % 255 + 1
                client.recipe = Recipe(recipe_id, tuple(names), tuple(types), frequency)
            client.send(encode_setup_reply(kind, recipe_id, types))
        elif kind == SETUP_INPUTS:
            names = decode_setup_inputs(payload)
            client.send(encode_setup_reply(kind, 0, [NOT_FOUND] * len(names)))
        elif kind == START:
            with self._changed:
                client.started = client.recipe is not None
                self._changed.notify_all()
            client.send(encode_accepted(kind, client.started))
        elif kind == PAUSE:
            client.started = False
            client.send(encode_accepted(kind, True))
        elif kind == TEXT_MESSAGE:
            log.info("RTDE client %s says: %r", client.address, payload)
        elif kind == DATA_PACKAGE:
            pass  # inputs: none is served
        else:
            log.warning("RTDE client %s: unknown packet type %d", client.address, kind)
