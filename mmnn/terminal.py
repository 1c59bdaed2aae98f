"""What a command prints on stderr besides its bar: one line per kind of warning.

A command's diagnostics come through :mod:`logging` (mmnn's warnings, the
one-time notice that the kernels compile) and :mod:`warnings` (numpy's, a
library's). For the length of a command, :func:`command_output` sends both
to one :class:`WarningDigest`: the first record of each kind is printed as
one line, ``mmnn: WARNING: ...`` (``mmnn: ...`` for a notice), above the
progress bar; the later ones of that kind are counted and kept, not
printed. A command that writes a summary lists them all there
(:meth:`WarningDigest.details`, ``summary.md`` of ``mmnn paper``).

A record's kind is its logger and its message's template (``"%s"`` for
the metrics window's warning, whatever the window), or, for a Python
warning, its category and where it was raised.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field

#: The loggers a command sends to its digest, and the lowest level shown.
LOGGERS = (
    ("mmnn", logging.INFO),
    ("py.warnings", logging.WARNING),
)
#: Silenced from a command's start to the process's end: an interrupted
#: Dask client's tasks, which asyncio reports as garbage at exit, after the
#: command has returned.
SILENCED = ("asyncio",)


@dataclass
class Kind:
    """The records of one kind: the first one's line, and every message.

    Attributes:
        line: what was printed (the first record's line).
        messages: every record's message, in order.
    """

    line: str
    messages: list[str] = field(default_factory=list)


def kind_of(record: logging.LogRecord) -> tuple:
    """A record's kind: its own ``mmnn_kind``, else its logger and template."""
    given = getattr(record, "mmnn_kind", None)
    if given is not None:
        return tuple(given) if isinstance(given, list | tuple) else (given,)
    return (record.name, str(record.msg))


def one_line(record: logging.LogRecord) -> str:
    """``mmnn: WARNING: message`` (a notice: ``mmnn: message``), one line."""
    text = " ".join(record.getMessage().split())
    if getattr(record, "mmnn_notice", False) or record.levelno < logging.WARNING:
        return f"mmnn: {text}"
    return f"mmnn: {record.levelname}: {text}"


class WarningDigest(logging.Handler):
    """Prints the first record of each kind on stderr; keeps them all.

    Lines go through ``tqdm.write``: above a bar that is drawn, without
    breaking it.
    """

    def __init__(self, level: int = logging.NOTSET):
        super().__init__(level)
        self.kinds: dict[tuple, Kind] = {}

    def emit(self, record: logging.LogRecord) -> None:
        """Print the record if it is the first of its kind; keep it."""
        try:
            key = kind_of(record)
            message = " ".join(record.getMessage().split())
            kind = self.kinds.get(key)
            if kind is None:
                kind = self.kinds[key] = Kind(one_line(record))
                _write(kind.line)
            kind.messages.append(message)
        except Exception:  # a handler never raises into the code that logs
            self.handleError(record)

    def repeated(self) -> int:
        """How many records were kept and not printed."""
        return sum(len(k.messages) - 1 for k in self.kinds.values())

    def details(self) -> list[str]:
        """Every record, by kind: Markdown list items for a summary file."""
        lines = []
        for kind in self.kinds.values():
            count = len(kind.messages)
            lines.append(f"- {kind.line} ({count} time{'s' if count > 1 else ''})")
            for message in dict.fromkeys(kind.messages[1:]):
                if message != kind.messages[0]:
                    lines.append(f"  - {message}")
        return lines


def _write(line: str) -> None:
    """One line on stderr, above any tqdm bar drawn there."""
    from tqdm import tqdm

    tqdm.write(line, file=sys.stderr)


def show_warning(message, category, filename, lineno, file=None, line=None):
    """A Python warning as one record of logger ``py.warnings``."""
    logging.getLogger("py.warnings").warning(
        "%s: %s (%s:%d)",
        category.__name__,
        message,
        filename,
        lineno,
        extra={"mmnn_kind": ("py.warnings", category.__name__, filename, lineno)},
    )


#: The digests of the commands running, innermost last.
_ACTIVE: list[WarningDigest] = []


def active_digest() -> WarningDigest | None:
    """The digest of the command running in this process, or None."""
    return _ACTIVE[-1] if _ACTIVE else None


@contextlib.contextmanager
def command_output(quiet: bool = False) -> Iterator[WarningDigest]:
    """A command's diagnostics on stderr, one line per kind (module docstring).

    Args:
        quiet: errors only (``--quiet``).

    Yields:
        The digest, whose :meth:`~WarningDigest.details` a command may write
        to its files. The loggers of :data:`LOGGERS` and
        :func:`warnings.showwarning` are as they were afterwards; those of
        :data:`SILENCED` stay silent.
    """
    for name in SILENCED:
        logging.getLogger(name).setLevel(logging.CRITICAL)
    digest = WarningDigest()
    saved = []
    for name, level in LOGGERS:
        logger = logging.getLogger(name)
        saved.append((logger, logger.handlers[:], logger.level, logger.propagate))
        logger.handlers[:] = [digest]
        logger.setLevel(max(level, logging.ERROR) if quiet else level)
        logger.propagate = False
    shown = warnings.showwarning
    warnings.showwarning = show_warning
    _ACTIVE.append(digest)
    try:
        yield digest
    finally:
        _ACTIVE.remove(digest)
        warnings.showwarning = shown
        for logger, handlers, level, propagate in saved:
            logger.handlers[:] = handlers
            logger.setLevel(level)
            logger.propagate = propagate
