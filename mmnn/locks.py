"""Advisory locks: who holds a directory or a lock file, and whether it lives.

mmnn claims two things with the kernel's ``flock``, which releases a lock
the moment its holder exits, however it exits (SIGKILL included), so that
a lock is never stale:

- a staging directory (:mod:`mmnn.outputs`), by its owner, for as long as
  it writes into it: a later command cleans a staging directory only when
  it can take that lock (its owner is gone);
- a study's results directory, through ``DIR/.mmnn-study.lock``
  (:class:`LockFile`): the claim is one atomic call, and the file names
  its holder (pid, host, start time) for the message of the one refused.

Where the file system has no ``flock`` (some network and FUSE mounts),
the owner's pid decides, as written in the name or the file: a lock whose
process is gone on this host is stale.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import socket
import time
from pathlib import Path
from typing import ClassVar

try:
    import fcntl
except ImportError:  # pragma: no cover - not on POSIX
    fcntl = None


def try_flock(fd: int, shared: bool = False) -> bool | None:
    """Take ``flock`` on an open file or directory without waiting.

    Returns:
        True: taken; False: another open file holds it; None: the file
        system does not support it.
    """
    if fcntl is None:  # pragma: no cover
        return None
    mode = fcntl.LOCK_SH if shared else fcntl.LOCK_EX
    try:
        fcntl.flock(fd, mode | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    except OSError as err:
        if err.errno in (errno.ENOLCK, errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS):
            return None
        raise
    return True


def wait_flock(fd: int) -> bool:
    """Take an exclusive ``flock``, waiting for it; False where unsupported."""
    if fcntl is None:  # pragma: no cover
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
    except OSError as err:
        if err.errno in (errno.ENOLCK, errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS):
            return False
        raise
    return True


def pid_alive(pid: int) -> bool:
    """Whether a process of this id runs on this machine (True if unsure)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    except OSError:
        return True
    return True


def directory_held(path: Path, pid: int | None = None) -> bool:
    """Whether the owner of a directory locked with :func:`hold_directory` lives.

    Args:
        path: the directory.
        pid: its owner's pid, for file systems without ``flock``.
    """
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        taken = try_flock(fd)
        if taken is None:
            return pid is not None and pid_alive(pid)
        return not taken
    finally:
        os.close(fd)  # closing releases a lock taken here


def hold_directory(path: Path) -> int | None:
    """Lock a directory for this process; the fd to close to release it.

    Returns:
        The open descriptor holding the lock (None where unsupported).
    """
    fd = os.open(path, os.O_RDONLY)
    if try_flock(fd):
        return fd
    os.close(fd)
    return None


class LockHeld(Exception):
    """A lock file is held by a live process.

    Attributes:
        owner: what the holder wrote (``pid``, ``host``, ``since``), or {}.
    """

    def __init__(self, path: Path, owner: dict):
        self.path = path
        self.owner = owner
        super().__init__(f"{path} is held by {describe_owner(owner)}")


def describe_owner(owner: dict) -> str:
    """``process 1234 on host, since 2026-01-01 10:00:00`` (what is known)."""
    if not owner:
        return "another process"
    text = f"process {owner.get('pid', '?')}"
    if owner.get("host") and owner.get("host") != socket.gethostname():
        text += f" on {owner['host']}"
    if owner.get("since"):
        text += f", since {owner['since']}"
    return text


class LockFile:
    """An exclusive claim on ``path``, re-entrant within one process.

    The claim is ``flock`` on the file (atomic: of two processes, one gets
    it); the holder then writes its pid, host and start time into it. The
    file is removed on release. Where ``flock`` is unsupported, the file
    is created with ``O_CREAT | O_EXCL`` instead, and one whose process is
    gone (same host) is taken over.

    Raises:
        LockHeld: (:meth:`acquire`) a live process holds it.
    """

    #: This process's claims: path -> [fd, depth].
    _held: ClassVar[dict[Path, list]] = {}

    def __init__(self, path: str | Path):
        self.path = Path(path).absolute()

    def acquire(self) -> None:
        """Claim the file (again, if this process holds it already)."""
        held = LockFile._held.get(self.path)
        if held is not None:
            held[1] += 1
            return
        for _ in range(20):  # the file may be replaced between open and lock
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            taken = try_flock(fd)
            if taken is None:
                os.close(fd)
                fd = self._exclusive()
                break
            if not taken:
                owner = _read_owner(fd)
                os.close(fd)
                raise LockHeld(self.path, owner)
            try:  # the file locked must still be the one at the path
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        else:  # pragma: no cover - twenty races in a row
            raise LockHeld(self.path, {})
        _write_owner(fd)
        LockFile._held[self.path] = [fd, 1]

    def _exclusive(self) -> int:
        """The claim by ``O_EXCL`` creation, a dead owner's file taken over."""
        for _ in range(20):
            try:
                return os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                try:
                    fd = os.open(self.path, os.O_RDONLY)
                except FileNotFoundError:
                    continue
                owner = _read_owner(fd)
                os.close(fd)
                same_host = owner.get("host") in (None, socket.gethostname())
                if owner and same_host and not pid_alive(int(owner.get("pid", 0))):
                    with contextlib.suppress(FileNotFoundError):
                        self.path.unlink()  # stale: its process is gone
                    continue
                raise LockHeld(self.path, owner) from None
        raise LockHeld(self.path, {})  # pragma: no cover

    def release(self) -> None:
        """Give up one claim; the last one removes the file and unlocks it."""
        held = LockFile._held.get(self.path)
        if held is None:
            return
        held[1] -= 1
        if held[1] > 0:
            return
        del LockFile._held[self.path]
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()  # while locked: a waiter then sees a new inode
        os.close(held[0])

    def __enter__(self) -> LockFile:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _write_owner(fd: int) -> None:
    owner = {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "since": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    os.ftruncate(fd, 0)
    os.pwrite(fd, (json.dumps(owner) + "\n").encode(), 0)


def _read_owner(fd: int) -> dict:
    try:
        text = os.pread(fd, 4096, 0).decode("utf-8", "replace")
        owner = json.loads(text)
    except (OSError, ValueError):
        return {}
    return owner if isinstance(owner, dict) else {}
