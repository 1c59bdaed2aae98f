"""Output directories that never hold a mix of old and new files.

A command writes everything into a hidden staging directory inside its
output directory, ``.mmnn-staging-<pid>-<random>/`` (locked by its process
while it lives, :mod:`mmnn.locks`). When it completes,
:class:`OutputDirectory` commits it as a whole, in renames within one file
system:

1. a journal in the staging directory lists the steps: the previous
   output's files (those its ``manifest.json`` lists, the manifest first,
   and any file the new output replaces) and the new files;
2. the previous files are moved aside into the staging directory, the new
   files into place;
3. the new ``manifest.json`` (every file with its size and sha256, the
   mmnn version, a hash of the settings) is moved in last: the commit
   point. The staging directory, with the previous files, is removed.

Files that mmnn did not write (not in a manifest) are never moved. A
failure or a signal (SIGINT, SIGTERM: held back during the commit) before
the commit point puts the previous files back, so the directory holds the
previous output or the new one, each whole; a command interrupted before
its commit only removes its staging directory. A process killed during a
commit (SIGKILL, power loss) leaves the journal: the next command writing
to the directory, or a reader (:func:`reading`), restores the previous
output from it (or completes the commit, past its commit point), and
removes staging directories whose process is gone
(:func:`recover_output`). While a commit runs there is no
``manifest.json``: a directory with a manifest holds exactly the files it
lists (and files that are not mmnn's).

:func:`write_atomic` writes one file by temporary name and rename, for
files outside such a directory.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from . import interrupts
from ._version import __version__
from .errors import MmnnError
from .locks import directory_held, fcntl, hold_directory, pid_alive, wait_flock

logger = logging.getLogger(__name__)

#: Name of the manifest in an output directory.
MANIFEST = "manifest.json"

_STAGING_PREFIX = ".mmnn-staging-"


class OutputError(MmnnError):
    """An output path that cannot be written (names it and why)."""


def check_output_directory(path: str | Path, option: str = "--out") -> Path:
    """Require that ``path`` can be (or is) a writable directory.

    Called before any work, so that a bad output path costs nothing.

    Raises:
        OutputError: the path is a file, a parent of it is a file, or it
            cannot be created or written.
    """
    path = Path(path).expanduser()
    if path.exists() and not path.is_dir():
        raise OutputError(f"{option} {path}: is a file, not a directory")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{option} {path}: {parent} is a file")
            target = path if path.exists() else parent
            if not os.access(target, os.W_OK | os.X_OK):
                raise OutputError(f"{option} {path}: {target} is not writable")
            break
    return path


def check_output_file(path: str | Path, option: str) -> Path:
    """Require that ``path`` can be written as a file (before any work).

    Raises:
        OutputError: the path is a directory, its parent is a file, or it
            cannot be written.
    """
    path = Path(path).expanduser()
    if path.is_dir():
        raise OutputError(f"{option} {path}: is a directory, not a file")
    check_output_directory(path.parent, option)
    return path


def _file_mode() -> int:
    """The mode ``open()`` gives a new file: 0666 less the process's umask."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


_FILE_MODE = _file_mode()


def write_atomic(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Write a file by temporary name, then rename: complete or not at all.

    Args:
        path: the file.
        write: ``write(temporary_path)`` writes the content.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(handle)
    temporary = Path(name)
    try:
        write(temporary)
        os.chmod(temporary, _FILE_MODE)  # mkstemp's is 0600: as open() would
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            temporary.unlink()
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """:func:`write_atomic` of a UTF-8 text."""
    return write_atomic(path, lambda p: p.write_text(text, encoding="utf-8"))


def sha256_of(path: Path) -> str:
    """Hex sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


class OutputDirectory:
    """An output directory replaced as a whole (see the module docstring).

    Use as a context manager; write into :attr:`staging`::

        with OutputDirectory("out/run", settings={"scenario": ...}) as out:
            write_run(result, out.staging)

    Args:
        path: the output directory.
        settings: what produced the output (hashed into the manifest).
        option: the command-line option naming the directory, for messages.
        last: files committed after every other (see :meth:`commit`).

    Attributes:
        path: the output directory.
        staging: where the command writes (hidden, inside ``path``).
    """

    def __init__(
        self,
        path: str | Path,
        settings=None,
        option: str = "--out",
        last: tuple[str, ...] = (),
    ):
        self.path = check_output_directory(path, option)
        self.option = option
        self.settings = settings
        self.last = tuple(last)
        self.staging: Path | None = None
        self._held: int | None = None  # the staging directory's lock
        self._created = False  # whether __enter__ made the directory

    def __enter__(self) -> OutputDirectory:
        self._created = not self.path.exists()
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            recover_output(self.path, self.option)
            self.staging = Path(
                tempfile.mkdtemp(
                    prefix=f"{_STAGING_PREFIX}{os.getpid()}-", dir=self.path
                )
            )
            self._held = hold_directory(self.staging)
        except OSError as err:
            self.discard()
            raise OutputError(
                f"{self.option} {self.path}: cannot be written ({err.strerror or err})"
            ) from err
        return self

    def __exit__(self, exc_type, exc, traceback) -> bool:
        if exc_type is None:
            self.commit(self.last)
        else:
            self.discard()
        return False

    def discard(self) -> None:
        """Remove what was staged; the previous output stays as it was."""
        if self.staging is not None:
            _remove_tree(self.staging)
            self.staging = None
            had = (self.path / MANIFEST).is_file()
            interrupts.record_output(self.path, "previous" if had else "empty")
            if self._created:  # made for this output: no empty folder left
                with contextlib.suppress(OSError):
                    self.path.rmdir()
        self._release()

    def _release(self) -> None:
        if self._held is not None:
            os.close(self._held)
            self._held = None

    def previous_files(self) -> set[str]:
        """Files the previous manifest lists (relative paths)."""
        return _manifest_files(self.path)

    def commit(self, last: tuple[str, ...] = ()) -> dict:
        """Swap the staged output for the previous one, as a whole.

        The previous output's files (those its manifest lists, and any file
        the new output replaces) are moved aside into the staging directory,
        the new files moved into place, and the new manifest last: the
        commit point. A journal in the staging directory lists every step
        first. Any failure or signal before the commit point moves the
        previous files back (SIGINT and SIGTERM are held back meanwhile and
        raised after); a process killed meanwhile leaves the journal, from
        which the next command writing here (or a reader,
        :func:`reading`) restores the previous output.

        Args:
            last: files moved after every other, in this order (e.g.
                ``summary.json``, whose presence says the rest is there).

        Returns:
            The manifest written.
        """
        staging = self.staging
        try:
            written = _staged_files(staging, last)
            files = {}
            for name in written:
                source = staging / name
                files[name] = {
                    "size": source.stat().st_size,
                    "sha256": sha256_of(source),
                }
            manifest = {
                "mmnn_version": __version__,
                "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                "settings_sha256": _settings_hash(self.settings),
                "files": files,
            }
            text = json.dumps(manifest, indent=2) + "\n"
            write_text_atomic(staging / _NEW_MANIFEST, text)
        except BaseException:
            self.discard()
            raise
        with interrupts.deferred() as pending, _directory_lock(self.path):
            journal = _plan(self.path, written)
            try:
                _apply(self.path, staging, journal, pending)
            except BaseException as err:
                try:
                    _roll_back(self.path, staging, journal)
                except OSError as undo:
                    self.staging = None  # kept, with its journal, for the next run
                    self._release()
                    interrupts.record_output(self.path, "incomplete")
                    raise OutputError(
                        f"{self.option} {self.path}: the commit failed ({err!r}) and "
                        f"its previous files could not be put back ({undo}); the next "
                        "mmnn command writing to it restores them"
                    ) from err
                self.discard()
                raise
            _finish(self.path, staging, journal)
            self.staging = None
            self._release()
            interrupts.record_output(self.path, "new")
        return manifest


def verify_output(path: str | Path) -> list[str]:
    """What in an output directory does not match its manifest.

    Every file ``manifest.json`` lists must be there with its size and
    sha256 (files it does not list are not mmnn's and are not looked at).

    Returns:
        One sentence per problem (empty: the directory is whole).

    Raises:
        OutputError: no readable manifest.
    """
    path = Path(path)
    try:
        files = json.loads((path / MANIFEST).read_text())["files"]
        files.items()
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as err:
        raise OutputError(
            f"{path}: no readable {MANIFEST} ({type(err).__name__}); not a "
            "complete mmnn output"
        ) from err
    problems = []
    for name, entry in sorted(files.items()):
        file = path / name
        if not file.is_file():
            problems.append(f"{name} is missing")
        elif file.stat().st_size != entry.get("size"):
            problems.append(f"{name} has changed (size)")
        elif sha256_of(file) != entry.get("sha256"):
            problems.append(f"{name} has changed (sha256)")
    return problems


def recover_output(path: str | Path, option: str = "--out") -> list[str]:
    """Clean the staging directories that their processes left in ``path``.

    A staging directory whose owner is alive is left alone. One whose owner
    is gone is removed; when it holds the journal of an interrupted
    commit, the output is first restored: to the previous files if the
    commit had not reached its commit point (the new manifest), else
    completed.

    Returns:
        What was done, one sentence per staging directory.

    Raises:
        OutputError: a previous output that cannot be put back.
    """
    path = Path(path)
    done = []
    try:
        entries = [
            e
            for e in path.iterdir()
            if e.name.startswith(_STAGING_PREFIX) and e.is_dir() and not e.is_symlink()
        ]
    except OSError:
        return done
    for entry in entries:
        pid = _owner_pid(entry)
        if directory_held(entry, pid) or (
            pid is not None and pid != os.getpid() and pid_alive(pid)
        ):
            continue  # its command is still running
        with _directory_lock(path):
            if not entry.is_dir():
                continue  # another process cleaned it meanwhile
            journal = _read_journal(entry)
            try:
                if journal is None:
                    what = "removed"
                elif _committed(entry, journal):
                    _finish(path, entry, journal)
                    what = "completed its interrupted commit"
                else:
                    _roll_back(path, entry, journal)
                    what = "restored the previous output of its interrupted commit"
            except OSError as err:
                raise OutputError(
                    f"{option} {path}: {entry.name} holds an interrupted commit that "
                    f"cannot be undone ({err.strerror or err})"
                ) from err
            _remove_tree(entry)
        done.append(f"{entry.name}: {what}")
        logger.info("%s: %s (left by process %s)", path, done[-1], pid)
    return done


@contextlib.contextmanager
def reading(path: str | Path) -> Iterator[Path]:
    """Read an output directory whole: no commit into it meanwhile.

    An interrupted commit that its process left is settled first
    (:func:`recover_output`, where the directory can be written).
    """
    path = Path(path)
    if os.access(path, os.W_OK):
        recover_output(path)
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        yield path  # a missing directory: the reader says so
        return
    try:
        if fcntl is not None:
            with contextlib.suppress(OSError):
                fcntl.flock(fd, fcntl.LOCK_SH)
        yield path
    finally:
        os.close(fd)


#: Inside a staging directory: the commit's journal, the new manifest, and
#: the previous files moved aside during the commit.
_JOURNAL = ".mmnn-journal.json"
_NEW_MANIFEST = ".mmnn-manifest.json"
_PREVIOUS = ".mmnn-previous"
_RESERVED = (_JOURNAL, _NEW_MANIFEST, _PREVIOUS)


def _staged_files(staging: Path, last: tuple[str, ...]) -> list[str]:
    """The files a command staged, in the order they are moved (``last`` last)."""
    names = [
        p.relative_to(staging).as_posix()
        for p in staging.rglob("*")
        if (p.is_file() or p.is_symlink()) and not p.is_dir()
    ]
    names = [name for name in names if name.split("/")[0] not in _RESERVED]
    return sorted(
        names,
        key=lambda name: (
            name in last,
            last.index(name) if name in last else 0,
            name,
        ),
    )


def _plan(root: Path, written: list[str]) -> dict:
    """The commit's steps: files moved aside (the manifest first), placed, dirs made."""
    previous = _manifest_files(root) | set(written)
    displaced = [
        name
        for name in [MANIFEST, *sorted(previous - {MANIFEST})]
        if (root / name).is_symlink() or (root / name).is_file()
    ]
    created = set()
    for name in written:
        for parent in Path(name).parents:
            if parent != Path() and not (root / parent).is_dir():
                created.add(parent.as_posix())
    return {
        "pid": os.getpid(),
        "phase": "planned",
        "displaced": displaced,
        "new": written,
        "created": sorted(created, key=lambda p: (p.count("/"), p)),
    }


def _apply(root: Path, staging: Path, journal: dict, pending: list[int]) -> None:
    """Move the previous files aside, the new ones into place, the manifest last."""
    _write_journal(staging, journal, "displacing")
    previous = staging / _PREVIOUS
    for name in journal["displaced"]:
        interrupts.raise_pending(pending)
        target = previous / name
        target.parent.mkdir(parents=True, exist_ok=True)
        os.rename(root / name, target)
    _write_journal(staging, journal, "placing")
    for name in journal["new"]:
        interrupts.raise_pending(pending)
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        os.rename(staging / name, root / name)
    interrupts.raise_pending(pending)
    os.rename(staging / _NEW_MANIFEST, root / MANIFEST)  # the commit point


def _committed(staging: Path, journal: dict) -> bool:
    """Whether the new manifest was placed (the commit point passed)."""
    return journal["phase"] == "placing" and not (staging / _NEW_MANIFEST).exists()


def _roll_back(root: Path, staging: Path, journal: dict) -> None:
    """Undo an unfinished commit: the new files out, the previous ones back."""
    if journal["phase"] not in ("displacing", "placing"):
        return  # nothing was moved
    for name in reversed(journal["new"]):
        placed = root / name
        if not (staging / name).exists() and (placed.is_file() or placed.is_symlink()):
            placed.unlink()
    for folder in reversed(journal["created"]):
        with contextlib.suppress(OSError):
            (root / folder).rmdir()  # only if empty: what the commit made
    previous = staging / _PREVIOUS
    for name in reversed(journal["displaced"]):  # the manifest back last
        source = previous / name
        if source.is_file() or source.is_symlink():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            os.replace(source, root / name)


def _finish(root: Path, staging: Path, journal: dict) -> None:
    """After the commit point: drop the folders the previous files leave empty."""
    kept = set(journal["new"]) | {MANIFEST}
    for name in journal["displaced"]:
        if name not in kept:
            _remove_empty_parents((root / name).parent, root)
    _remove_tree(staging)


def _write_journal(staging: Path, journal: dict, phase: str) -> None:
    journal["phase"] = phase
    write_text_atomic(staging / _JOURNAL, json.dumps(journal) + "\n")


def _read_journal(staging: Path) -> dict | None:
    try:
        journal = json.loads((staging / _JOURNAL).read_text())
        for key in ("phase", "displaced", "new", "created"):
            journal[key]
    except (OSError, ValueError, KeyError, TypeError):
        return None  # none (nothing was moved), or not complete (neither)
    return journal


def _manifest_files(root: Path) -> set[str]:
    try:
        manifest = json.loads((root / MANIFEST).read_text())
        return set(manifest.get("files", {}))
    except (OSError, ValueError, AttributeError):
        return set()


def _owner_pid(staging: Path) -> int | None:
    """The pid a staging directory's name carries (``.mmnn-staging-<pid>-...``)."""
    head = staging.name[len(_STAGING_PREFIX) :].split("-", 1)[0]
    return int(head) if head.isdigit() else None


@contextlib.contextmanager
def _directory_lock(path: Path) -> Iterator[None]:
    """One commit (or recovery) at a time in ``path``; readers wait for it."""
    fd = os.open(path, os.O_RDONLY)
    try:
        wait_flock(fd)
        yield
    finally:
        os.close(fd)


def _remove_tree(path: Path) -> None:
    """Remove a directory, again if a late writer added to it meanwhile."""
    for _ in range(3):
        shutil.rmtree(path, ignore_errors=True)
        if not path.exists():
            return


def _settings_hash(settings) -> str | None:
    if settings is None:
        return None
    text = json.dumps(settings, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _remove_empty_parents(folder: Path, root: Path) -> None:
    while folder != root and folder.is_dir() and not any(folder.iterdir()):
        folder.rmdir()
        folder = folder.parent
