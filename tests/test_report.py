"""The reproduction's front page (:mod:`mmnn.visualization.report`).

What ``mmnn paper`` writes, here for three scenarios (experiment A ideal, B
realistic, A robust) with and without the network, 0.5 s runs, for speed:
``index.html`` whose every table cell, read back with an HTML parser,
shows the value of ``summary.json`` it names; whose order is the compact
table with the contents beside it and the animation, the hardware table,
the figures, the detail; whose contents list reaches every section and
every scenario, each scenario folded with its own figures; which shows
nothing that was not computed; and whose every image and link resolves
inside the output directory. A run that diverged reads, in each of its
tables, the text of ``summary.md``, with its reason.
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
        self.titles: dict[tuple, str] = {}  # the same key -> the cell's tooltip
        self.row_heads: dict[str, list[str]] = {}  # table -> its rows' labels
        self.order: list[str] = []  # ids of nav, sections, page tables, iframe
        self.ids: set[str] = set()  # every id on the page
        self.contents: list[str] = []  # the contents list's links
        self.details: dict[str, dict] = {}  # id -> attributes of a <details>
        self.folded: dict[str, list[str]] = {}  # details id -> images inside
        self._table = None
        self._cell = None
        self._row_head = None
        self._nav = False
        self._details = None

    def handle_starttag(self, tag, attrs):
        """Record links, ids, and open a number cell or a row head."""
        attrs = dict(attrs)
        if "id" in attrs:
            assert attrs["id"] not in self.ids, attrs["id"]
            self.ids.add(attrs["id"])
        if tag == "img":
            self.images.append(attrs["src"])
            if self._details is not None:
                self.folded[self._details].append(attrs["src"])
        elif tag == "a":
            self.links.append(attrs["href"])
            if self._nav:
                self.contents.append(attrs["href"])
        elif tag == "iframe":
            self.frames.append(attrs["src"])
            self.order.append("iframe")
        elif tag == "nav":
            self._nav = True
            self.order.append(attrs["id"])
        elif tag == "details":
            self._details = attrs["id"]
            self.details[attrs["id"]] = attrs
            self.folded[attrs["id"]] = []
        in_detail = attrs.get("id", "").startswith("detail-")
        if tag in ("table", "section") and "id" in attrs and not in_detail:
            self.order.append(attrs["id"])
        if tag == "table":
            self._table = "detail" if in_detail else attrs.get("id", "detail")
        elif tag == "td" and "data-quantity" in attrs:
            key = (
                self._table,
                attrs["data-scenario"],
                attrs["data-case"],
                attrs["data-quantity"],
            )
            assert key not in self.cells, key
            self._cell, self.cells[key] = key, ""
            self.titles[key] = attrs.get("title", "")
        elif tag == "th" and attrs.get("class") == "case":
            self._row_head = ""

    def handle_endtag(self, tag):
        """Close a cell or a row head."""
        if tag == "td":
            self._cell = None
        elif tag == "nav":
            self._nav = False
        elif tag == "details":
            self._details = None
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
        assert key != "diverged"  # no run diverged here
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
    """Compact table, contents beside it, animation, hardware, figures, detail."""
    assert page.order == [
        "glance",
        "compact",
        "contents",
        "iframe",
        "hardware-section",
        "hardware-A",
        "hardware-B",
        "figures",
        "detail",
    ]


def test_the_contents_reach_every_section_and_every_scenario_folded(paper_dir, page):
    """Contents anchors all exist; each scenario folded with its own figures.

    The figures are not one scroll: the paper's Figs. 4-7 and each
    scenario's own sit in a closed ``<details>``, every figure of a scenario
    (``<kind>_<scenario>.png``) in that scenario's.
    """
    summary = json.loads((paper_dir / "summary.json").read_text())
    anchors = [link for link in page.contents if link.startswith("#")]
    assert anchors == page.contents  # the contents stay on the page
    for anchor in anchors:
        assert anchor[1:] in page.ids, anchor
    for section in ("#glance", "#hardware-section", "#figures", "#detail"):
        assert section in anchors
    for scenario in summary["scenarios"]:
        assert f"#scenario-{scenario}" in anchors
        assert "open" not in page.details[f"scenario-{scenario}"]  # folded
        own = sorted(
            p.relative_to(paper_dir).as_posix()
            for p in paper_dir.glob(f"figures/*_{scenario}.png")
        )
        assert own and sorted(page.folded[f"scenario-{scenario}"]) == own
    assert "open" not in page.details["paper-figures"]
    assert len(page.folded["paper-figures"]) == 2  # Figs. 4-5: A ideal only here
    # every image is in some fold
    assert sorted(i for shown in page.folded.values() for i in shown) == sorted(
        page.images
    )


def test_nothing_that_was_not_computed_is_shown(paper_dir, page):
    """No column for a scenario not run, no placeholder text, no empty hint."""
    text = (paper_dir / "index.html").read_text()
    assert "not computed" not in text.lower()
    assert "sweep-frequency" not in text  # no attenuation.png: no section
    columns = {k[1] for k in page.cells if k[0] == "compact"}
    assert columns == {"paper_a", "paper_b_realistic"}  # no B ideal, no stress


def test_every_figure_is_shown_and_every_link_resolves(paper_dir, page):
    """Every PNG shown (its SVG and PDF beside it, linked), links that exist."""
    figures = sorted(
        p.relative_to(paper_dir).as_posix() for p in paper_dir.glob("figures/*.png")
    )
    assert {"figures/fig4", "figures/fig5"} <= {f[:12] for f in figures}  # A only
    assert sorted(page.images) == figures
    assert {f[:-4] + ".svg" for f in figures} <= set(page.links)
    assert {f[:-4] + ".pdf" for f in figures} <= set(page.links)
    for figure in figures:
        assert (paper_dir / figure).with_suffix(".pdf").read_bytes()[:5] == b"%PDF-"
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


@pytest.fixture(scope="module")
def diverged_dir(tmp_path_factory) -> Path:
    """Experiment A with a 0.2 mm error bound, 2 s: none diverges, oracle not."""
    from mmnn.resources import scenario_dir

    folder = tmp_path_factory.mktemp("diverged")
    path = folder / "paper_a.toml"
    text = (scenario_dir() / "paper_a.toml").read_text()
    path.write_text(
        text.replace("duration = 20.0 ", "duration = 2.0 ")
        .replace("metrics_window = [10.0, 20.0]", "metrics_window = [1.0, 2.0]")
        .replace('name = "paper_a"', 'name = "paper_a"\nerror_bound = 2e-4')
    )
    results = run_paper(scenarios=[path], cases=("none", "oracle"), workers=1)
    assert set(results.diverged["paper_a"]) == {"none"}
    out = folder / "out"
    write_paper(results, out)
    write_paper_report(results, out, paper_figures(results, out), animation=False)
    return out


def test_a_diverged_run_reads_diverged_at_in_every_table(diverged_dir):
    """Its cells say what summary.md says, its reason as tooltip and footnote.

    The compact table and the scenario's own table each show the run as
    one cell reading ``diverged at <t> s`` (the same text as summary.md),
    whose tooltip and footnote give the reason; the first screen names it.
    """
    from mmnn.experiments.tables import diverged_text

    summary = json.loads((diverged_dir / "summary.json").read_text())
    record = summary["scenarios"]["paper_a"]["diverged"]["none"]
    text = diverged_text(record)
    assert re.fullmatch(r"diverged at [0-9.]+ s", text)
    assert text in (diverged_dir / "summary.md").read_text()
    assert record["reason"] in (diverged_dir / "summary.md").read_text()
    source = (diverged_dir / "index.html").read_text()
    page = Page()
    page.feed(source)
    for table in ("compact", "detail"):
        key = (table, "paper_a", "none", "diverged")
        assert page.cells[key].startswith(text), page.cells[key]
        assert record["reason"] in page.titles[key]
        assert not any(k[:3] == key[:3] and k != key for k in page.cells)
    # the footnotes: one per table that shows it, with the reason
    assert source.count(html_escape(record["reason"])) >= 4  # 2 titles, 2 notes
    # named on the first screen, beside the compact table, before the animation
    assert "id='diverged'" in source
    assert source.index("id='compact'") < source.index("id='diverged'")
    assert source.index("id='diverged'") < source.index("id='detail'")
    # the oracle, which ran to the end, keeps its numbers
    assert ("compact", "paper_a", "oracle", "rms_error_m") in page.cells
    contents = source.split("<nav id='contents'>")[1].split("</nav>")[0]
    assert "(diverged)" in contents


def html_escape(text: str) -> str:
    """As the page escapes it."""
    import html

    return html.escape(text)
