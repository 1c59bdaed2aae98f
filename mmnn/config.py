"""Turn TOML tables into typed, frozen settings with helpful errors.

A scenario file is read table by table into dataclasses. Unknown keys are
errors (a typo must not silently fall back to a default), and every message
names the table and key, e.g. ``[decoupler.rbf] adaptation_gian: unknown
key``. A settings class with its own layout (one table per decoupler type)
reads itself through a ``from_table(table, where)`` class method and writes
itself back through ``to_table()``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import types
import typing
from collections.abc import Mapping
from pathlib import Path

from .errors import ScenarioError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib


def read_toml(path: str | Path) -> dict:
    """Parse a TOML file.

    Raises:
        ScenarioError: the file is missing, unreadable, not UTF-8 or not
            valid TOML.
    """
    path = Path(path)
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError as err:
        raise ScenarioError(f"scenario file {path} does not exist") from err
    except IsADirectoryError as err:
        raise ScenarioError(f"scenario file {path} is a directory") from err
    except UnicodeDecodeError as err:
        raise ScenarioError(
            f"scenario file {path} is not UTF-8 text (byte {err.start}: "
            f"{err.object[err.start : err.start + 1]!r}); TOML files are UTF-8"
        ) from err
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"scenario file {path} is not valid TOML: {err}") from err
    except OSError as err:
        raise ScenarioError(
            f"scenario file {path} cannot be read: {err.strerror or err}"
        ) from err


def from_table(cls, table: Mapping | None, where: str):
    """Build dataclass ``cls`` from a TOML table, checking keys and types.

    Args:
        cls: a dataclass type; field annotations drive the checks.
        table: the table (None gives all defaults).
        where: table name for messages, e.g. ``"[decoupler]"``.

    Raises:
        ScenarioError: unknown key, missing required key, or wrong type.
    """
    table = dict(table or {})
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls)}
    for key in table:
        if key not in known:
            raise ScenarioError(
                f"{where} {key}: unknown key; known keys are {', '.join(sorted(known))}"
            )
    values = {}
    for name, field in known.items():
        if name in table:
            values[name] = coerce(table[name], hints[name], f"{where} {name}")
        elif (
            field.default is dataclasses.MISSING
            and field.default_factory is dataclasses.MISSING
        ):
            raise ScenarioError(f"{where} {name}: required key is missing")
    try:
        return cls(**values)
    except ScenarioError:
        raise
    except (ValueError, TypeError) as err:
        raise ScenarioError(f"{where}: {err}") from err


def coerce(value, hint, where: str):
    """Check ``value`` against type ``hint`` (as read from TOML) and convert it."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is typing.Any:
        return value
    if origin in (typing.Union, types.UnionType):
        errors = []
        for option in args:
            if option is type(None):
                if value is None:
                    return None
                continue
            try:
                return coerce(value, option, where)
            except ScenarioError as err:
                errors.append(str(err))
        raise ScenarioError(f"{where}: {value!r} matches none of the accepted types")
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ScenarioError(f"{where}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(
                coerce(v, args[0], f"{where}[{i}]") for i, v in enumerate(value)
            )
        if len(args) != len(value):
            raise ScenarioError(
                f"{where}: expected {len(args)} entries, got {len(value)}"
            )
        return tuple(
            coerce(v, a, f"{where}[{i}]")
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if origin in (dict, Mapping) or hint is dict:
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{where}: expected a table, got {value!r}")
        if args:
            return {
                str(k): coerce(v, args[1], f"{where}.{k}") for k, v in value.items()
            }
        return dict(value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: expected an integer, got {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: expected true or false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: expected a string, got {value!r}")
        return value
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{where}: expected a table, got {value!r}")
        reader = getattr(hint, "from_table", None)
        if reader is not None:
            return reader(value, where)
        return from_table(hint, value, where)
    return value


def to_table(settings) -> dict:
    """Dataclass -> plain dict (tuples as lists), for JSON and TOML output."""
    custom = getattr(settings, "to_table", None)
    if custom is not None and dataclasses.is_dataclass(settings):
        return custom()
    if dataclasses.is_dataclass(settings):
        return {
            f.name: to_table(getattr(settings, f.name))
            for f in dataclasses.fields(settings)
        }
    if isinstance(settings, (list, tuple)):
        return [to_table(v) for v in settings]
    if isinstance(settings, Mapping):
        return {k: to_table(v) for k, v in settings.items()}
    return settings


def json_safe(value):
    """Make ``value`` JSON-serialisable: numpy scalars to Python, inf/nan to strings."""
    if isinstance(value, Mapping):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
