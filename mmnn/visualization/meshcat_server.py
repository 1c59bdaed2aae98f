"""meshcat's server, in a subprocess bound to the loopback interface only.

meshcat 0.3.2 builds a scene by sending commands over ZeroMQ to a server
process that keeps the scene tree and writes the static HTML. Its own
launcher binds ZeroMQ to 127.0.0.1 but starts the tornado web server with
``app.listen(port)``, which listens on every interface; the server here
passes ``address="127.0.0.1"`` as well, so nothing on another machine can
reach it. :class:`MeshcatServer` is a context manager: the process is
terminated and reaped on exit, also when recording fails.
"""

from __future__ import annotations

import contextlib
import io
import os
import selectors
import subprocess
import sys
import tempfile
import time
import warnings

from ..errors import InvalidParameter, MmnnError

LOOPBACK = "127.0.0.1"

# Run with ``python -c``: imports only meshcat's server, not mmnn. It exits
# when its parent dies (so a killed recording leaves no server behind).
_SERVER_SCRIPT = r"""
import os
import sys

import tornado.ioloop
from meshcat.servers import zmqserver


class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
    def make_app(self):
        app = super().make_app()
        listen = app.listen

        def listen_loopback(port, **kwargs):
            kwargs["address"] = "127.0.0.1"
            return listen(port, **kwargs)

        app.listen = listen_loopback
        return app


def exit_if_orphaned():
    if os.getppid() != parent:
        bridge.ioloop.stop()


parent = int(sys.argv[1])
bridge = LoopbackBridge(host="127.0.0.1")
tornado.ioloop.PeriodicCallback(exit_if_orphaned, 500).start()
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=" + bridge.web_url, flush=True)
bridge.run()
"""


class MeshcatServerError(MmnnError):
    """The meshcat server could not be started or stopped, or did not answer.

    Attributes:
        stderr: what the server process wrote on its error stream, if known.
    """

    def __init__(self, reason: str, stderr: str = ""):
        self.reason = reason
        self.stderr = stderr
        tail = f"; its stderr ends with:\n{stderr[-2000:]}" if stderr.strip() else ""
        super().__init__(f"meshcat server: {reason}{tail}")


class MeshcatServer:
    """meshcat's ZeroMQ + web server on 127.0.0.1, for one recording.

    Use it as a context manager::

        with MeshcatServer() as server:
            vis = server.visualizer()
            ...
            html = vis.static_html()

    Args:
        timeout: longest wait for the server to start or answer [s].

    Attributes:
        process: the server's :class:`subprocess.Popen`, once started.
        zmq_url: where it takes commands (``tcp://127.0.0.1:PORT``).
        web_url: where a browser could watch it live (``http://127.0.0.1:PORT``).
        returncode: the process's exit status after :meth:`close`.
    """

    def __init__(self, timeout: float = 60.0):
        if not timeout > 0:
            raise InvalidParameter("timeout", timeout, "must be positive [s]")
        self.timeout = float(timeout)
        self.process: subprocess.Popen | None = None
        self.zmq_url: str | None = None
        self.web_url: str | None = None
        self.returncode: int | None = None
        self._stderr = None
        self._visualizers: list = []
        self._pending = b""

    # -- life cycle ------------------------------------------------------------

    def __enter__(self) -> MeshcatServer:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def start(self) -> None:
        """Start the server and read the URLs it bound.

        Raises:
            MeshcatServerError: it exited early, did not report its URLs in
                time, or bound anything but 127.0.0.1.
        """
        if self.process is not None:
            return
        self._stderr = tempfile.TemporaryFile()
        self.process = subprocess.Popen(
            [sys.executable, "-u", "-c", _SERVER_SCRIPT, str(os.getpid())],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=self._stderr,
        )
        try:
            self.zmq_url = self._read_value("zmq_url")
            self.web_url = self._read_value("web_url")
            for url, scheme in ((self.zmq_url, "tcp"), (self.web_url, "http")):
                if not url.startswith(f"{scheme}://{LOOPBACK}:"):
                    raise MeshcatServerError(f"bound {url}, not {LOOPBACK}")
        except BaseException:
            self.close()
            raise

    def _read_value(self, key: str) -> str:
        """The value of the server's next ``key=value`` line on stdout."""
        process = self.process
        if process is None or process.stdout is None:
            raise MeshcatServerError("not started")
        fd = process.stdout.fileno()
        deadline = time.monotonic() + self.timeout
        with selectors.DefaultSelector() as selector:
            selector.register(fd, selectors.EVENT_READ)
            while True:
                # raw reads: a buffered readline would hide lines from select
                while b"\n" in self._pending:
                    raw, self._pending = self._pending.split(b"\n", 1)
                    line = raw.decode("utf-8", "replace").strip()
                    if line.startswith(f"{key}="):
                        return line.split("=", 1)[1]
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise MeshcatServerError(
                        f"no {key} after {self.timeout:g} s", self._stderr_text()
                    )
                if not selector.select(remaining):
                    continue
                chunk = os.read(fd, 4096)
                if not chunk:
                    process.wait()
                    raise MeshcatServerError(
                        f"exited with status {process.returncode} before "
                        f"reporting its {key}",
                        self._stderr_text(),
                    )
                self._pending += chunk

    def _stderr_text(self) -> str:
        if self._stderr is None:
            return ""
        self._stderr.seek(0)
        return self._stderr.read().decode("utf-8", "replace")

    def visualizer(self):
        """A :class:`meshcat.Visualizer` connected to this server.

        Its requests time out after :attr:`timeout` instead of blocking
        forever when the server dies.
        """
        with warnings.catch_warnings():
            # meshcat 0.3.2 imports pyzmq's deprecated zmq.eventloop.ioloop
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat
        import zmq

        if self.process is None or self.process.poll() is not None:
            raise MeshcatServerError("not running", self._stderr_text())
        with contextlib.redirect_stdout(io.StringIO()):  # it prints the URL
            vis = meshcat.Visualizer(zmq_url=self.zmq_url)
        socket = vis.window.zmq_socket
        socket.setsockopt(zmq.RCVTIMEO, int(1000 * self.timeout))
        socket.setsockopt(zmq.SNDTIMEO, int(1000 * self.timeout))
        socket.setsockopt(zmq.LINGER, 0)
        self._visualizers.append(vis)
        return vis

    def close(self) -> None:
        """Terminate the server (SIGTERM, then SIGKILL after 5 s) and reap it."""
        for vis in self._visualizers:
            with contextlib.suppress(Exception):
                vis.window.zmq_socket.close(linger=0)
        self._visualizers.clear()
        process = self.process
        if process is not None and self.returncode is None:
            if process.poll() is None:
                process.terminate()
                try:
                    process.wait(timeout=5.0)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()
            self.returncode = process.returncode
            if process.stdout is not None:
                process.stdout.close()
        if self._stderr is not None:
            self._stderr.close()
            self._stderr = None

    @property
    def pid(self) -> int | None:
        """Process id of the server, once started."""
        return None if self.process is None else self.process.pid

    @property
    def running(self) -> bool:
        """True while the server process is alive."""
        return self.process is not None and self.process.poll() is None
