"""The reproduction on one page: ``DIR/index.html`` of ``mmnn paper``.

A static page (no script of its own), in the order a reader wants it:

1. at a glance, on the first screen: the compact table (experiments A and
   B under ideal, realistic and stress sensors: RMS error and reduction per
   decoupler), beside it the contents list and the runs that diverged,
   under both the meshcat animation of experiment A with and without the
   network;
2. the hardware table (the realistic default and what changes it, with the
   correction's effort);
3. the paper's Figs. 4-7 (and the frequency sweep, when run), folded;
4. every scenario, folded: its table and its figures (relative links, so
   the directory can be moved or served as is; each PNG links its SVG and
   PDF).

A run that diverged shows, in every table, the text ``summary.md`` shows
(:func:`mmnn.experiments.tables.diverged_text`) with its reason as a
footnote and a tooltip; a folded scenario says so in its heading. What was
not computed is left out.
"""

from __future__ import annotations

import html
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from .._version import __version__
from ..experiments.tables import diverged_note, diverged_text, scenario_variant
from ..outputs import write_text_atomic
from .figures import scenario_title
from .meshcat_recorder import Recording, record_html
from .report_tables import (
    as_float,
    compact_table,
    format_significant,
    hardware_tables,
    scenario_table,
)

PAPER_TITLE = "Decoupling of Macro-Mini Manipulator using Adaptive Neural Networks"


@dataclass(frozen=True)
class PaperReport:
    """What :func:`write_paper_report` wrote.

    Attributes:
        index: the page.
        animation: the animation it links to, or None.
    """

    index: Path
    animation: Recording | None


def record_paper_animation(
    results,
    out_dir: str | Path,
    scenario: str = "paper_a",
    case: str = "rbf",
    fps: float = 30.0,
) -> Recording | None:
    """Record ``case`` of ``scenario`` against its no-decoupler run.

    Writes ``out_dir/animation_<scenario>.html``.

    Args:
        results: :class:`mmnn.experiments.paper.PaperResults` (with logs).
        out_dir: the paper's output directory.
        scenario: which experiment.
        case: which decoupler; ``"none"`` is shown as its twin.
        fps: frame rate [1/s].

    Returns:
        The recording, or None when that scenario or case was not run.
    """
    if scenario not in results.scenarios:
        return None
    drawn = animation_part(
        out_dir,
        results.scenarios[scenario],
        results.runs[scenario],
        scenario,
        case,
        fps,
    )
    return drawn.get(ANIMATION)


#: The key of the animation among a scenario's drawings.
ANIMATION = "animation"


def animation_part(
    out_dir: str | Path,
    scenario,
    runs,
    name: str = "paper_a",
    case: str = "rbf",
    fps: float = 30.0,
) -> dict:
    """``run_paper``'s ``after`` for the animation: ``{ANIMATION: recording}`` or {}.

    Records ``case`` against its no-decoupler run when ``scenario`` is
    ``name`` (``out_dir/animation_<name>.html``), in the task that ran it.
    """
    from ..experiments import build_model

    if scenario.name != name or case not in runs or runs[case].log is None:
        return {}
    twin = runs["none"].log if "none" in runs and case != "none" else None
    path = Path(out_dir) / f"animation_{name}.html"
    return {
        ANIMATION: record_html(
            build_model(scenario), runs[case].log, path, twin, fps=fps
        )
    }


def write_paper_report(
    results,
    out_dir: str | Path,
    figures: Mapping[str, Path],
    summary: dict | None = None,
    animation: bool | Recording | None = True,
) -> PaperReport:
    """Write ``out_dir/index.html``, with the animation of experiment A.

    Args:
        results: :class:`mmnn.experiments.paper.PaperResults`.
        out_dir: the paper's output directory.
        figures: the figures of :func:`mmnn.visualization.paper_figures`.
        summary: :func:`mmnn.experiments.paper_summary` of ``results``
            (computed when not given).
        animation: True to record ``animation_paper_a.html`` here (the
            results need their logs), a recording already made, or
            None/False for none.
    """
    from ..experiments import paper_summary

    summary = summary if summary is not None else paper_summary(results)
    recording = animation
    if animation is True:
        recording = record_paper_animation(results, out_dir)
    elif animation is False:
        recording = None
    index = write_index(out_dir, summary, figures, recording)
    return PaperReport(index, recording)


def write_index(
    out_dir: str | Path,
    summary: dict,
    figures: Mapping[str, Path],
    animation: Recording | None = None,
) -> Path:
    """Write ``out_dir/index.html`` (atomically) from a summary and its figures.

    Also shows ``out_dir/frequency/attenuation.png`` when present (written by
    ``mmnn sweep-frequency paper_a --out DIR/frequency``).

    Returns:
        The page's path.
    """
    out = Path(out_dir)
    version = summary.get("mmnn_version", __version__)
    hardware = hardware_tables(summary)
    by_scenario = _figures_by_scenario(figures, summary)
    paper_figures = _paper_figures_html(out, by_scenario.pop(None, []))
    parts = [
        _HEAD.format(title=html.escape(f"mmnn: {PAPER_TITLE}")),
        f"<h1>Reproduction of <i>{html.escape(PAPER_TITLE)}</i></h1>",
        f"<p class='meta'>mmnn {html.escape(str(version))}"
        " &middot; true end-point error over each experiment's metrics window"
        " &middot; <a href='summary.md'>summary.md</a>"
        " &middot; <a href='summary.json'>summary.json</a></p>",
        "<section id='glance'>",
        compact_table(summary),
        "<div id='aside'>",
        _contents_html(summary, bool(hardware), bool(paper_figures)),
        *_animation_html(out, animation),
        "</section>",
        (
            "<section id='hardware-section'><h2>The realistic default and what "
            f"changes it</h2>{hardware}</section>"
            if hardware
            else ""
        ),
        paper_figures,
        _detail_html(out, summary, by_scenario),
        "</body>\n</html>\n",
    ]
    return write_text_atomic(out / "index.html", "\n".join(p for p in parts if p))


def _diverged_count(block: Mapping) -> int:
    return len(block.get("diverged") or {})


def _contents_html(summary: dict, hardware: bool, paper_figures: bool) -> str:
    """The contents list: the page's sections and every scenario."""
    entries = ["<a href='#glance'>At a glance</a>"]
    if hardware:
        entries.append("<a href='#hardware-section'>What changes the default</a>")
    if paper_figures:
        entries.append("<a href='#figures'>The paper's figures</a>")
    groups: dict[str | None, list[str]] = {}
    for name, block in summary.get("scenarios", {}).items():
        experiment, variant = scenario_variant(name)
        flag = ""
        if _diverged_count(block):
            flag = " <span class='diverged'>(diverged)</span>"
        shown = name if experiment is None else variant.replace("_", " ")
        groups.setdefault(experiment, []).append(
            f"<a href='#scenario-{html.escape(name)}' "
            f"title='{html.escape(scenario_title(name)[1])}'>"
            f"{html.escape(shown)}</a>{flag}"
        )
    if groups:
        lines = [
            (f"<b>{html.escape(experiment)}</b> " if experiment else "")
            + " &middot; ".join(links)
            for experiment, links in groups.items()
        ]
        entries.append("<a href='#detail'>Every scenario</a>: " + "; ".join(lines))
    items = "".join(f"<li>{e}</li>" for e in entries)
    return (
        f"<nav id='contents'><b>Contents:</b> <ul>{items}</ul></nav>"
        f"{_diverged_html(summary)}"
    )


def _diverged_html(summary: dict) -> str:
    """The runs that diverged, named on the first screen, or nothing."""
    runs = [
        f"<a href='#scenario-{html.escape(name)}'>"
        f"{html.escape(diverged_note(name, case, record))}</a> "
        f"({html.escape(diverged_text(record))})"
        for name, block in summary.get("scenarios", {}).items()
        for case, record in (block.get("diverged") or {}).items()
    ]
    if not runs:
        return ""
    return (
        f"<p id='diverged'><span class='diverged'>{len(runs)} "
        f"run{'s' * (len(runs) != 1)} diverged:</span> " + "; ".join(runs) + "</p>"
    )


_HEAD = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>
body {{ font: 14px/1.45 system-ui, sans-serif; max-width: 1300px;
  margin: 0 auto; padding: 0 12px 2em; color: #222; }}
h1 {{ font-size: 1.3em; margin: 0.6em 0 0.1em; }}
h2 {{ margin-top: 1.8em; border-bottom: 1px solid #ddd; }}
.meta {{ color: #666; margin: 0 0 0.6em; }}
#glance {{ display: grid; grid-template-columns: max-content 1fr;
  column-gap: 16px; align-items: end; }}
#aside {{ display: flex; flex-direction: column; align-self: stretch;
  justify-content: space-between; }}
#glance > iframe {{ grid-column: 1 / -1; width: 100%; height: 370px;
  border: 1px solid #ccc; }}
#animation-caption {{ color: #555; font-size: 0.9em; margin: 0 0 1em; }}
@media (max-width: 1100px) {{ #glance {{ grid-template-columns: 1fr; }} }}
table {{ border-collapse: collapse; margin: 0.3em 0 1em; }}
table.grid {{ font-size: 12px; }}
table.grid th, table.grid td {{ padding: 2px 4px; }}
caption {{ caption-side: top; text-align: left; font-size: 13px;
  padding-bottom: 4px; max-width: 880px; }}
th, td {{ padding: 2px 6px; border-bottom: 1px solid #e4e4e4; }}
th.group {{ text-align: center; border-left: 1px solid #ccc; font-weight: 600; }}
th.q {{ font-weight: normal; color: #555; text-align: right; }}
th.case, th.head {{ text-align: left; font-weight: normal; white-space: nowrap; }}
td.num {{ text-align: right; font-variant-numeric: tabular-nums;
  white-space: nowrap; }}
table.grid td[data-quantity='rms_error_m'], table.grid td.diverged {{
  border-left: 1px solid #ccc; }}
#contents {{ font-size: 13px; margin: 0 0 0.4em; }}
#diverged {{ font-size: 13px; margin: 0 0 0.6em; }}
#contents ul {{ display: inline; margin: 0; padding: 0; }}
#contents li {{ display: inline; }}
#contents li + li::before {{ content: " | "; color: #999; }}
td.diverged {{ color: #b00020; font-weight: 600; text-align: center;
  white-space: nowrap; }}
span.diverged {{ color: #b00020; font-weight: 600; }}
td.note {{ font-size: 11px; color: #555; border-bottom: none; }}
details {{ margin: 0.4em 0; border: 1px solid #e4e4e4; border-radius: 4px;
  padding: 0.2em 0.6em; }}
details > summary {{ cursor: pointer; font-weight: 600; padding: 0.2em 0; }}
details > summary .meta {{ font-weight: normal; }}
.figures {{ display: grid; gap: 10px 16px;
  grid-template-columns: repeat(auto-fill, minmax(560px, 1fr)); }}
figure {{ margin: 0.5em 0 1em; }}
figure img {{ max-width: 100%; border: 1px solid #eee; }}
figcaption {{ color: #555; font-size: 0.92em; }}
</style>
</head>
<body>"""


def _animation_html(out: Path, animation: Recording | None) -> list[str]:
    """The animation's caption (closing the aside) and its frame (under both)."""
    if animation is None:
        return ["</div>"]
    href = html.escape(_relative(animation.path, out))
    return [
        "<p id='animation-caption'><b>Below:</b> experiment A, the paper's "
        "network beside its red no-network twin; the markers show each "
        f"end-point's error magnified {animation.magnify:g} times. "
        f"<a href='{href}'>{html.escape(Path(href).name)}</a> "
        f"({animation.size_mb:.1f} MB, self-contained, plays offline; add "
        "<code>?t=SECONDS</code> to jump to a time).</p></div>",
        f"<iframe id='animation' src='{href}' title='meshcat animation'></iframe>",
    ]


def _relative(path: Path, root: Path) -> str:
    return Path(os.path.relpath(Path(path).resolve(), root.resolve())).as_posix()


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


def _figures_by_scenario(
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
        + "".join(_figure(out, path, _caption(key, path)) for key, path in figures)
        + "</div>"
    )


def _paper_figures_html(out: Path, figures: list[tuple[str, Path]]) -> str:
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
            f"</summary>{_figure(out, attenuation, caption)}</details>"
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


def _figure(out: Path, path: Path, caption: str) -> str:
    src = html.escape(_relative(path, out))
    vectors = "".join(
        f" <a href='{html.escape(_relative(other, out))}'>{kind}</a>"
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


def _detail_html(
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
        diverged = _diverged_count(block)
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
