"""The reproduction on one page: ``DIR/index.html`` of ``mmnn paper``.

A static page (no script of its own) with the summary table, every figure
(relative links, so the directory can be moved or served as is) and the
meshcat animation of experiment A with and without the network.
"""

from __future__ import annotations

import html
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from .._version import __version__
from ..experiments.tables import CASE_LABELS
from .meshcat_recorder import Recording, record_html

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
        results: :class:`mmnn.experiments.paper.PaperResults`.
        out_dir: the paper's output directory.
        scenario: which experiment.
        case: which decoupler; ``"none"`` is shown as its twin.
        fps: frame rate [1/s].

    Returns:
        The recording, or None when that scenario or case was not run.
    """
    from ..experiments import build_model

    runs = results.runs.get(scenario, {})
    if case not in runs:
        return None
    twin = runs["none"].log if "none" in runs and case != "none" else None
    model = build_model(results.scenarios[scenario])
    path = Path(out_dir) / f"animation_{scenario}.html"
    return record_html(model, runs[case].log, path, twin, fps=fps)


def write_paper_report(
    results,
    out_dir: str | Path,
    figures: Mapping[str, Path],
    summary: dict | None = None,
    animation: bool = True,
) -> PaperReport:
    """Record the animation of experiment A and write ``out_dir/index.html``.

    Args:
        results: :class:`mmnn.experiments.paper.PaperResults`.
        out_dir: the paper's output directory.
        figures: the figures of :func:`mmnn.visualization.paper_figures`.
        summary: :func:`mmnn.experiments.paper_summary` of ``results``
            (computed when not given).
        animation: record ``animation_paper_a.html``.
    """
    from ..experiments import paper_summary

    summary = summary if summary is not None else paper_summary(results)
    recording = record_paper_animation(results, out_dir) if animation else None
    index = write_index(out_dir, summary, figures, recording)
    return PaperReport(index, recording)


def write_index(
    out_dir: str | Path,
    summary: dict,
    figures: Mapping[str, Path],
    animation: Recording | None = None,
) -> Path:
    """Write ``out_dir/index.html`` from a paper summary and its figures.

    Also shows ``out_dir/frequency/attenuation.png`` when present (written by
    ``mmnn sweep-frequency paper_a --out DIR/frequency``).

    Returns:
        The page's path.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    version = summary.get("mmnn_version", __version__)
    parts = [
        _HEAD.format(title=html.escape(f"mmnn: {PAPER_TITLE}")),
        f"<h1>Reproduction of <i>{html.escape(PAPER_TITLE)}</i></h1>",
        f"<p class='meta'>mmnn {html.escape(str(version))}"
        " &middot; true end-point error over each experiment's metrics window"
        " &middot; <a href='summary.md'>summary.md</a>"
        " &middot; <a href='summary.json'>summary.json</a></p>",
        _summary_html(summary),
        _animation_html(out, animation),
        _figures_html(out, figures, summary),
        "</body>\n</html>\n",
    ]
    path = out / "index.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path


_HEAD = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ font: 15px/1.5 system-ui, sans-serif; max-width: 1100px; margin: 2em auto;
  padding: 0 1em; color: #222; }}
h1 {{ font-size: 1.5em; }} h2 {{ margin-top: 2em; border-bottom: 1px solid #ddd; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1em; }}
th, td {{ padding: 3px 10px; border-bottom: 1px solid #e4e4e4; }}
td.num {{ text-align: right; font-variant-numeric: tabular-nums; }}
figure {{ margin: 1em 0 2em; }}
figure img {{ max-width: 100%; border: 1px solid #eee; }}
figcaption {{ color: #555; font-size: 0.92em; }}
iframe {{ width: 100%; height: 520px; border: 1px solid #ccc; }}
.meta {{ color: #666; }}
</style>
</head>
<body>"""


def _summary_html(summary: dict) -> str:
    out = ["<h2>Summary</h2>"]
    for name, block in summary.get("scenarios", {}).items():
        window = block.get("window_s", ["?", "?"])
        description = html.escape(block.get("description", ""))
        out.append(
            f"<h3>{html.escape(name)}</h3><p>{description}"
            f"<br><span class='meta'>seed {block.get('seed')}, "
            f"{block.get('duration_s')} s, metrics over {window[0]}&ndash;{window[1]} s"
            "</span></p>"
        )
        out.append(
            "<table><tr><th>decoupler</th><th>RMS error [µm]</th>"
            "<th>max error [µm]</th><th>RMS(none)/RMS</th>"
            "<th>macro amplitude [rad]</th><th>Lyapunov bounds (38, 40, 41)</th></tr>"
        )
        for case, row in block.get("cases", {}).items():
            label = CASE_LABELS.get(case, case)
            lyapunov = ", ".join(
                f"{c['axis']}: "
                + "/".join(_yes(c[k]) for k in ("eq38", "eq40", "eq41"))
                for c in row.get("lyapunov_inside", [])
            )
            out.append(
                f"<tr><td>{html.escape(label)}</td>"
                f"<td class='num'>{_number(row['rms_error_m'], 1e6, '.3g')}</td>"
                f"<td class='num'>{_number(row['max_error_m'], 1e6, '.3g')}</td>"
                f"<td class='num'>{_number(row['reduction_factor'], 1.0, '.1f')}</td>"
                f"<td class='num'>{_number(row['macro_amplitude_rad'], 1, '.4g')}</td>"
                f"<td>{html.escape(lyapunov) or '&ndash;'}</td></tr>"
            )
        out.append("</table>")
    return "\n".join(out)


def _yes(value) -> str:
    return "yes" if value else "no"


def _number(value, scale: float, spec: str) -> str:
    try:
        return format(float(value) * scale, spec)
    except (TypeError, ValueError):
        return html.escape(str(value))


def _animation_html(out: Path, animation: Recording | None) -> str:
    if animation is None:
        return ""
    href = html.escape(_relative(animation.path, out))
    return (
        "<h2>Animation</h2>"
        f"<p><a href='{href}'>{html.escape(Path(href).name)}</a> "
        f"({animation.size_mb:.1f} MB, self-contained: opens offline in any browser). "
        "The robot with the network, beside its red no-network twin; the "
        f"coloured markers show each end-point's error magnified "
        f"{animation.magnify:g} times. Add <code>?t=SECONDS</code> to the address "
        "to jump to a time.</p>"
        f"<iframe src='{href}' title='meshcat animation' loading='lazy'></iframe>"
    )


def _relative(path: Path, root: Path) -> str:
    return Path(os.path.relpath(Path(path).resolve(), root.resolve())).as_posix()


def _caption(key: str, path: Path, scenarios: Mapping) -> str:
    match = re.fullmatch(r"fig(\d+)", key)
    if match:
        # fig<N>_<axis>_<kind>.png, see figures.paper_figures
        parts = Path(path).stem.split("_")
        axis = parts[1] if len(parts) > 1 else "?"
        kind = parts[2] if len(parts) > 2 else ""
        return (
            f"Fig. {match.group(1)} analogue: end-point {axis} vs time under the "
            f"{kind} disturbance, with and without the network."
        )
    kind, _, scenario = key.partition("_")
    what = {
        "error": "True end-point error norm, log scale, for every case.",
        "network": "Weight norms, and the network output against the true "
        "coupling (the oracle's residual).",
        "macro": "The macro joint angle.",
        "torques": "The mini's joint torques (with the network).",
    }.get(kind, key)
    return f"{scenario}: {what}" if scenario in scenarios else what


def _figures_html(out: Path, figures: Mapping[str, Path], summary: dict) -> str:
    scenarios = summary.get("scenarios", {})
    ordered = sorted(figures.items(), key=lambda kv: _order(kv[0]))
    parts = ["<h2>Figures</h2>"]
    heading = None
    for key, path in ordered:
        group = _group(key)
        if group != heading:
            heading = group
            parts.append(f"<h3>{html.escape(group)}</h3>")
        parts.append(_figure(out, path, _caption(key, path, scenarios)))
    parts.append("<h2>Disturbance rejection vs frequency</h2>")
    attenuation = out / "frequency" / "attenuation.png"
    if attenuation.is_file():
        parts.append(
            _figure(
                out,
                attenuation,
                "Attenuation RMS(none)/RMS(case) of the sinusoidal disturbance "
                "against its frequency.",
            )
        )
    else:
        parts.append(
            "<p class='meta'>Not computed yet: <code>mmnn sweep-frequency paper_a "
            f"--out {html.escape(out.as_posix())}/frequency</code> adds it here.</p>"
        )
    return "\n".join(parts)


def _group(key: str) -> str:
    if re.fullmatch(r"fig\d+", key):
        return "The paper's Figs. 4-7"
    return key.partition("_")[2] or "other"


def _order(key: str) -> tuple:
    match = re.fullmatch(r"fig(\d+)", key)
    if match:
        return (0, int(match.group(1)), "")
    kind, _, scenario = key.partition("_")
    rank = {"error": 0, "network": 1, "macro": 2, "torques": 3}.get(kind, 9)
    return (1, scenario, rank)


def _figure(out: Path, path: Path, caption: str) -> str:
    src = html.escape(_relative(path, out))
    return (
        f"<figure><img src='{src}' alt='{html.escape(caption)}' loading='lazy'>"
        f"<figcaption>{html.escape(caption)}</figcaption></figure>"
    )
