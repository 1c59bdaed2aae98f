"""Output directories that never hold a mix of old and new files.

A command writes everything into a hidden staging directory inside its
output directory; when it completes, :class:`OutputDirectory` moves each
file into place (``os.replace``: atomic per file), removes the files of the
previous run that this one did not write again (only those its manifest
lists — nothing else in the directory is touched), and writes
``manifest.json`` last: every file with its size and sha256, the mmnn
version, and a hash of the settings that produced it. If the command is
interrupted or fails, the staging directory is removed and the previous
output stays as it was.

:func:`write_atomic` writes one file by temporary name and rename, for
files outside such a directory.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from ._version import __version__
from .errors import MmnnError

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

    def __enter__(self) -> OutputDirectory:
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self.staging = Path(
                tempfile.mkdtemp(
                    prefix=f"{_STAGING_PREFIX}{os.getpid()}-", dir=self.path
                )
            )
        except OSError as err:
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
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None

    def previous_files(self) -> set[str]:
        """Files the previous manifest lists (relative paths)."""
        try:
            manifest = json.loads((self.path / MANIFEST).read_text())
            return set(manifest.get("files", {}))
        except (OSError, ValueError, AttributeError):
            return set()

    def commit(self, last: tuple[str, ...] = ()) -> dict:
        """Move the staged files into place, drop stale ones, write the manifest.

        Args:
            last: files moved after every other, in this order (e.g.
                ``summary.json``, whose presence says the rest is there).

        Returns:
            The manifest written.
        """
        staging = self.staging
        written = sorted(
            (
                p.relative_to(staging).as_posix()
                for p in staging.rglob("*")
                if p.is_file()
            ),
            key=lambda name: (
                name in last,
                last.index(name) if name in last else 0,
                name,
            ),
        )
        files = {}
        for name in written:
            source = staging / name
            files[name] = {"size": source.stat().st_size, "sha256": sha256_of(source)}
            target = self.path / name
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(source, target)
        for name in sorted(self.previous_files() - set(written)):
            stale = self.path / name
            if stale.is_file() and name != MANIFEST:
                stale.unlink()
                _remove_empty_parents(stale.parent, self.path)
        manifest = {
            "mmnn_version": __version__,
            "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "settings_sha256": _settings_hash(self.settings),
            "files": files,
        }
        write_text_atomic(self.path / MANIFEST, json.dumps(manifest, indent=2) + "\n")
        shutil.rmtree(staging, ignore_errors=True)
        self.staging = None
        return manifest


def _settings_hash(settings) -> str | None:
    if settings is None:
        return None
    text = json.dumps(settings, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _remove_empty_parents(folder: Path, root: Path) -> None:
    while folder != root and folder.is_dir() and not any(folder.iterdir()):
        folder.rmdir()
        folder = folder.parent
