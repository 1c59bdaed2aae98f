"""Ctrl-C and SIGTERM: what runs when a command is stopped, and what it says.

A command stopped by SIGINT (Ctrl-C) or SIGTERM (``timeout``, a batch
system, ``kill``) unwinds as a :class:`KeyboardInterrupt` (SIGTERM as its
subclass :class:`Terminated`), so that every cleanup runs: staging
directories are discarded (:mod:`mmnn.outputs`), clusters closed, locks
released. Its exit code is 128 plus the signal's number (130, 143).

What the files hold then is said in one line (:func:`message`): the
library records it as it goes (:func:`record_output` for each output
directory, :func:`note` for anything else, e.g. the runs a study kept).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where SIGINT raises KeyboardInterrupt."""

    signal = signal.SIGTERM


#: What became of each output directory in this command: path -> state
#: (``"new"``, ``"previous"``, ``"empty"`` or ``"incomplete"``).
_OUTPUTS: dict[str, str] = {}
#: Further sentences for the interrupt message, in order.
_NOTES: list[str] = []


def reset() -> None:
    """Forget what was recorded (at the start of a command)."""
    _OUTPUTS.clear()
    _NOTES.clear()


def record_output(path, state: str) -> None:
    """What output directory ``path`` holds now (see :data:`_OUTPUTS`)."""
    _OUTPUTS[str(path)] = state


def note(text: str) -> None:
    """A sentence for the message of an interrupt (replaces an equal one)."""
    if text not in _NOTES:
        _NOTES.append(text)


def exit_code(err: BaseException) -> int:
    """128 + the signal's number: 143 for SIGTERM, else 130 (SIGINT)."""
    return 128 + int(signal.SIGTERM if isinstance(err, Terminated) else signal.SIGINT)


def message(err: BaseException) -> str:
    """The one line a command stopped by ``err`` prints: what its files hold."""
    said = {
        "new": "{} holds the new output (committed before the interrupt)",
        "previous": "{} holds its previous files",
        "empty": "nothing was written to {}",
        "incomplete": "{} holds an interrupted commit; the next mmnn command "
        "writing to it restores its previous files",
    }
    parts = [said[state].format(path) for path, state in _OUTPUTS.items()]
    parts += _NOTES
    what = "terminated (SIGTERM)" if isinstance(err, Terminated) else "interrupted"
    return f"mmnn: {what}; " + ("; ".join(parts) or "nothing was written")


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` here (main thread only)."""
    if not _in_main_thread() or signal.getsignal(signal.SIGTERM) is None:
        yield
        return

    def terminate(signum, frame):
        raise Terminated

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def interrupt_for(signum: int) -> KeyboardInterrupt:
    """The exception a signal raises: Terminated for SIGTERM."""
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


@contextlib.contextmanager
def deferred() -> Iterator[list[int]]:
    """SIGINT and SIGTERM held back while the block runs (main thread only).

    Yields:
        The signals received meanwhile, in order: the block checks it
        between steps (:func:`raise_pending`). A signal the block did not
        act on is raised when it ends without an error of its own.
    """
    pending: list[int] = []
    handlers = {}
    if _in_main_thread():
        for signum in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(signum) is not None:
                handlers[signum] = signal.signal(
                    signum, lambda number, frame: pending.append(number)
                )
    try:
        yield pending
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
    raise_pending(pending)


def raise_pending(pending: list[int]) -> None:
    """Raise the first signal of ``pending`` (see :func:`deferred`), if any."""
    if pending:
        raise interrupt_for(pending[0])
