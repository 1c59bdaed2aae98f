"""``DIR/index.html``: a study's figures and percentile table on one page."""

from __future__ import annotations

import html
import math
from pathlib import Path

from ..outputs import write_text_atomic
from .labels import parameter_label
from .spec import Study
from .summary import DecouplerSummary

_STYLE = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}
table{border-collapse:collapse;font-size:0.9em}td,th{border:1px solid #ccc;
padding:3px 8px;text-align:right}th:first-child,td:first-child{text-align:left}
img{max-width:100%}code{background:#f4f4f4}.meta{color:#666}"""


def study_index_html(
    study: Study,
    summaries: list[DecouplerSummary],
    figures: dict[str, Path],
    out_dir: Path,
    n_rows: int,
    wall_time_s: float | None = None,
) -> str:
    """The page: what was varied, the percentiles, the figures.

    Args:
        study: the study.
        summaries: :func:`~.summary.percentile_table`'s rows.
        figures: the figures, by name (paths under ``out_dir``).
        out_dir: the study's directory (figure links are relative to it).
        n_rows: runs in the results.
        wall_time_s: how long the command took [s], if known.
    """
    e = html.escape
    varied = [
        f"<li>{e(parameter_label(p).axis)}: <code>{e(p)}</code> = "
        f"{e(str(list(v)))}</li>"
        for p, v in study.grid.items()
    ]
    varied += [
        f"<li>{e(parameter_label(d.path).axis)}: <code>{e(d.path)}</code> ~ "
        f"{e(d.kind)} {e(str(list(d.args)))}</li>"
        for d in study.draws
    ]
    fixed = [
        f"<li><code>{e(p)}</code> = {e(str(v))}</li>" for p, v in study.fixed.items()
    ]
    rows = "".join(
        f"<tr><td>{e(s.decoupler)}</td><td>{s.runs}</td><td>{s.diverged}</td>"
        + "".join(
            f"<td>{_fmt(v, scale)}</td>"
            for v, scale in (
                (s.rms_error_m.p5, 1e6),
                (s.rms_error_m.p50, 1e6),
                (s.rms_error_m.p95, 1e6),
                (s.reduction.p5, 1.0),
                (s.reduction.p50, 1.0),
                (s.reduction.p95, 1.0),
            )
        )
        + "</tr>"
        for s in summaries
    )
    images = "".join(
        f"<h2>{e(name)}</h2><img src='{e(str(Path(path).relative_to(out_dir)))}'>"
        for name, path in figures.items()
    )
    took = "" if wall_time_s is None else f"; {wall_time_s:.0f} s wall time"
    seed = "" if study.seed is None else f", draws seeded with {study.seed}"
    return f"""<!doctype html><html><head><meta charset="utf-8">
<title>study: {e(study.scenario.name)}</title><style>{_STYLE}</style></head><body>
<h1>Study of {e(study.scenario.name)}</h1>
<p>{e(study.description)}</p>
<p class="meta">{n_rows} of {study.n_runs} runs: {study.n_points} grid point(s) x
{study.samples} sample(s){seed} x {len(study.decouplers)} decoupler(s){took}.
Results: <code>results.parquet</code>.</p>
<h2>Varied</h2><ul>{"".join(varied) or "<li>nothing</li>"}</ul>
{f"<h2>Set for every run</h2><ul>{''.join(fixed)}</ul>" if fixed else ""}
<h2>Percentiles over every run</h2>
<table><tr><th>decoupler</th><th>runs</th><th>diverged</th>
<th>RMS |e| 5 % [um]</th><th>50 %</th><th>95 %</th>
<th>reduction 5 %</th><th>50 %</th><th>95 %</th></tr>{rows}</table>
<p class="meta">Reduction: RMS(none) / RMS(run) against the none run of the same
grid point and sample; diverged runs are counted, not included.</p>
{images}
</body></html>
"""


def write_index(out_dir: Path, page: str) -> Path:
    """Write ``out_dir/index.html`` atomically."""
    return write_text_atomic(Path(out_dir) / "index.html", page)


def _fmt(value: float, scale: float) -> str:
    return "-" if math.isnan(value) else f"{value * scale:.3g}"
