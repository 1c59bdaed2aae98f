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
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from .._version import __version__
from ..experiments.tables import diverged_note, diverged_text, scenario_variant
from ..outputs import write_text_atomic
from .figures import scenario_title
from .meshcat_recorder import Recording, record_html
from .report_sections import (
    detail_html,
    diverged_count,
    figures_by_scenario,
    paper_figures_html,
    relative,
)
from .report_tables import compact_table, hardware_tables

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
    by_scenario = figures_by_scenario(figures, summary)
    paper_figures = paper_figures_html(out, by_scenario.pop(None, []))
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
        detail_html(out, summary, by_scenario),
        "</body>\n</html>\n",
    ]
    return write_text_atomic(out / "index.html", "\n".join(p for p in parts if p))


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
        if diverged_count(block):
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
    href = html.escape(relative(animation.path, out))
    return [
        "<p id='animation-caption'><b>Below:</b> experiment A, the paper's "
        "network beside its red no-network twin; the markers show each "
        f"end-point's error magnified {animation.magnify:g} times. "
        f"<a href='{href}'>{html.escape(Path(href).name)}</a> "
        f"({animation.size_mb:.1f} MB, self-contained, plays offline; add "
        "<code>?t=SECONDS</code> to jump to a time).</p></div>",
        f"<iframe id='animation' src='{href}' title='meshcat animation'></iframe>",
    ]
