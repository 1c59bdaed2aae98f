"""The tables of ``mmnn paper``: which scenario goes where, and how they read.

Written as Markdown and CSV; :func:`headline_lines` is what ``mmnn paper``
prints of them (``--tables``: all of :func:`summary_markdown`).

Scenario names say what they are: ``paper_<experiment><variant>``, with the
variant a suffix (``_realistic``, ``_robust``, ...; none for the paper's ideal
sensors). :func:`scenario_variant` reads a name; :data:`TABLES` lays out the
reproduction table (the three sensor cases) and the hardware table (the
realistic default and what changes it).
"""

from __future__ import annotations

import csv
import io
import math

from ..decouplers import DECOUPLERS, DEFAULT_DECOUPLER

#: Variant suffix -> (column key, column label).
VARIANTS: dict[str, tuple[str, str]] = {
    "": ("ideal", "ideal sensors"),
    "_realistic": ("realistic", "realistic: hardware-faithful sensors"),
    "_stress": ("stress", "stress: 50 um / 5 ms / 250 Hz, joints 125 Hz / 4 ms"),
    "_ideal_joints": ("ideal_joints", "realistic end-point, ideal joints"),
    "_robust": ("robust", "robust: model error, payload, friction"),
    "_flexible": ("flexible", "flexible macro (3 Hz mode)"),
    "_realistic_imu": ("realistic_imu", "realistic + base IMU"),
}

#: The tables: name -> the variants it shows side by side.
TABLES: dict[str, tuple[str, ...]] = {
    "reproduction": ("ideal", "realistic", "stress"),
    "hardware": ("realistic", "ideal_joints", "robust", "flexible", "realistic_imu"),
}

#: How each case is named in the tables.
CASE_LABELS = {name: entry.label for name, entry in DECOUPLERS.items()}


def scenario_variant(name: str) -> tuple[str | None, str]:
    """``(experiment, variant)`` of a scenario name, e.g. ``("B", "robust")``.

    Names that do not follow ``paper_<a|b><suffix>`` give ``(None, name)``.
    """
    parts = name.split("_", 2)
    if len(parts) < 2 or parts[0] != "paper" or len(parts[1]) != 1:
        return None, name
    suffix = "_" + parts[2] if len(parts) == 3 else ""
    if suffix not in VARIANTS:
        return None, name
    return parts[1].upper(), VARIANTS[suffix][0]


def variant_label(variant: str) -> str:
    """The column label of a variant key."""
    for key, label in VARIANTS.values():
        if key == variant:
            return label
    return variant


def table_layout() -> dict:
    """The tables as ``summary.json`` records them: columns and their labels."""
    return {
        name: {"columns": list(columns), "labels": [variant_label(c) for c in columns]}
        for name, columns in TABLES.items()
    }


def diverged_text(record: dict) -> str:
    """What a table shows for a run that diverged: ``"diverged at 0.206 s"``.

    Args:
        record: the run's entry in ``summary.json``'s ``diverged``
            (``t`` [s], ``reason``).
    """
    return f"diverged at {record['t']:.3g} s"


def diverged_note(scenario: str, case: str, record: dict) -> str:
    """Why a run diverged, for a table's footnote (and a cell's tooltip)."""
    label = CASE_LABELS.get(case, case)
    return f"{label} on {scenario}: {record.get('reason', 'no reason recorded')}"


def _cell(
    row: dict | None,
    diverged: dict | None = None,
    note: int = 0,
    correction: bool = True,
) -> str:
    """``2.93 (178.9x, correction 0.49)``; ``diverged at 0.206 s [1]``; empty."""
    if diverged is not None:
        return diverged_text(diverged) + (f" [{note}]" if note else "")
    if row is None:
        return ""
    rms = row["rms_error_m"] * 1e6
    factor = row["reduction_factor"]
    effort = row.get("correction_rms_m_s2")
    text = f"{rms:.3g} ({float(factor):.1f}x"
    if correction and effort is not None and math.isfinite(effort) and effort > 0:
        text += f", correction {effort:.2g}"
    return text + ")"


def summary_markdown(summary: dict, notes: list[str] | tuple = ()) -> str:
    """Every table of the summary as Markdown, one per experiment.

    Args:
        summary: the content of ``summary.json``.
        notes: Markdown lines of a last section, "Notes" (what the
            terminal says in one line: :func:`notes_markdown`).
    """
    blocks = summary["scenarios"]
    lines = []
    for table, columns in TABLES.items():
        for experiment in ("A", "B"):
            names = {}
            for name in blocks:
                exp, variant = scenario_variant(name)
                if exp == experiment and variant in columns:
                    names[variant] = name
            if not names:
                continue
            shown = [c for c in columns if c in names]
            title = "reproduction" if table == "reproduction" else "hardware"
            lines += [
                f"**Experiment {experiment}, {title}** — RMS true error [um] "
                "(RMS(none)/RMS, RMS of the correction [m/s^2])",
                "",
                "| decoupler | " + " | ".join(variant_label(c) for c in shown) + " |",
                "|---|" + "---:|" * len(shown),
            ]
            cases = list(
                dict.fromkeys(
                    c
                    for v in shown
                    for key in ("cases", "diverged")
                    for c in blocks[names[v]].get(key, {})
                )
            )
            footnotes = []
            for case in cases:
                cells = []
                for v in shown:
                    record = blocks[names[v]].get("diverged", {}).get(case)
                    if record is not None:
                        footnotes.append(diverged_note(names[v], case, record))
                    cells.append(
                        _cell(
                            blocks[names[v]]["cases"].get(case), record, len(footnotes)
                        )
                    )
                lines.append(
                    f"| {CASE_LABELS.get(case, case)} | " + " | ".join(cells) + " |"
                )
            coupling = [
                blocks[names[v]]["cases"].get("none", {}).get("coupling_rms_m_s2")
                for v in shown
            ]
            if all(c is not None for c in coupling):
                lines.append(
                    "| *true coupling, RMS [m/s^2]* | "
                    + " | ".join(f"{c:.2g}" for c in coupling)
                    + " |"
                )
            lines.append("")
            if footnotes:
                lines += [f"[{n}] {note}" for n, note in enumerate(footnotes, 1)]
                lines.append("")
    seeds = ", ".join(f"{n}: {b['seed']}" for n, b in blocks.items())
    windows = sorted(
        {f"{b['window_s'][0]:g}-{b['window_s'][1]:g} s" for b in blocks.values()}
    )
    lines.append(
        f"True end-point error over the metrics window ({', '.join(windows)}); "
        f"seeds: {seeds}. Default decoupler: {summary.get('default_decoupler')}. "
        f"mmnn {summary['mmnn_version']}."
    )
    if notes:
        lines += ["", "**Notes**", "", *notes]
    return "\n".join(lines) + "\n"


def _runs(summary: dict) -> int:
    blocks = summary["scenarios"].values()
    return sum(len(b["cases"]) + len(b.get("diverged", {})) for b in blocks)


def notes_line(
    summary: dict, supervised: dict, warnings_repeated: int = 0
) -> str | None:
    """What the runs' notes come to, in one line (None: nothing to note).

    Args:
        summary: the content of ``summary.json`` (its divergences).
        supervised: ``{(scenario, case): record}``, the runs whose
            supervisor acted (:func:`~mmnn.experiments.paper.supervised_runs`).
        warnings_repeated: warnings kept and not printed.
    """
    parts = []
    if supervised:
        runs = sum(
            1
            for b in summary["scenarios"].values()
            for case in (*b["cases"], *b.get("diverged", {}))
            if case == DEFAULT_DECOUPLER
        )
        parts.append(f"supervisor acted in {len(supervised)} of {runs} default runs")
    diverged = [
        case for b in summary["scenarios"].values() for case in b.get("diverged", {})
    ]
    if diverged:
        cases = ", ".join(dict.fromkeys(diverged))
        parts.append(f"{len(diverged)} of {_runs(summary)} runs diverged ({cases})")
    if warnings_repeated:
        parts.append(f"{warnings_repeated} warnings not shown")
    if not parts:
        return None
    return "notes in summary.md: " + "; ".join(parts)


def notes_markdown(
    summary: dict, supervised: dict, warnings: list[str] | tuple = ()
) -> list[str]:
    """The notes of ``summary.md``: the supervisor's actions, divergences, warnings.

    Args:
        summary: the content of ``summary.json``.
        supervised: as :func:`notes_line` takes it.
        warnings: Markdown list items of the command's warnings
            (:meth:`mmnn.terminal.WarningDigest.details`).
    """
    from ..networks.supervisor import describe

    lines = []
    if supervised:
        count = len(supervised)
        lines.append(
            f"- The default decoupler's supervisor acted in {count} "
            f"run{'s' if count > 1 else ''}:"
        )
        for (name, case), record in supervised.items():
            first, *rest = describe(record)
            lines.append(f"  - {name} ({case}): {first.removeprefix('supervisor: ')}")
            lines += [f"    - {line.strip()}" for line in rest]
    for name, block in summary["scenarios"].items():
        for case, record in block.get("diverged", {}).items():
            lines.append(
                f"- {name} ({case}) diverged at {record['t']:.4g} s: {record['reason']}"
            )
    if warnings:
        lines += ["- Warnings, one line of each kind on the terminal:", *warnings]
    return lines


#: The variant :func:`headline_lines` shows, and the ones it falls back on.
HEADLINE_VARIANTS = ("realistic", "ideal", "stress")
#: The cases that are neither alternatives nor references in the headline.
_NOT_ALTERNATIVES = {"none", DEFAULT_DECOUPLER}


def _headline_cell(block: dict, case: str | None) -> str:
    """A case's cell of :func:`summary_markdown` without the correction, or -."""
    if case is None:
        return "-"
    row, diverged = block["cases"].get(case), block.get("diverged", {}).get(case)
    return _cell(row, diverged, correction=False) or "-"


def best_alternative(block: dict) -> str | None:
    """The case of least RMS error that is not none, the default or a reference."""
    rows = {
        case: row["rms_error_m"]
        for case, row in block["cases"].items()
        if case not in _NOT_ALTERNATIVES
        and not (case in DECOUPLERS and DECOUPLERS[case].privileged)
        and math.isfinite(row["rms_error_m"])
    }
    return min(rows, key=rows.get) if rows else None


def headline_lines(summary: dict) -> list[str]:
    """Experiments A and B under realistic sensors, at a glance (4 lines).

    Per experiment: no decoupler's RMS true error [um], then mmnn's default,
    the best of the alternatives and the sensor-limited floor, each with its
    reduction RMS(none)/RMS, as :func:`summary_markdown` writes them. An
    experiment run without realistic sensors shows its ideal (or stress)
    scenario; none of the paper's scenarios: no lines.
    """
    blocks = summary["scenarios"]
    where = {scenario_variant(name): name for name in blocks}
    rows = []
    for experiment in ("A", "B"):
        variant = next((v for v in HEADLINE_VARIANTS if (experiment, v) in where), None)
        if variant is None:
            continue
        block = blocks[where[(experiment, variant)]]
        alternative = best_alternative(block)
        cells = [
            f"{experiment} {variant}",
            f"{block['cases']['none']['rms_error_m'] * 1e6:.3g}"
            if "none" in block["cases"]
            else "-",
            _headline_cell(block, DEFAULT_DECOUPLER),
            f"{alternative} {_headline_cell(block, alternative)}"
            if alternative is not None
            else "-",
            _headline_cell(block, "floor" if "floor" in block["cases"] else None),
        ]
        rows.append(cells)
    if not rows:
        return []
    head = ["", "none", f"default ({DEFAULT_DECOUPLER})", "best alternative", "floor"]
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]

    def line(cells):
        return "  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True))

    return [
        "RMS true error [um] (reduction RMS(none)/RMS) over the metrics window",
        line(head).rstrip(),
        *(line(r).rstrip() for r in rows),
    ]


#: Columns of ``summary.csv``.
CSV_COLUMNS = (
    "scenario",
    "experiment",
    "variant",
    "decoupler",
    "rms_error_m",
    "max_error_m",
    "reduction_factor",
    "correction_rms_m_s2",
    "coupling_rms_m_s2",
    "mini_torque_rms_nm",
    "seed",
    "diverged_at_s",
)


def summary_csv(summary: dict) -> str:
    """One row per scenario and decoupler (the columns of :data:`CSV_COLUMNS`).

    A run that diverged has empty figures and the time it stopped at.
    """
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(CSV_COLUMNS)
    for name, block in summary["scenarios"].items():
        experiment, variant = scenario_variant(name)
        for case, row in block["cases"].items():
            writer.writerow(
                [name, experiment or "", variant, case]
                + [row.get(key) for key in CSV_COLUMNS[4:10]]
                + [block["seed"], ""]
            )
        for case, record in block.get("diverged", {}).items():
            writer.writerow(
                [name, experiment or "", variant, case]
                + [None] * 6
                + [block["seed"], record["t"]]
            )
    return buffer.getvalue()
