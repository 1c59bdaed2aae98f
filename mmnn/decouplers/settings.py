"""``[decoupler]``: which decoupler a scenario runs, and each type's settings.

The input-space keys (``inputs``, ``ranges``, ``spans``) are shared by every
type; each type's own keys live in its table, ``[decoupler.<type>]``, and
are checked against that type's settings class when the file is read.
``type`` says which one runs; the other tables are kept, so that switching
type (``mmnn run --decoupler X``) runs X with the scenario's X table and
X's defaults only where it has none.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field

from ..config import coerce, from_table, to_table
from ..errors import ScenarioError
from .registry import DECOUPLERS, DEFAULT_DECOUPLER, DEFAULT_INPUTS, owner_of

#: Keys of ``[decoupler]`` itself; every other key must name a type's table.
SHARED_KEYS = ("type", "inputs", "ranges", "spans")


@dataclass(frozen=True)
class DecouplerSettings:
    """``[decoupler]``: the NN term of eq. (17).

    Attributes:
        type: the registered decoupler that runs
            (:data:`mmnn.decouplers.DECOUPLERS`); mmnn's default when unset.
        inputs: selected inputs (see :class:`~mmnn.networks.InputSpace`).
        ranges: declared range ``[low, high]`` per input (or group).
        spans: half-widths around each input's initial value, an
            alternative to ``ranges``.
        tables: each type's own settings, by type name (only the tables a
            scenario gives; :meth:`settings_of` fills in defaults).
    """

    type: str | None = None
    inputs: tuple[str, ...] = DEFAULT_INPUTS
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    spans: dict[str, float] = field(default_factory=dict)
    tables: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self):
        if self.type is not None and self.type not in DECOUPLERS:
            raise ScenarioError(
                f"[decoupler] type: {self.type!r} is not one of {', '.join(DECOUPLERS)}"
            )
        for name, table in self.tables.items():
            if name not in DECOUPLERS:
                raise ScenarioError(
                    f"[decoupler.{name}]: no decoupler type {name!r}; types are "
                    f"{', '.join(DECOUPLERS)}"
                )
            if not isinstance(table, DECOUPLERS[name].settings):
                raise ScenarioError(
                    f"[decoupler.{name}]: expected "
                    f"{DECOUPLERS[name].settings.__name__}, got {type(table).__name__}"
                )

    @property
    def kind(self) -> str:
        """The type that runs: :attr:`type`, or mmnn's default."""
        return self.type or DEFAULT_DECOUPLER

    def settings_of(self, kind: str | None = None):
        """The settings of ``kind`` (default: the type that runs).

        The scenario's ``[decoupler.<kind>]`` table, or the type's defaults.
        """
        kind = kind or self.kind
        if kind not in DECOUPLERS:
            raise ScenarioError(
                f"decoupler {kind!r} is not one of {', '.join(DECOUPLERS)}"
            )
        table = self.tables.get(kind)
        return table if table is not None else DECOUPLERS[kind].settings()

    def with_type(self, kind: str) -> DecouplerSettings:
        """The same settings running ``kind`` (its table kept, or defaults)."""
        return dataclasses.replace(self, type=kind)

    @classmethod
    def from_table(cls, table: Mapping | None, where: str) -> DecouplerSettings:
        """Read ``[decoupler]`` and its per-type sub-tables.

        Raises:
            ScenarioError: an unknown key or type, a key of one type's table
                given to another, or a value of the wrong type.
        """
        table = dict(table or {})
        values: dict = {}
        tables: dict = {}
        hints = typing.get_type_hints(cls)
        for key, value in table.items():
            if key in SHARED_KEYS:
                values[key] = coerce(value, hints[key], f"{where} {key}")
            elif key in DECOUPLERS:
                if not isinstance(value, Mapping):
                    raise ScenarioError(
                        f"{where} {key}: the settings of type {key!r} go in a table "
                        f"[decoupler.{key}]"
                    )
                tables[key] = from_table(
                    DECOUPLERS[key].settings, value, f"[decoupler.{key}]"
                )
            else:
                owners = owner_of(key)
                hint = (
                    f"; it is a key of {', '.join(f'[decoupler.{o}]' for o in owners)}"
                    if owners
                    else ""
                )
                raise ScenarioError(
                    f"{where} {key}: unknown key; [decoupler] takes "
                    f"{', '.join(SHARED_KEYS)} and one table per type "
                    f"({', '.join(DECOUPLERS)}){hint}"
                )
        return cls(**values, tables=tables)

    def to_table(self) -> dict:
        """Plain dict (as in a scenario file) for JSON and TOML output."""
        out = {"type": self.kind}
        out.update(
            inputs=list(self.inputs),
            ranges={k: list(v) for k, v in self.ranges.items()},
            spans=dict(self.spans),
        )
        for name, table in self.tables.items():
            out[name] = to_table(table)
        return out
