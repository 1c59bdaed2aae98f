"""Preloaded by every local worker: Ctrl-C is the client's to handle.

A terminal's Ctrl-C reaches every process of its foreground group, the
local cluster's workers among them. Each would print its own
KeyboardInterrupt traceback (some sixty lines for ``mmnn paper``) while the
client, which owns the interrupt, stops them anyway: the client cancels
their tasks and closes the cluster (:mod:`mmnn.interrupts`). So a worker
ignores SIGINT; SIGTERM and SIGKILL still stop it, and it exits with its
nanny.
"""

from __future__ import annotations

import signal
import threading

if threading.current_thread() is threading.main_thread():
    signal.signal(signal.SIGINT, signal.SIG_IGN)
