"""A study's results directory: the dataset of parts, and what study it holds.

``DIR/results.parquet/`` is a Parquet dataset with one part per finished
run, ``<run_id>.parquet``, written under a temporary name that readers
skip (``.<run_id>.parquet.<random>``) and renamed into place
(:func:`mmnn.outputs.write_atomic`), so that at any moment
``pyarrow.parquet.read_table(DIR/results.parquet)`` reads complete runs
only. A run written twice (Dask re-running a task after a lost worker, a
resumed study) replaces its own part. A study with ``timeseries = true``
also keeps each run's log, ``DIR/timeseries/<run_id>.npz`` (atomic too),
written before the run's part, so every run with a part has its log.
``DIR/study.json`` records what the
rows depend on (the study file's content and the resolved scenario); a
different study is refused unless restarted.
"""

from __future__ import annotations

import json
import logging
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from .._version import __version__
from ..outputs import write_atomic, write_text_atomic
from .errors import StudyError

logger = logging.getLogger(__name__)

RESULTS = "results.parquet"
IDENTITY_FILE = "study.json"
TIMESERIES = "timeseries"
SUFFIX = ".parquet"


class ResultStore:
    """The results directory of one study.

    Args:
        out_dir: the directory (created if missing).
        schema: the study's schema (every part has exactly it).
        identity: canonical JSON of what the rows depend on
            (:meth:`~.spec.Study.identity`).

    Raises:
        StudyError: (:meth:`check`, :meth:`open`) ``out_dir`` holds the
            results of a different study, or with other columns, and the
            study is not restarted.
    """

    def __init__(self, out_dir, schema: pa.Schema, identity: str):
        self.out = Path(out_dir)
        self.dataset = self.out / RESULTS
        self.logs = self.out / TIMESERIES
        self.schema = schema
        self.record = {
            "identity": json.loads(identity),
            "columns": schema.names,
            "mmnn_version": __version__,
        }
        self._checked: dict[str, tuple] = {}  # parts found whole: (size, mtime, inode)
        self._warned: set[str] = set()

    def check(self, restart: bool = False) -> None:
        """Refuse a directory that holds another study's results (writes nothing).

        Raises:
            StudyError: see the class.
        """
        if restart:
            return
        path = self.out / IDENTITY_FILE
        if path.is_file():
            _refuse_other(path, self.record)
        elif self.done():
            raise StudyError(
                f"{self.dataset} holds results but {path} is missing: not a study "
                "directory of mmnn; choose another --out or use --restart"
            )

    def open(self, restart: bool = False) -> None:
        """Ready the directory: old results gone on restart, the study recorded."""
        self.check(restart)
        if restart:
            shutil.rmtree(self.dataset, ignore_errors=True)
            shutil.rmtree(self.logs, ignore_errors=True)
        self.dataset.mkdir(parents=True, exist_ok=True)
        for stale in (*self.dataset.glob(".*"), *self.logs.glob(".*")):
            stale.unlink()  # a file an interrupted run left half-written
        for name in self.broken():
            (self.dataset / f"{name}{SUFFIX}").unlink(missing_ok=True)
        text = json.dumps(self.record, indent=2) + "\n"
        write_text_atomic(self.out / IDENTITY_FILE, text)

    def done(self) -> set[str]:
        """Run ids that have a complete part (a readable footer, one row)."""
        return self._parts() - self.broken()

    def broken(self) -> set[str]:
        """Run ids whose part is not a complete Parquet file of one row.

        A part is written by temporary name and rename, so only damage from
        outside (a truncated copy, a full disk under another tool) makes
        one; such a run is run again (:meth:`open` removes its part).
        """
        out = set()
        for name in self._parts():
            path = self.dataset / f"{name}{SUFFIX}"
            try:
                stat = path.stat()
                key = (stat.st_size, stat.st_mtime_ns, stat.st_ino)
                if self._checked.get(name) == key:
                    continue
                if pq.read_metadata(path).num_rows != 1:
                    raise ValueError("not one row")
            except FileNotFoundError:
                continue
            except (OSError, ValueError, pa.ArrowException):
                out.add(name)
                continue
            self._checked[name] = key
        if out - self._warned:
            logger.warning(
                "%d damaged part(s) in %s (%s): they run again",
                len(out),
                self.dataset,
                ", ".join(sorted(out)[:3]),
            )
            self._warned |= out
        return out

    def _parts(self) -> set[str]:
        if not self.dataset.is_dir():
            return set()
        return {
            p.name[: -len(SUFFIX)]
            for p in self.dataset.glob(f"*{SUFFIX}")
            if not p.name.startswith((".", "_"))
        }

    def write(self, row: dict, log=None) -> Path:
        """Persist one run's row as its part (atomically), its log first if given.

        Args:
            row: the run's row (the schema's columns).
            log: the run's :class:`~mmnn.simulation.SimulationLog`, for
                ``DIR/timeseries/<run_id>.npz``.
        """
        if log is not None:
            log.save(self.logs / f"{row['run_id']}.npz")
        table = pa.Table.from_pylist([row], schema=self.schema)
        final = self.dataset / f"{row['run_id']}{SUFFIX}"
        return write_atomic(final, lambda path: pq.write_table(table, path))

    def read(self, columns=None) -> pa.Table:
        """Every complete run's row (an empty table before the first)."""
        if not self.done():
            schema = self.schema
            if columns is not None:
                schema = pa.schema([schema.field(c) for c in columns])
            return schema.empty_table()
        return pq.read_table(self.dataset, schema=self.schema, columns=columns)


def _refuse_other(path: Path, record: dict) -> None:
    try:
        old = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise StudyError(f"{path} is unreadable ({err}); use --restart") from err
    if (
        old.get("identity") == record["identity"]
        and old.get("columns") == record["columns"]
    ):
        return
    changed = _changed_keys(old.get("identity", {}), record["identity"])
    raise StudyError(
        f"{path.parent} holds the results of a different study (changed: "
        f"{', '.join(changed) or 'the results columns'}); rerun with --restart to "
        "discard them, or choose another --out"
    )


def _changed_keys(old: dict, new: dict) -> list[str]:
    out = []
    for group in ("study", "scenario"):
        a, b = old.get(group, {}), new.get(group, {})
        for key in sorted(set(a) | set(b)):
            if a.get(key) != b.get(key):
                out.append(key if group == "study" else f"the scenario's {key}")
    return out
