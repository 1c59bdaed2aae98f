"""The reproduction's front page (:mod:`mmnn.visualization.report`).

What ``mmnn paper`` writes, here for three scenarios (experiment A ideal, B
realistic, A robust) with and without the network, 0.5 s runs, for speed:
``index.html`` whose every table cell, read back with an HTML parser,
shows the value of ``summary.json`` it names; whose order is the compact
table and the animation, the hardware table, the figures, the detail;
which shows nothing that was not computed; and whose every image and link
resolves inside the output directory.
"""

from __future__ import annotations

import json
import math
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from mmnn.experiments import run_paper, write_paper
from mmnn.experiments.tables import CASE_LABELS
from mmnn.visualization import paper_figures
from mmnn.visualization.report import write_index, write_paper_report
from mmnn.visualization.report_tables import QUANTITIES

SCENARIOS = ("paper_a", "paper_b_realistic", "paper_a_robust")


class Page(HTMLParser):
    """Links, and every number cell with the table it is in."""

    def __init__(self):
        super().__init__()
        self.images, self.links, self.frames = [], [], []
        self.cells: dict[tuple, str] = {}  # (table, scenario, case, key) -> text
        self.row_heads: dict[str, list[str]] = {}  # table -> its rows' labels
        self.order: list[str] = []  # ids of tables, sections and the iframe
        self._table = None
        self._cell = None
        self._row_head = None

    def handle_starttag(self, tag, attrs):
        """Record links, ids, and open a number cell or a row head."""
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs["src"])
        elif tag == "a":
            self.links.append(attrs["href"])
        elif tag == "iframe":
            self.frames.append(attrs["src"])
            self.order.append("iframe")
        if tag in ("table", "section") and "id" in attrs:
            self.order.append(attrs["id"])
        if tag == "table":
            self._table = attrs.get("id", "detail")
        elif tag == "td" and "data-quantity" in attrs:
            key = (
                self._table,
                attrs["data-scenario"],
                attrs["data-case"],
                attrs["data-quantity"],
            )
            assert key not in self.cells, key
            self._cell, self.cells[key] = key, ""
        elif tag == "th" and attrs.get("class") == "case":
            self._row_head = ""

    def handle_endtag(self, tag):
        """Close a cell or a row head."""
        if tag == "td":
            self._cell = None
        elif tag == "th" and self._row_head is not None:
            self.row_heads.setdefault(self._table, []).append(self._row_head)
            self._row_head = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data):
        """Text of the open cell or row head."""
        if self._cell is not None:
            self.cells[self._cell] += data
        if self._row_head is not None:
            self._row_head += data


MULTIPLES = {"k": 1e3, "M": 1e6}


def shown_value(text: str) -> tuple[float, float]:
    """A cell's number and the rounding its digits allow (half a last digit)."""
    text = text.strip().replace(",", "").rstrip("×")
    if text == "∞":
        return math.inf, 0.0
    unit = MULTIPLES.get(text[-1:], 1.0)
    text = text.rstrip("kM")
    decimals = len(text.partition(".")[2])
    return float(text) * unit, 0.5 * 10.0**-decimals * unit


@pytest.fixture(scope="module")
def paper_dir(tmp_path_factory) -> Path:
    """What ``mmnn paper`` writes, for three scenarios with none and rbf, 0.5 s."""
    out = tmp_path_factory.mktemp("paper")
    results = run_paper(duration=0.5, scenarios=SCENARIOS, cases=("none", "rbf"))
    write_paper(results, out)
    figures = paper_figures(results, out)
    report = write_paper_report(results, out, figures)
    assert report.index == out / "index.html"
    assert report.animation.path == out / "animation_paper_a.html"
    assert report.animation.twin
    return out


@pytest.fixture(scope="module")
def page(paper_dir) -> Page:
    parsed = Page()
    parsed.feed((paper_dir / "index.html").read_text())
    return parsed


def test_every_table_cell_is_the_summary_value_it_names(paper_dir, page):
    """Each cell, parsed back, equals summary.json's value to its shown digits."""
    summary = json.loads((paper_dir / "summary.json").read_text())
    assert len(page.cells) > 20
    for (_, scenario, case, key), text in page.cells.items():
        value = float(summary["scenarios"][scenario]["cases"][case][key])
        scale, _ = QUANTITIES[key]
        shown, rounding = shown_value(text)
        assert abs(shown - value * scale) <= rounding * (1 + 1e-9), (
            scenario,
            case,
            key,
            text,
            value,
        )
    # the compact table: RMS and reduction of every case of A ideal and
    # B realistic; the robust variant is in the hardware table, with effort
    for scenario in ("paper_a", "paper_b_realistic"):
        for case in ("none", "rbf"):
            for key in ("rms_error_m", "reduction_factor"):
                assert ("compact", scenario, case, key) in page.cells
    robust = ("hardware-A", "paper_a_robust", "rbf", "correction_rms_m_s2")
    assert robust in page.cells
    assert ("hardware-B", "paper_b_realistic", "rbf", "reduction_factor") in page.cells
    assert not any(k[0] == "compact" and k[1] == "paper_a_robust" for k in page.cells)
    assert page.row_heads["compact"] == [CASE_LABELS["none"], CASE_LABELS["rbf"]]
    # every scenario in detail, with its max error
    for scenario in SCENARIOS:
        assert ("detail", scenario, "rbf", "max_error_m") in page.cells


def test_the_page_reads_glance_then_hardware_figures_detail(page):
    """Compact table and animation first, then hardware, figures, detail."""
    assert page.order == [
        "glance",
        "compact",
        "iframe",
        "hardware-section",
        "hardware-A",
        "hardware-B",
        "figures",
        "detail",
    ]


def test_nothing_that_was_not_computed_is_shown(paper_dir, page):
    """No column for a scenario not run, no placeholder text, no empty hint."""
    text = (paper_dir / "index.html").read_text()
    assert "not computed" not in text.lower()
    assert "sweep-frequency" not in text  # no attenuation.png: no section
    columns = {k[1] for k in page.cells if k[0] == "compact"}
    assert columns == {"paper_a", "paper_b_realistic"}  # no B ideal, no stress


def test_every_figure_is_shown_and_every_link_resolves(paper_dir, page):
    """Every PNG shown (with its SVG linked), relative links that exist."""
    figures = sorted(
        p.relative_to(paper_dir).as_posix() for p in paper_dir.glob("figures/*.png")
    )
    assert {"figures/fig4", "figures/fig5"} <= {f[:12] for f in figures}  # A only
    assert sorted(page.images) == figures
    assert {f[:-4] + ".svg" for f in figures} <= set(page.links)
    for target in page.images + page.links + page.frames:
        target = target.partition("#")[0]
        if not target:
            continue  # a link within the page
        assert not re.match(r"[a-z]+://", target), target  # relative links only
        assert (paper_dir / target).is_file(), target
    assert page.frames == ["animation_paper_a.html"]
    assert "animation_paper_a.html" in page.links
    animation = paper_dir / "animation_paper_a.html"
    assert 0 < animation.stat().st_size < 5e6


def test_index_shows_the_frequency_sweep_only_when_present(tmp_path):
    """``frequency/attenuation.png`` is picked up; otherwise nothing is said."""
    summary = {"mmnn_version": "x", "scenarios": {}}
    page = write_index(tmp_path, summary, {}).read_text()
    assert "attenuation" not in page and "<table" not in page
    (tmp_path / "frequency").mkdir()
    (tmp_path / "frequency" / "attenuation.png").write_bytes(b"\x89PNG")
    page = write_index(tmp_path, summary, {}).read_text()
    assert "<img src='frequency/attenuation.png'" in page


def _files(root: Path) -> dict[str, bytes]:
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.mark.parametrize("workers", [1, 2])
def test_runs_and_figures_written_as_they_finish_are_the_files_written_after(
    tmp_path, workers
):
    """run_paper(out_dir, after=scenario_drawings): what mmnn paper writes.

    Each run's files are written by the process that ran it and each figure
    is drawn as soon as its scenario's runs are done (on 2 workers, while
    the other scenario runs): the same PNGs, run logs and figure keys as
    write_paper and paper_figures give after the runs, one after another.
    """
    import numpy as np

    from mmnn.visualization.figures import scenario_drawings

    kwargs = {
        "duration": 0.3,
        "scenarios": ("paper_a", "paper_b"),
        "cases": ("none", "rbf"),
    }
    after = run_paper(workers=1, **kwargs)
    write_paper(after, tmp_path / "after")
    drawn = paper_figures(after, tmp_path / "after")

    live = tmp_path / "live"
    results = run_paper(
        workers=workers, out_dir=live, after=scenario_drawings(live), **kwargs
    )
    figures = {
        key: path
        for parts in results.after.values()
        for part in parts
        for key, path in part.items()
    }
    assert list(figures) == list(drawn)  # the same keys, in the same order
    assert len(drawn) == 12  # Figs. 4-7, and four figures per scenario
    write_paper(results, live, runs=False)
    old, new = _files(tmp_path / "after"), _files(live)
    assert sorted(new) == sorted(old)
    for name, content in old.items():
        if name.endswith(".png"):
            assert new[name] == content, name
        elif name.endswith(".npz"):
            with np.load(tmp_path / "after" / name) as a, np.load(live / name) as b:
                assert sorted(a.files) == sorted(b.files), name
                for key in a.files:
                    if a[key].dtype.kind == "U":  # the log's header, timed
                        one, two = (json.loads(str(x[key])) for x in (a, b))
                        one["meta"].pop("wall_time_s"), two["meta"].pop("wall_time_s")
                        assert one == two, name
                    else:
                        np.testing.assert_array_equal(a[key], b[key], err_msg=name)
        elif name.endswith("metrics.json"):
            one, two = json.loads(content), json.loads(new[name])
            for record in (one, two):
                record.pop("wall_time_s")  # the one field that is timed
            assert one == two, name
