"""The reproduction's front page (:mod:`mmnn.visualization.report`).

What ``mmnn paper`` writes (here for experiment A with and without the
network, 0.5 s runs, for speed): ``index.html`` whose table matches
``summary.json``, whose every image and link resolves inside the output
directory, and which links the animation of experiment A.
"""

from __future__ import annotations

import json
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from mmnn.experiments import run_paper, write_paper
from mmnn.visualization import paper_figures
from mmnn.visualization.report import write_index, write_paper_report


class Links(HTMLParser):
    """Collects ``<img src>``, ``<a href>`` and ``<iframe src>``."""

    def __init__(self):
        super().__init__()
        self.images, self.links, self.frames = [], [], []

    def handle_starttag(self, tag, attrs):
        """Record the link of an img, a or iframe tag."""
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs["src"])
        elif tag == "a":
            self.links.append(attrs["href"])
        elif tag == "iframe":
            self.frames.append(attrs["src"])


@pytest.fixture(scope="module")
def paper_dir(tmp_path_factory) -> Path:
    """What ``mmnn paper`` writes, for experiment A with none and rbf, 0.5 s."""
    out = tmp_path_factory.mktemp("paper")
    results = run_paper(duration=0.5, scenarios=("paper_a",), cases=("none", "rbf"))
    write_paper(results, out)
    figures = paper_figures(results, out)
    report = write_paper_report(results, out, figures)
    assert report.index == out / "index.html"
    assert report.animation.path == out / "animation_paper_a.html"
    assert report.animation.twin
    return out


def test_paper_writes_a_page_with_table_figures_and_animation(paper_dir):
    """Every figure is shown, every link resolves, the numbers are the summary's."""
    page = (paper_dir / "index.html").read_text()
    links = Links()
    links.feed(page)
    figures = sorted(
        p.relative_to(paper_dir).as_posix() for p in paper_dir.glob("figures/*.png")
    )
    assert {"figures/fig4", "figures/fig5"} <= {f[:12] for f in figures}  # A only
    assert sorted(links.images) == figures
    for target in links.images + links.links + links.frames:
        assert not re.match(r"[a-z]+://", target), target  # relative links only
        assert (paper_dir / target).is_file(), target
    assert links.frames == ["animation_paper_a.html"]
    assert "animation_paper_a.html" in links.links
    animation = paper_dir / "animation_paper_a.html"
    assert 0 < animation.stat().st_size < 5e6

    summary = json.loads((paper_dir / "summary.json").read_text())
    for name, block in summary["scenarios"].items():
        assert f"<h3>{name}</h3>" in page
        for row in block["cases"].values():
            assert f"{row['rms_error_m'] * 1e6:.3g}" in page  # [um]


def test_index_shows_the_frequency_sweep_when_present(tmp_path):
    """``frequency/attenuation.png`` is picked up; otherwise a hint is given."""
    summary = {"mmnn_version": "x", "scenarios": {}}
    page = write_index(tmp_path, summary, {}).read_text()
    assert "mmnn sweep-frequency paper_a" in page
    (tmp_path / "frequency").mkdir()
    (tmp_path / "frequency" / "attenuation.png").write_bytes(b"\x89PNG")
    page = write_index(tmp_path, summary, {}).read_text()
    assert "<img src='frequency/attenuation.png'" in page
