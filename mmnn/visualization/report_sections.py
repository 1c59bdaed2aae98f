"""The report's folded sections: the paper's figures and every scenario.

Part of ``index.html`` (:mod:`.report`): the figures grouped by scenario
(the paper's Figs. 4-7 apart), each group a closed ``<details>``; every
scenario's description, table (:func:`.report_tables.scenario_table`) and
figures in one fold, its heading saying when a run diverged. Links are
relative to the output directory; each PNG links its SVG and PDF.
"""

from __future__ import annotations

import html
import os
import re
from collections.abc import Mapping
from pathlib import Path

from .figures import scenario_title
from .report_tables import as_float, format_significant, scenario_table


def relative(path: Path, root: Path) -> str:
    """``path`` relative to ``root``, as a URL path."""
    return Path(os.path.relpath(Path(path).resolve(), root.resolve())).as_posix()


def diverged_count(block: Mapping) -> int:
    """How many runs of a scenario's summary block diverged."""
    return len(block.get("diverged") or {})


_WHAT = {
    "error": "True end-point error norm [µm], log scale, for every case.",
    "network": "The paper's RBF: weight norms, and the network output against "
    "the true coupling.",
    "macro": "The macro joint angle.",
    "torques": "The mini's joint torques (the paper's RBF).",
}


def _caption(key: str, path: Path) -> str:
    match = re.fullmatch(r"fig(\d+)", key)
    if match:
        # fig<N>_<axis>_<kind>.png, see figures.paper_figures
        parts = Path(path).stem.split("_")
        axis = parts[1] if len(parts) > 1 else "?"
        kind = parts[2] if len(parts) > 2 else ""
        return (
            f"Fig. {match.group(1)} analogue: end-point {axis} deviation from the "
            f"reference [µm] under the {kind} disturbance, with and without the "
            "network."
        )
    kind = key.partition("_")[0]
    return _WHAT.get(kind, key)


def figures_by_scenario(
    figures: Mapping[str, Path], summary: dict
) -> dict[str | None, list[tuple[str, Path]]]:
    """The figures by scenario (None: the paper's Figs. 4-7), in page order."""
    grouped: dict[str | None, list[tuple[str, Path]]] = {}
    for key, path in sorted(figures.items(), key=lambda kv: _order(kv[0], summary)):
        scenario = None if re.fullmatch(r"fig\d+", key) else key.partition("_")[2]
        grouped.setdefault(scenario or None, []).append((key, path))
    return grouped


def _figure_grid(out: Path, figures: list[tuple[str, Path]]) -> str:
    return (
        "<div class='figures'>"
        + "".join(figure_html(out, path, _caption(key, path)) for key, path in figures)
        + "</div>"
    )


def paper_figures_html(out: Path, figures: list[tuple[str, Path]]) -> str:
    """The paper's Figs. 4-7, and the frequency sweep when present, folded."""
    parts = []
    if figures:
        parts.append(
            "<details id='paper-figures'><summary>The paper's Figs. 4-7 "
            f"<span class='meta'>({len(figures)} figures)</span></summary>"
            f"{_figure_grid(out, figures)}</details>"
        )
    attenuation = out / "frequency" / "attenuation.png"
    if attenuation.is_file():
        caption = (
            "Attenuation RMS(none)/RMS(case) of the sinusoidal disturbance "
            "against its frequency."
        )
        parts.append(
            "<details id='frequency'><summary>Disturbance rejection vs frequency"
            f"</summary>{figure_html(out, attenuation, caption)}</details>"
        )
    if not parts:
        return ""
    return "<section id='figures'><h2>Figures</h2>\n" + "\n".join(parts) + "</section>"


def _order(key: str, summary: dict) -> tuple:
    match = re.fullmatch(r"fig(\d+)", key)
    if match:
        return (0, int(match.group(1)), 0)
    kind, _, scenario = key.partition("_")
    names = list(summary.get("scenarios", {}))
    position = names.index(scenario) if scenario in names else len(names)
    rank = {"error": 0, "network": 1, "macro": 2, "torques": 3}.get(kind, 9)
    return (1, position, rank)


def figure_html(out: Path, path: Path, caption: str) -> str:
    """One figure: its PNG, its caption, links to its SVG and PDF if present."""
    src = html.escape(relative(path, out))
    vectors = "".join(
        f" <a href='{html.escape(relative(other, out))}'>{kind}</a>"
        for kind, other in (
            ("SVG", Path(path).with_suffix(".svg")),
            ("PDF", Path(path).with_suffix(".pdf")),
        )
        if other.is_file()
    )
    return (
        f"<figure><img src='{src}' alt='{html.escape(caption)}' loading='lazy'>"
        f"<figcaption>{html.escape(caption)}{vectors}</figcaption></figure>"
    )


def detail_html(
    out: Path, summary: dict, figures: Mapping[str | None, list[tuple[str, Path]]]
) -> str:
    """Every scenario, folded: what it is, its table, its figures."""
    blocks = summary.get("scenarios", {})
    names = list(blocks) + [n for n in figures if n is not None and n not in blocks]
    if not names:
        return ""
    parts = ["<section id='detail'><h2>Every scenario in detail</h2>"]
    for name in names:
        block = blocks.get(name, {})
        drawn = figures.get(name, [])
        notes = [f"{len(drawn)} figure{'s' * (len(drawn) != 1)}"] if drawn else []
        diverged = diverged_count(block)
        flag = (
            f" <span class='diverged'>{diverged} run{'s' * (diverged != 1)} "
            "diverged</span>"
            if diverged
            else ""
        )
        meta = f" <span class='meta'>{', '.join(notes)}</span>" if notes else ""
        parts.append(
            f"<details id='scenario-{html.escape(name)}'><summary>"
            f"{html.escape(scenario_title(name)[1])} <code>{html.escape(name)}</code>"
            f"{flag}{meta}</summary>"
        )
        if block:
            parts.append(_scenario_facts(name, block))
            parts.append(scenario_table(name, block))
        if drawn:
            parts.append(_figure_grid(out, drawn))
        parts.append("</details>")
    parts.append("</section>")
    return "\n".join(parts)


def _scenario_facts(name: str, block: Mapping) -> str:
    """A scenario's description, seed, duration, window and true coupling."""
    window = block.get("window_s") or []
    facts = [f"seed {block.get('seed')}", f"{block.get('duration_s')} s"]
    if len(window) == 2:
        facts.append(f"metrics over {window[0]}&ndash;{window[1]} s")
    coupling = as_float(block.get("cases", {}).get("none", {}).get("coupling_rms_m_s2"))
    if coupling is not None:
        facts.append(f"true coupling RMS {format_significant(coupling, 2)} m/s²")
    return (
        f"<p>{html.escape(block.get('description', ''))}<br>"
        f"<span class='meta'>{', '.join(facts)}</span></p>"
    )
