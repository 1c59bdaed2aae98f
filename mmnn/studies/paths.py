"""The type of the scenario field a dotted path names.

A study varies scenario settings by dotted paths
(``sensor.end_point.noise_m``, ``disturbance.0.frequency``,
``decoupler.rbf.adaptation_gain``, ``plant.model_error.mass_factor.mini_link_1``).
:func:`field_hint` walks the scenario's dataclasses along the path and
returns the field's type hint, so that a draw can be checked against it
(``uniform`` on an integer field) and its results column typed, before any
run. Whether the path exists in a given scenario is checked by
:func:`mmnn.experiments.sweep.patched` itself.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping

from ..decouplers import DECOUPLERS, DecouplerSettings
from ..experiments.scenario import Scenario
from .errors import StudyError


def field_hint(path: str):
    """The type hint of the scenario field at ``path``.

    Raises:
        StudyError: a part of the path that no scenario field has.
    """
    hint: object = Scenario
    parts = path.split(".")
    for depth, part in enumerate(parts):
        hint = _without_none(hint)
        where = ".".join(parts[: depth + 1])
        if hint is DecouplerSettings and part in DECOUPLERS:
            hint = DECOUPLERS[part].settings
            continue
        origin = typing.get_origin(hint)
        args = typing.get_args(hint)
        if dataclasses.is_dataclass(hint):
            hints = typing.get_type_hints(hint)
            names = [f.name for f in dataclasses.fields(hint) if f.name != "tables"]
            if part not in names:
                extra = (
                    f", or a decoupler type ({', '.join(DECOUPLERS)})"
                    if hint is DecouplerSettings
                    else ""
                )
                raise StudyError(
                    f"{path}: {where!r} is not a setting; known here: "
                    f"{', '.join(names)}{extra}"
                )
            hint = hints[part]
        elif origin is tuple and args:
            if not part.isdigit():
                raise StudyError(f"{path}: {where!r} needs an index (0, 1, ...)")
            index = 0 if args[-1] is Ellipsis else min(int(part), len(args) - 1)
            hint = args[index]
        elif origin in (dict, Mapping) or hint is dict:
            hint = args[1] if args else typing.Any
        elif hint is typing.Any:
            return typing.Any
        else:
            raise StudyError(f"{path}: cannot go into {where!r} (a {_name(hint)})")
    return hint


def _without_none(hint):
    """``X | None`` -> ``X``; other hints unchanged."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(options) == 1:
            return options[0]
        return typing.Union[tuple(options)]  # noqa: UP007 - built from a tuple
    return hint


def _name(hint) -> str:
    return getattr(hint, "__name__", str(hint))
