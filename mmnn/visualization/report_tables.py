"""The report's tables, as HTML, from ``summary.json`` of ``mmnn paper``.

- :func:`compact_table`: the reproduction at a glance, experiments A and B
  under ideal, realistic and stress sensors: RMS true error [µm] and its
  reduction RMS(none)/RMS per decoupler;
- :func:`hardware_tables`: the realistic default and what changes it, with
  the correction's RMS beside each reduction, one table per experiment;
- :func:`scenario_table`: one scenario in detail.

Which scenario goes in which column comes from the summary's ``tables``
and each scenario's ``experiment`` and ``variant`` (or, for an older
summary, :func:`~mmnn.experiments.tables.scenario_variant`). Every number
cell carries ``data-scenario``, ``data-case`` and ``data-quantity`` (the key
of the summary it shows), so a test can read the page back. Nothing that
was not computed is shown: no column for a scenario that was not run, an
empty cell for a case that was not.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping

from ..decouplers import LEAGUE
from ..experiments.tables import (
    CASE_LABELS,
    TABLES,
    diverged_note,
    diverged_text,
    scenario_variant,
    variant_label,
)

#: The experiments, in table order, with their disturbance.
EXPERIMENTS = {"A": "sinusoidal", "B": "random"}


def as_float(value) -> float | None:
    """A summary value as a float (``"inf"``/``"nan"`` strings too), or None."""
    if value is None or isinstance(value, bool):
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def format_significant(value: float, digits: int = 3) -> str:
    """``value`` to ``digits`` significant digits, without an exponent."""
    if value == 0 or not math.isfinite(value):
        return "0" if value == 0 else ("∞" if value > 0 else "−∞")
    decimals = max(0, digits - 1 - math.floor(math.log10(abs(value))))
    return f"{value:,.{decimals}f}"


#: Suffixes of large reduction factors.
_MULTIPLES = (("M", 1e6), ("k", 1e3))


def format_reduction(value: float) -> str:
    """A reduction factor: ``0.0058×``, ``39.8×``, ``1,585×``, ``63.1k×``."""
    if not math.isfinite(value):
        return "∞" if value > 0 else ""
    if abs(value) < 1:  # worse than none: keep its digits (0.0058×)
        return f"{format_significant(value, 2)}×"
    if abs(value) < 100:
        return f"{value:.1f}×"
    if abs(value) < 1e4:
        return f"{value:,.0f}×"
    suffix, unit = next((s, u) for s, u in _MULTIPLES if abs(value) >= u)
    return f"{format_significant(value / unit)}{suffix}×"


#: How each quantity is shown: scale to the shown unit, and a formatter.
QUANTITIES = {
    "rms_error_m": (1e6, format_significant),  # [µm]
    "max_error_m": (1e6, format_significant),  # [µm]
    "reduction_factor": (1.0, format_reduction),
    "correction_rms_m_s2": (1.0, lambda v: format_significant(v, 2)),
    "coupling_rms_m_s2": (1.0, lambda v: format_significant(v, 2)),
    "mini_torque_rms_nm": (1.0, lambda v: format_significant(v, 3)),
    "macro_amplitude_rad": (1.0, lambda v: format_significant(v, 3)),
}


def _cell(scenario: str, case: str, row: Mapping | None, quantity: str) -> str:
    """A number cell, or an empty one when the value was not computed."""
    value = None if row is None else as_float(row.get(quantity))
    if value is None or math.isnan(value):
        return "<td></td>"
    scale, show = QUANTITIES[quantity]
    return (
        f"<td class='num' data-scenario='{html.escape(scenario)}' "
        f"data-case='{html.escape(case)}' data-quantity='{quantity}'>"
        f"{html.escape(show(value * scale))}</td>"
    )


class _Notes:
    """A table's footnotes: why each run it shows as diverged stopped."""

    def __init__(self, table_id: str):
        self.table_id = table_id
        self.notes: list[str] = []

    def cell(self, scenario: str, case: str, record: Mapping, span: int) -> str:
        """The cell of a diverged run, over ``span`` columns, with its note.

        Its text is :func:`~mmnn.experiments.tables.diverged_text` (as in
        ``summary.md``), its tooltip and footnote the reason.
        """
        note = diverged_note(scenario, case, record)
        self.notes.append(note)
        anchor = f"{self.table_id}-note-{len(self.notes)}"
        return (
            f"<td class='diverged' colspan='{span}' "
            f"data-scenario='{html.escape(scenario)}' "
            f"data-case='{html.escape(case)}' data-quantity='diverged' "
            f"title='{html.escape(note)}'>{html.escape(diverged_text(record))}"
            f"<sup><a href='#{anchor}'>{len(self.notes)}</a></sup></td>"
        )

    def footer(self, columns: int) -> str:
        """``<tfoot>`` with the notes, or nothing."""
        if not self.notes:
            return ""
        items = "<br>".join(
            f"<span id='{self.table_id}-note-{n}'><sup>{n}</sup> "
            f"{html.escape(note)}</span>"
            for n, note in enumerate(self.notes, 1)
        )
        return (
            f"<tfoot><tr><td colspan='{columns}' class='note'>{items}</td></tr></tfoot>"
        )


def _row_cells(name: str, block: Mapping, case: str, quantities, notes: _Notes) -> str:
    """A scenario's cells on a case's row: its numbers, or its divergence."""
    record = block.get("diverged", {}).get(case)
    if record is not None:
        return notes.cell(name, case, record, len(quantities))
    return "".join(_cell(name, case, block["cases"].get(case), q) for q in quantities)


def placement(summary: Mapping) -> dict[tuple[str, str], str]:
    """``(experiment, variant)`` -> scenario name, for the scenarios run."""
    out = {}
    for name, block in summary.get("scenarios", {}).items():
        experiment, variant = block.get("experiment"), block.get("variant")
        if experiment is None or variant is None:
            experiment, variant = scenario_variant(name)
        if experiment is not None:
            out[(experiment, variant)] = name
    return out


def _columns(summary: Mapping, table: str) -> list[str]:
    layout = summary.get("tables", {}).get(table, {})
    return list(layout.get("columns") or TABLES[table])


def _cases(summary: Mapping, names) -> list[str]:
    """The cases of these scenarios, run or diverged, in the league's order.

    Cases outside :data:`~mmnn.decouplers.LEAGUE` follow, in the order they
    ran.
    """
    blocks = summary.get("scenarios", {})
    cases = dict.fromkeys(
        c
        for n in names
        for key in ("cases", "diverged")
        for c in blocks[n].get(key, {})
    )
    rank = {case: i for i, case in enumerate(LEAGUE)}
    return sorted(cases, key=lambda c: rank.get(c, len(rank)))


def _grouped_table(
    summary: Mapping,
    table: str,
    quantities: tuple[tuple[str, str], ...],
    table_id: str,
    caption: str,
    experiments=tuple(EXPERIMENTS),
) -> str:
    """Rows: decouplers; column groups: experiment x variant x quantities."""
    where = placement(summary)
    columns = _columns(summary, table)
    groups = [
        (experiment, variant, where[(experiment, variant)])
        for experiment in experiments
        for variant in columns
        if (experiment, variant) in where
    ]
    if not groups:
        return ""
    blocks = summary["scenarios"]
    width = len(quantities)
    head_experiments = "".join(
        f"<th colspan='{width * sum(1 for g in groups if g[0] == e)}' "
        f"class='group'>{e} ({html.escape(kind)})</th>"
        for e, kind in EXPERIMENTS.items()
        if any(g[0] == e for g in groups)
    )
    head_variants = "".join(
        f"<th colspan='{width}' class='group' title='{html.escape(variant_label(v))}'>"
        f"{html.escape(_short(v))}</th>"
        for _, v, _ in groups
    )
    head_quantities = "".join(
        f"<th class='q'>{label}</th>" for _ in groups for _, label in quantities
    )
    rows = []
    notes = _Notes(table_id)
    keys = [quantity for quantity, _ in quantities]
    for case in _cases(summary, [name for *_, name in groups]):
        cells = "".join(
            _row_cells(name, blocks[name], case, keys, notes) for *_, name in groups
        )
        label = html.escape(CASE_LABELS.get(case, case))
        rows.append(f"<tr><th class='case'>{label}</th>{cells}</tr>")
    return (
        f"<table id='{table_id}' class='grid'><caption>{caption}<br>"
        f"<span class='meta'>{_variant_notes(summary, table)}</span></caption>"
        f"<thead><tr><th rowspan='3' class='head'>decoupler</th>{head_experiments}"
        f"</tr><tr>{head_variants}</tr><tr>{head_quantities}</tr></thead>"
        f"<tbody>{''.join(rows)}</tbody>{notes.footer(1 + width * len(groups))}"
        "</table>"
    )


def _short(variant: str) -> str:
    """A variant's column head: its key in words (the label is its tooltip)."""
    return variant.replace("_", " ")


def _variant_notes(summary: Mapping, table: str) -> str:
    """What each column head means, for the caption."""
    where = {variant for _, variant in placement(summary)}
    notes = []
    for v in _columns(summary, table):
        label = variant_label(v)
        if v not in where or label == _short(v):
            continue
        short = _short(v)
        if label.startswith(f"{short}: "):  # "stress: 50 um / ..."
            label = label[len(short) + 2 :]
        notes.append(f"<i>{html.escape(short)}</i>: {html.escape(label)}")
    return "; ".join(notes)


def compact_table(summary: Mapping) -> str:
    """Experiments A and B x {ideal, realistic, stress}: RMS [µm], reduction."""
    return _grouped_table(
        summary,
        "reproduction",
        (("rms_error_m", "RMS µm"), ("reduction_factor", "÷")),
        "compact",
        "RMS true end-point error [µm] over each metrics window, and its "
        "reduction RMS(none)/RMS (÷)",
    )


def hardware_tables(summary: Mapping) -> str:
    """The realistic default and its variants, with the correction's RMS.

    One table per experiment (ids ``hardware-A``, ``hardware-B``): three
    numbers for each of five variants are as many columns as a page holds.
    """
    return "\n".join(
        _grouped_table(
            summary,
            "hardware",
            (
                ("rms_error_m", "RMS µm"),
                ("reduction_factor", "÷"),
                ("correction_rms_m_s2", "correction m/s²"),
            ),
            f"hardware-{experiment}",
            f"Experiment {experiment} ({kind}): RMS true error [µm], reduction "
            "RMS(none)/RMS (÷) and the correction's RMS [m/s²]",
            experiments=(experiment,),
        )
        for experiment, kind in EXPERIMENTS.items()
    ).strip()


def _lyapunov(row: Mapping) -> str:
    checks = row.get("lyapunov_inside") or []
    parts = []
    for check in checks:
        marks = "/".join(
            "n/a" if check.get(k) is None else ("yes" if check[k] else "no")
            for k in ("eq38", "eq40", "eq41")
        )
        parts.append(f"{check.get('axis', '?')}: {marks}")
    return html.escape(", ".join(parts))


#: The detail table's columns: summary key, head.
DETAIL = (
    ("rms_error_m", "RMS error [µm]"),
    ("max_error_m", "max error [µm]"),
    ("reduction_factor", "RMS(none)/RMS"),
    ("correction_rms_m_s2", "correction RMS [m/s²]"),
    ("mini_torque_rms_nm", "mini torque RMS [N m]"),
    ("macro_amplitude_rad", "macro amplitude [rad]"),
)


def scenario_table(name: str, block: Mapping) -> str:
    """One scenario: every case's figures of merit and Lyapunov checks."""
    heads = "".join(f"<th>{head}</th>" for _, head in DETAIL)
    rows = []
    show_lyapunov = any(r.get("lyapunov_inside") for r in block["cases"].values())
    keys = [key for key, _ in DETAIL]
    notes = _Notes(f"detail-{name}")
    for case in _cases({"scenarios": {name: block}}, [name]):
        row = block["cases"].get(case)
        cells = _row_cells(name, block, case, keys, notes)
        if show_lyapunov:
            cells += f"<td>{_lyapunov(row or {})}</td>"
        label = html.escape(CASE_LABELS.get(case, case))
        rows.append(f"<tr><th class='case'>{label}</th>{cells}</tr>")
    lyapunov = "<th>Lyapunov bounds (38/40/41)</th>" if show_lyapunov else ""
    return (
        f"<table id='detail-{html.escape(name)}' class='detail'><thead><tr>"
        f"<th class='head'>decoupler</th>{heads}{lyapunov}</tr></thead>"
        f"<tbody>{''.join(rows)}</tbody>"
        f"{notes.footer(1 + len(keys) + show_lyapunov)}</table>"
    )
