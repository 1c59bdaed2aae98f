"""Preloaded by every local worker: Ctrl-C is the client's to handle.

So is the one-line notice that the kernels compile on a first run: the
client that started the cluster gave it (:func:`mmnn._jit.announce_compilation`).
A Python warning a worker's run raises is one line on stderr, as in the
client (:mod:`mmnn.terminal`), each kind once per worker.

A terminal's Ctrl-C reaches every process of its foreground group, the
local cluster's workers among them. Each would print its own
KeyboardInterrupt traceback (some sixty lines for ``mmnn paper``) while the
client, which owns the interrupt, stops them anyway: the client cancels
their tasks and closes the cluster (:mod:`mmnn.interrupts`). So a worker
ignores SIGINT (:func:`dask_setup`, Dask's preload hook); SIGTERM and
SIGKILL still stop it, and it exits with its nanny.
"""

from __future__ import annotations

import signal
import threading


def dask_setup(worker) -> None:
    """Dask's preload hook, run as the worker starts: ignore SIGINT there.

    Also: no compile notice of its own, a warning in one line. Only then:
    importing this module anywhere else (a test that walks the package)
    leaves the importing process's Ctrl-C and warnings alone.
    """
    import warnings

    from .._jit import announced_elsewhere
    from ..terminal import show_warning

    announced_elsewhere()
    warnings.showwarning = show_warning
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
