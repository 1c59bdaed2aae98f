"""The results table's columns: one explicit pyarrow schema for every part.

Columns, in order: the run's identity (``run_id``, ``point``, ``sample``,
``decoupler``); one column per dotted path the study sets, named by the
path verbatim; every scalar metric of ``metrics.json``
(:class:`~mmnn.experiments.metrics.Metrics`) and ``reduction_factor``; the
sensor record flattened (``sensor.end_point.noise_m``, ...); the run's
outcome (``diverged``, ``diverged_t_s``, ``diverged_reason``,
``wall_time_s``). A name that repeats an earlier column (the ``seed``
metric when ``seed`` is a path, a sensor record entry that is also a path)
is not added twice. Every column but the identity and ``diverged`` may be
null (a diverged run has no metrics).
"""

from __future__ import annotations

import dataclasses
import types
import typing

import pyarrow as pa

from ..experiments.metrics import Metrics
from .errors import StudyError
from .plan import RunSpec

IDENTITY = [
    pa.field("run_id", pa.string(), nullable=False),
    pa.field("point", pa.int64(), nullable=False),
    pa.field("sample", pa.int64(), nullable=False),
    pa.field("decoupler", pa.string(), nullable=False),
]

_JOINT_PATH = {
    "rate_hz": pa.float64(),
    "latency_s": pa.float64(),
    "counts_per_rev": pa.int64(),
    "velocity_source": pa.string(),
    "velocity_cutoff_hz": pa.float64(),
}
#: The sensor record (``metrics.json["sensor"]``), group by group.
SENSOR_RECORD = {
    "macro_joints": _JOINT_PATH,
    "mini_joints": _JOINT_PATH,
    "end_point": {
        "noise_m": pa.float64(),
        "latency_s": pa.float64(),
        "rate_hz": pa.float64(),
        "velocity": pa.string(),
        "velocity_cutoff_hz": pa.float64(),
    },
    "imu": {
        name: pa.float64()
        for name in (
            "accel_noise_density",
            "gyro_noise_density",
            "accel_bias_std",
            "accel_bias_walk",
            "gyro_bias_std",
            "gyro_bias_walk",
            "bandwidth_hz",
            "rate_hz",
            "latency_s",
        )
    },
}

OUTCOME = [
    pa.field("diverged", pa.bool_(), nullable=False),
    pa.field("diverged_t_s", pa.float64()),
    pa.field("diverged_reason", pa.string()),
    pa.field("wall_time_s", pa.float64()),
]

_SCALARS = {float: pa.float64(), int: pa.int64(), str: pa.string(), bool: pa.bool_()}


def metric_columns() -> dict[str, pa.DataType]:
    """Every scalar field of :class:`Metrics` (lists are left out), in order."""
    hints = typing.get_type_hints(Metrics)
    out = {}
    for f in dataclasses.fields(Metrics):
        hint = _scalar(hints[f.name])
        if hint is not None:
            out[f.name] = _SCALARS[hint]
    out["reduction_factor"] = pa.float64()
    return out


def sensor_columns() -> dict[str, pa.DataType]:
    """The sensor record flattened: ``sensor.<group>.<key>``."""
    return {
        f"sensor.{group}.{key}": kind
        for group, keys in SENSOR_RECORD.items()
        for key, kind in keys.items()
    }


def study_schema(runs: list[RunSpec], paths, metadata: dict | None = None) -> pa.Schema:
    """The schema of a study's results.

    Args:
        runs: the study's runs (their values type the path columns).
        paths: the dotted paths the study sets, in order.
        metadata: key-value pairs stored with the schema (the study file).

    Raises:
        StudyError: a path whose values do not share one type.
    """
    fields = list(IDENTITY)
    names = {f.name for f in fields}
    for path in paths:
        if path in names:
            raise StudyError(f"{path}: the name of a results column of its own")
        fields.append(pa.field(path, _path_type(path, [r.values[path] for r in runs])))
        names.add(path)
    for columns in (metric_columns(), sensor_columns()):
        for name, kind in columns.items():
            if name not in names and name not in {f.name for f in OUTCOME}:
                fields.append(pa.field(name, kind))
                names.add(name)
    fields += OUTCOME
    return pa.schema(fields, metadata=metadata)


def _path_type(path: str, values: list) -> pa.DataType:
    try:
        kind = pa.array(values).type
    except (pa.ArrowInvalid, pa.ArrowTypeError) as err:
        raise StudyError(f"{path}: its values do not share one type ({err})") from err
    return pa.float64() if pa.types.is_null(kind) else kind


def _scalar(hint):
    """float, int, str or bool for a scalar hint (``X | None`` too); else None."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        hint = options[0] if len(options) == 1 else None
    return hint if hint in _SCALARS else None


def flatten_sensor(record: dict) -> dict:
    """The sensor record as ``sensor.<group>.<key>`` columns (None: null)."""
    out = {}
    for group, keys in SENSOR_RECORD.items():
        values = record.get(group) or {}
        for key in keys:
            out[f"sensor.{group}.{key}"] = values.get(key)
    return out
