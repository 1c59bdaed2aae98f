"""Figures ready for a paper (:mod:`mmnn.visualization.plots`, ``figures``).

On a 0.3 s run of experiment A and its no-decoupler twin: every PNG has its
SVG and PDF, at 200 dpi or more; the league's error figure keeps at most 4
curves on an axes; log frequency axes read plain numbers; the end-point
figures show the deviation from the
reference in micrometres (not the ~1.4 m coordinate); legends use the
tables' names; titles follow the scenario names; a figure interrupted while
being written leaves the previous file whole.
"""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET

import numpy as np
import pyarrow.parquet as pq
import pytest
from matplotlib.figure import Figure
from PIL import Image

from mmnn.decouplers import LEAGUE
from mmnn.experiments import load_scenario, run_scenario
from mmnn.experiments.sweep import patched
from mmnn.experiments.tables import CASE_LABELS
from mmnn.visualization import plot_attenuation, plot_run
from mmnn.visualization.figures import scenario_title
from mmnn.visualization.files import FIGURE_DPI, save_figure
from mmnn.visualization.plots import (
    CURVES_PER_AXES,
    deviation_figure,
    envelope,
    panels_of,
    plot_error_norm,
)

# A PNG stores its resolution as whole pixels per metre: 200 dpi is written
# as 7874 px/m and read back as 199.9996 dpi.
DPI_QUANTUM = 0.0254 / 2  # [dpi]: half a pixel per metre


@pytest.fixture(scope="module")
def run():
    """Experiment A with the paper's RBF and its twin, 0.3 s."""
    scenario = patched(
        load_scenario("paper_a"),
        {"duration": 0.3, "metrics_window": [0.0, 0.3], "decoupler.type": "rbf"},
    )
    return run_scenario(scenario)


@pytest.fixture(scope="module")
def figures(run, tmp_path_factory):
    """``plot_run``'s figures of that run."""
    out = tmp_path_factory.mktemp("figures")
    paths = plot_run(
        run.log,
        out,
        baseline=run.baseline.log,
        coupling=run.coupling,
        case="rbf",
        window=run.scenario.metrics_window,
    )
    return out, paths


def svg_texts(path) -> list[str]:
    """Every text element of an SVG (its text is kept as text)."""
    root = ET.parse(path).getroot()
    return ["".join(e.itertext()) for e in root.iter() if e.tag.endswith("}text")]


def test_every_png_has_its_svg_and_pdf_at_200_dpi(figures):
    """Each figure exists as PNG (>= 200 dpi, by its pHYs chunk), SVG and PDF."""
    out, paths = figures
    assert len(paths) >= 5
    assert sorted(out.glob("*.png")) == sorted(paths)
    for path in paths:
        svg, pdf = path.with_suffix(".svg"), path.with_suffix(".pdf")
        assert svg.is_file() and ET.parse(svg).getroot().tag.endswith("svg"), svg
        assert pdf.read_bytes()[:5] == b"%PDF-", pdf
        with Image.open(path) as image:
            dpi_x, dpi_y = image.info["dpi"]
        assert min(dpi_x, dpi_y) >= FIGURE_DPI - DPI_QUANTUM, (path, image.info)
        for written in (path, svg, pdf):  # readable by all, like any written file
            assert written.stat().st_mode & 0o777 == 0o644, written
    assert not list(out.glob(".*"))  # no temporary file left behind


def test_end_point_figure_shows_the_deviation_in_micrometres(run):
    """The plotted y data are (x - x_r) [um]; the axis says so."""
    logs = {"none": run.baseline.log, "rbf": run.log}
    fig = deviation_figure(logs, 0, "title")
    ax = fig.axes[0]
    assert "µm" in ax.get_ylabel() and "x_r" in ax.get_ylabel()
    lines = {line.get_label(): line for line in ax.get_lines()}
    none = lines[CASE_LABELS["none"]].get_ydata()
    log = run.baseline.log
    expected = (log.x[:, 0] - log.x_ref[:, 0]) * 1e6
    np.testing.assert_allclose(none, expected, rtol=0, atol=1e-9)
    # deviations, not the 1.4 m coordinate: the mean lies within the error's
    # own scale (the largest error, here some 10-100 um)
    scale = np.abs(expected).max()
    assert 0 < scale < 1e4 and abs(np.mean(none)) <= scale


def test_legends_use_the_tables_names(figures):
    """The error figure's legend reads the tables' labels, not internal ids."""
    out, _ = figures
    texts = svg_texts(out / "error_norm.svg")
    assert CASE_LABELS["rbf"] in texts and CASE_LABELS["none"] in texts
    assert "rbf" not in texts
    assert "|x - x_r| [µm]" in texts
    assert any("µm" in t for t in svg_texts(out / "x_vs_time.svg"))


def test_titles_follow_the_scenario_names():
    """Every variant gets its experiment, disturbance and table label."""
    assert scenario_title("paper_a") == ("sinusoidal", "A (sinusoidal), ideal sensors")
    kind, title = scenario_title("paper_b_robust")
    assert kind == "random" and title.startswith("B (random), robust")
    kind, title = scenario_title("paper_a_realistic_imu")
    assert title == "A (sinusoidal), realistic + base IMU"
    assert scenario_title("ur5_spatial_sinusoid") == (
        "ur5_spatial_sinusoid",
        "ur5_spatial_sinusoid",
    )


def test_an_interrupted_save_leaves_the_previous_figure(tmp_path, monkeypatch):
    """A save failing mid-file leaves the old PNG and SVG, and no temporary."""
    fig = Figure()
    fig.add_subplot().plot([0, 1], [0, 1])
    path = save_figure(fig, tmp_path / "f.png")
    before = path.read_bytes(), path.with_suffix(".svg").read_bytes()

    def broken(self, target, **kwargs):
        with open(target, "wb") as f:
            f.write(b"partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(KeyboardInterrupt):
        save_figure(fig, path)
    assert (path.read_bytes(), path.with_suffix(".svg").read_bytes()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "f.parquet",
        "f.pdf",
        "f.png",
        "f.svg",
    ]


def test_each_figure_keeps_the_data_it_draws(run, figures):
    """``<stem>.parquet`` holds each labelled curve's points as drawn."""
    import json

    import pyarrow.parquet as pq

    out, paths = figures
    for path in paths:
        assert path.with_suffix(".parquet").is_file(), path
    table = pq.read_table(out / "error_norm.parquet")
    axes = json.loads(table.schema.metadata[b"axes"])
    assert axes[0]["y"] == "|x - x_r| [µm]"
    rows = table.to_pydict()
    curves = np.array(rows["curve"])
    assert set(curves) == {CASE_LABELS["none"], CASE_LABELS["rbf"]}
    for case, log in (("none", run.baseline.log), ("rbf", run.log)):
        mine = curves == CASE_LABELS[case]
        t, y = envelope(log.t, np.maximum(log.error_norm, 1e-12) * 1e6)
        np.testing.assert_array_equal(np.array(rows["x"])[mine], t)
        np.testing.assert_array_equal(np.array(rows["y"])[mine], y)


def test_attenuation_figure_names_the_cases_and_has_its_svg(tmp_path):
    """The frequency sweep's figure: PNG + SVG, legend from the tables."""
    path = plot_attenuation(
        [0.5, 1.0, 2.0],
        {"rbf": [30.0, 20.0, 8.0], "prediction_error": [200.0, 150.0, 60.0]},
        tmp_path / "attenuation.png",
        "attenuation",
    )
    texts = svg_texts(path.with_suffix(".svg"))
    assert CASE_LABELS["rbf"] in texts and CASE_LABELS["prediction_error"] in texts


def test_log_frequency_axis_reads_plain_numbers(tmp_path):
    """A 0.5-2 Hz log axis is ticked 0.5, 1, 2; no ``5×10⁻¹`` anywhere."""
    path = plot_attenuation(
        [0.5, 1.0, 2.0],
        {"rbf": [3.0, 2.0, 1.5]},
        tmp_path / "attenuation.png",
        "attenuation",
    )
    texts = [t.strip() for t in svg_texts(path.with_suffix(".svg"))]
    assert {"0.5", "1", "2"} <= set(texts), texts
    assert not any("×" in t or "10^" in t or "−1" in t for t in texts), texts


def test_the_league_error_figure_keeps_four_curves_an_axes(run, tmp_path):
    """Nine cases: small multiples of <= 4 curves, none in each, each case once.

    The panels share their log y axis (so the cases compare across them)
    and their time axis.
    """
    assert len(LEAGUE) == 9 and CURVES_PER_AXES == 4
    logs = {case: run.log for case in LEAGUE}  # the same series under 9 names
    path = plot_error_norm(logs, tmp_path / "league.png", "league")
    table = pq.read_table(path.with_suffix(".parquet")).to_pydict()
    panels: dict[int, set[str]] = {}
    for panel, curve in zip(table["panel"], table["curve"], strict=True):
        panels.setdefault(panel, set()).add(curve)
    assert len(panels) == 3
    for curves in panels.values():
        assert len(curves) <= CURVES_PER_AXES
        assert CASE_LABELS["none"] in curves
    others = [c for curves in panels.values() for c in curves if c != "none"]
    assert sorted(others) == sorted(CASE_LABELS[c] for c in LEAGUE if c != "none")
    # two cases or four: one axes, as before
    assert panels_of(["none", "rbf"]) == [["none", "rbf"]]
    assert len(panels_of(list(LEAGUE)[:4])) == 1
    assert panels_of(["a", "b", "c", "d", "e"], 2) == [["a", "b"], ["c", "d"], ["e"]]
    with pytest.raises(ValueError, match="no room"):
        panels_of(["none", "a", "b"], 1)


def test_a_long_series_is_drawn_by_each_time_bins_extremes():
    """envelope(): time order, every bin's min and max kept, short series as is."""
    rng = np.random.default_rng(7)
    t = np.arange(20_000) * 1e-3  # [s]
    y = np.sin(2 * np.pi * t) + 0.1 * rng.standard_normal(t.size)
    drawn_t, drawn_y = envelope(t, y, bins=500)
    assert drawn_y.size <= 1000 and np.all(np.diff(drawn_t) > 0)
    edges = np.linspace(0, t.size, 501).astype(int)
    for start, stop in itertools.pairwise(edges):
        inside = (drawn_t >= t[start]) & (drawn_t <= t[stop - 1])
        assert drawn_y[inside].min() == y[start:stop].min()
        assert drawn_y[inside].max() == y[start:stop].max()
    _, short_y = envelope(t[:1000], y[:1000], bins=500)
    np.testing.assert_array_equal(short_y, y[:1000])
