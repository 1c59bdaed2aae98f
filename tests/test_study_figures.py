"""A study's figures and the names of what it varies.

:mod:`mmnn.studies.labels` names every setting of its table in words with
its unit (and every pattern of the table is a scenario setting); a path
it does not hold still reads as words. The figures of
:mod:`mmnn.visualization.study_figures` label their axes with those
names, their values in the shown unit, plain-number ticks on a log
frequency axis, the tables' decoupler names, at 200 dpi with SVG and PDF.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest
from PIL import Image

from mmnn.experiments.tables import CASE_LABELS
from mmnn.studies.labels import PARAMETERS, parameter_label
from mmnn.studies.paths import field_hint
from mmnn.studies.summary import Spread
from mmnn.visualization.files import FIGURE_DPI
from mmnn.visualization.study_figures import (
    plot_distributions,
    plot_reduction_along_axes,
)

DPI_QUANTUM = 0.0254 / 2  # [dpi]: a PNG stores whole pixels per metre

#: What a ``*`` of a pattern stands for, to check the pattern in the schema.
WILD = {
    "disturbance": "0",
    "sensor": "macro_joints",
    "decoupler": "rbf",
    "plant": "mini_link_1",
}


def test_every_named_setting_is_a_scenario_setting():
    """Each pattern of PARAMETERS, its ``*`` filled in, is a field's path."""
    for pattern in PARAMETERS:
        parts = pattern.split(".")
        fill = WILD[parts[0]] if "*" in pattern else ""
        path = ".".join(
            (fill if p == "*" else p.replace("*_joints", "macro_joints")) for p in parts
        )
        field_hint(path)  # raises StudyError for a path no scenario has


@pytest.mark.parametrize(
    ("path", "axis", "scale"),
    [
        ("disturbance.0.frequency", "disturbance frequency [Hz]", 1.0),
        ("sensor.end_point.latency_s", "end-point latency [ms]", 1e3),
        ("sensor.end_point.noise_m", "end-point noise (std) [µm]", 1e6),
        ("sensor.macro_joints.latency_s", "macro joint latency [ms]", 1e3),
        ("plant.payload.mass", "payload mass [kg]", 1.0),
        ("plant.model_error.mass_factor.mini_link_2", "mini link 2 mass factor", 1.0),
        ("plant.friction.coulomb.mini", "Coulomb friction, mini [N m]", 1.0),
        ("decoupler.rbf.adaptation_gain", "adaptation gain Γ (rbf) [1/s²]", 1.0),
        # not in the table: words, and the unit its suffix gives
        ("sensor.imu.gyro_bias_std", "imu gyro bias std", 1.0),
        ("plant.flexible.armature", "flexible armature", 1.0),
        ("sensor.mini_joints.something_s", "mini joint something [s]", 1.0),
    ],
)
def test_a_path_reads_as_its_name_and_unit(path, axis, scale):
    """Known paths by the table, others by their words; never the dotted path."""
    label = parameter_label(path)
    assert label.axis == axis and label.scale == scale
    assert "." not in label.name


def svg_texts(path) -> list[str]:
    root = ET.parse(path).getroot()
    return [
        "".join(e.itertext()).strip() for e in root.iter() if e.tag.endswith("}text")
    ]


def _spreads(values, decouplers, base: float) -> dict[str, list[Spread]]:
    return {
        d: [
            Spread(base * k, 2 * base * k, 3 * base * k, 1)
            for k in range(1, 1 + len(values))
        ]
        for d in decouplers
    }


def test_the_reduction_figure_reads_names_units_and_plain_ticks(tmp_path):
    """Axes named in words with units, ms values, 0.5/1/2 Hz, 200 dpi, SVG, PDF."""
    frequencies, latencies = [0.5, 1.0, 2.0], [0.0, 0.002, 0.004]
    axes = {
        "disturbance.0.frequency": (frequencies, _spreads(frequencies, ["rbf"], 2.0)),
        "sensor.end_point.latency_s": (latencies, _spreads(latencies, ["rbf"], 5.0)),
    }
    path = plot_reduction_along_axes(axes, tmp_path / "axes.png", "a study")
    with Image.open(path) as image:
        assert min(image.info["dpi"]) >= FIGURE_DPI - DPI_QUANTUM
    assert path.with_suffix(".pdf").read_bytes()[:5] == b"%PDF-"
    texts = svg_texts(path.with_suffix(".svg"))
    assert "disturbance frequency [Hz]" in texts
    assert "end-point latency [ms]" in texts
    assert not any("disturbance.0" in t or "latency_s" in t for t in texts)
    assert {"0.5", "1", "2", "0", "4"} <= set(texts)  # Hz and ms, as written
    assert not any("×" in t or "−1" in t for t in texts), texts
    assert CASE_LABELS["rbf"] in texts  # the tables' name, not "rbf"
    assert "rbf" not in texts


def test_the_distributions_figure_names_the_decouplers(tmp_path):
    """Boxes per decoupler, named as in the tables, at 200 dpi with SVG and PDF."""
    samples = {
        "none": {"rms_error_m": [5e-4, 6e-4], "reduction_factor": [1.0, 1.0]},
        "prediction_error": {"rms_error_m": [5e-6, 8e-6], "reduction_factor": [90, 70]},
    }
    path = plot_distributions(samples, tmp_path / "distributions.png", "a study")
    with Image.open(path) as image:
        assert min(image.info["dpi"]) >= FIGURE_DPI - DPI_QUANTUM
    assert path.with_suffix(".pdf").is_file()
    texts = svg_texts(path.with_suffix(".svg"))
    assert CASE_LABELS["prediction_error"] in texts
    assert "RMS |x - x_r| [µm]" in texts
