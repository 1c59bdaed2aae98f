"""Study files, draws, the run plan, the schema and one run's row (no cluster)."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pyarrow as pa
import pytest

from mmnn.errors import MmnnError
from mmnn.experiments import load_scenario, run_scenario
from mmnn.experiments.sweep import patched
from mmnn.sensors import BaseImu
from mmnn.studies import StudyError, load_study, plan_runs, run_row, study_schema
from mmnn.studies.draws import Distribution
from mmnn.studies.paths import field_hint
from mmnn.studies.run import scalar_metrics
from mmnn.studies.schema import SENSOR_RECORD, flatten_sensor, metric_columns

BASE = """\
scenario = "paper_a_realistic"
decouplers = ["none", "rbf"]
[set]
"duration" = 0.3
"metrics_window" = [0.1, 0.3]
[grid]
"disturbance.0.frequency" = [1.0, 2.0]
[random]
samples = 3
seed = 7
[random.draw]
"seed" = { integers = [0, 1000] }
"""


def write(tmp_path, text: str, name: str = "study.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_a_study_file_reads_into_its_runs(tmp_path):
    """2 points x 3 samples x 2 decouplers; none first in each pair; typed values."""
    study = load_study(write(tmp_path, BASE))
    runs = plan_runs(study)
    assert study.n_runs == len(runs) == 12
    assert [r.run_id for r in runs[:4]] == [
        "p0-s0-none",
        "p0-s0-rbf",
        "p0-s1-none",
        "p0-s1-rbf",
    ]
    assert {r.values["disturbance.0.frequency"] for r in runs} == {1.0, 2.0}
    assert all(isinstance(r.values["seed"], int) for r in runs)
    assert runs[0].values["metrics_window"] == (0.1, 0.3)
    assert runs[0].changes["decoupler.type"] == "none"


def test_draws_depend_on_seed_and_sample_only(tmp_path):
    """Every point and decoupler of a sample sees the same draw; samples differ."""
    study = load_study(write(tmp_path, BASE))
    by_sample: dict[int, set] = {}
    for run in plan_runs(study):
        by_sample.setdefault(run.sample, set()).add(run.values["seed"])
    assert all(len(values) == 1 for values in by_sample.values())
    assert len({next(iter(v)) for v in by_sample.values()}) == 3
    other = load_study(write(tmp_path, BASE.replace("seed = 7", "seed = 8"), "b.toml"))
    assert [r.values["seed"] for r in plan_runs(other)] != [
        r.values["seed"] for r in plan_runs(study)
    ]


def test_a_draw_does_not_move_when_another_path_is_added(tmp_path):
    """Each path has its own stream: adding a draw keeps the others' values."""
    more = BASE + '"sensor.end_point.noise_m" = { uniform = [0.0, 2e-5] }\n'
    a = plan_runs(load_study(write(tmp_path, BASE)))
    b = plan_runs(load_study(write(tmp_path, more, "more.toml")))
    assert [r.values["seed"] for r in a] == [r.values["seed"] for r in b]
    noise = [r.values["sensor.end_point.noise_m"] for r in b]
    assert all(0.0 <= n <= 2e-5 for n in noise) and len(set(noise)) == 3


@pytest.mark.parametrize(
    ("kind", "args", "check"),
    [
        ("integers", (3, 5), lambda v: isinstance(v, int) and 3 <= v <= 5),
        ("uniform", (1.0, 2.0), lambda v: isinstance(v, float) and 1.0 <= v <= 2.0),
        ("normal", (0.0, 0.0), lambda v: v == 0.0),
        ("choice", ("a", "b"), lambda v: v in ("a", "b")),
    ],
)
def test_each_distribution_draws_in_its_support(kind, args, check):
    """Values of 50 samples lie where the distribution puts them; draws repeat."""
    dist = Distribution("x", kind, args)
    values = [dist.draw(3, s) for s in range(50)]
    assert all(check(v) for v in values)
    assert values == [dist.draw(3, s) for s in range(50)]


def test_integers_are_inclusive():
    """The draw ``integers = [0, 2]`` gives 0, 1 and 2, each a third of the time."""
    dist = Distribution("x", "integers", (0, 2))
    counts = np.bincount([dist.draw(1, s) for s in range(3000)], minlength=3)
    assert counts.size == 3
    np.testing.assert_allclose(counts / 3000, 1 / 3, atol=0.04)


BAD = {
    "unknown path": (
        BASE.replace('"disturbance.0.frequency"', '"disturbance.0.frequencyy"'),
        "frequencyy",
    ),
    "unknown top key": ("colour = 1\n" + BASE, "colour"),
    "empty grid": (
        BASE.replace('"disturbance.0.frequency" = [1.0, 2.0]\n', ""),
        "[grid] is empty",
    ),
    "empty axis": (
        BASE.replace("= [1.0, 2.0]", "= []"),
        "non-empty list",
    ),
    "zero samples": (BASE.replace("samples = 3", "samples = 0"), "samples"),
    "negative samples": (BASE.replace("samples = 3", "samples = -2"), "samples"),
    "no seed": (BASE.replace("seed = 7\n", ""), "seed: required"),
    "unknown distribution": (
        BASE.replace("integers = [0, 1000]", "poisson = [3]"),
        "unknown distribution 'poisson'",
    ),
    "uniform on an integer field": (
        BASE.replace("integers = [0, 1000]", "uniform = [0.0, 1000.0]"),
        "uniform gives float values",
    ),
    "choice of the wrong type": (
        BASE.replace("integers = [0, 1000]", 'choice = ["a", "b"]'),
        "choice gives str values",
    ),
    "inverted bounds": (
        BASE.replace("integers = [0, 1000]", "integers = [5, 1]"),
        "low <= high",
    ),
    "negative std": (
        BASE + '"sensor.end_point.noise_m" = { normal = [1e-5, -1.0] }\n',
        "std >= 0",
    ),
    "wrong grid value type": (
        BASE.replace("= [1.0, 2.0]", '= ["fast"]'),
        "expected a number",
    ),
    "unknown decoupler": (
        BASE.replace('["none", "rbf"]', '["none", "magic"]'),
        "'magic' is not one of",
    ),
    "a type's path without its runs": (
        BASE.replace("[grid]\n", '[grid]\n"decoupler.eso.bandwidth" = [10.0]\n'),
        "applies to eso runs only",
    ),
    "a path in two tables": (
        BASE.replace("[grid]\n", '[grid]\n"duration" = [0.3]\n'),
        "set in both",
    ),
    "a setting the scenario lacks": (
        BASE.replace("[grid]\n", '[grid]\n"plant.payload.mass" = [0.5]\n'),
        "on scenario paper_a_realistic",
    ),
    "timeseries not a boolean": (
        BASE.replace(
            'decouplers = ["none", "rbf"]\n',
            'decouplers = ["none", "rbf"]\ntimeseries = "yes"\n',
        ),
        "timeseries: expected true or false",
    ),
    "no scenario": (BASE.replace('scenario = "paper_a_realistic"\n', ""), "scenario"),
    "missing scenario": (
        BASE.replace("paper_a_realistic", "no_such_scenario"),
        "no_such_scenario",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_a_bad_study_file_is_refused_with_its_reason(tmp_path, case):
    """Every malformed file is a StudyError (an MmnnError) naming the problem."""
    text, message = BAD[case]
    with pytest.raises(StudyError) as info:
        load_study(write(tmp_path, text))
    assert isinstance(info.value, MmnnError)
    assert message in str(info.value)


def test_the_decoupler_type_is_not_a_path(tmp_path):
    """decoupler.type belongs to decouplers = [...]; as a path it is refused."""
    text = BASE.replace("[grid]\n", '[grid]\n"decoupler.type" = ["rbf"]\n')
    with pytest.raises(StudyError, match="decouplers = "):
        load_study(write(tmp_path, text))


def test_a_missing_study_file_is_a_study_error(tmp_path):
    with pytest.raises(StudyError, match="does not exist"):
        load_study(tmp_path / "nope.toml")


def test_field_hints_follow_the_scenario_dataclasses():
    """Paths into sensors, plant effects, per-type decoupler tables and lists."""
    assert field_hint("seed") is int
    assert field_hint("sensor.end_point.noise_m") is float
    assert field_hint("plant.payload.mass") is float
    assert field_hint("plant.model_error.mass_factor.mini_link_1") is float
    assert field_hint("plant.friction.coulomb.mini") is float
    assert field_hint("disturbance.0.frequency") is float
    assert field_hint("decoupler.rbf.adaptation_gain") is float
    with pytest.raises(StudyError, match="not a setting"):
        field_hint("sensor.end_point.noise")


def test_the_schema_types_every_column_once(tmp_path):
    """Paths typed from their values; seed and decoupler not repeated; nullable."""
    study = load_study(write(tmp_path, BASE))
    schema = study_schema(plan_runs(study), study.paths)
    names = schema.names
    assert len(names) == len(set(names))
    assert names[:4] == ["run_id", "point", "sample", "decoupler"]
    assert schema.field("seed").type == pa.int64()
    assert schema.field("metrics_window").type == pa.list_(pa.float64())
    assert schema.field("disturbance.0.frequency").type == pa.float64()
    assert schema.field("diverged_t_s").type == pa.float64()
    assert schema.field("diverged_t_s").nullable
    assert not schema.field("diverged").nullable
    for name in ("rms_error_m", "reduction_factor", "sensor.end_point.noise_m"):
        assert name in names
    assert "rms_error_axis_m" not in names  # lists are not scalar metrics


def test_the_sensor_record_fits_the_declared_columns(model):
    """Every key of a full suite's record (IMU included) has its column."""
    scenario = load_scenario("paper_a_realistic_imu")
    from mmnn.experiments import build_experiment
    from mmnn.experiments.build import sensor_record

    experiment = build_experiment(scenario)
    assert isinstance(experiment.simulator.sensor.imu, BaseImu)
    record = sensor_record(experiment)  # hardware + the controller's estimates
    assert set(record) == set(SENSOR_RECORD)
    for group, keys in SENSOR_RECORD.items():
        assert set(record[group]) == set(keys), group
    flat = flatten_sensor(record)
    assert flat["sensor.end_point.noise_m"] == record["end_point"]["noise_m"]
    assert flat["sensor.imu.rate_hz"] == record["imu"]["rate_hz"]


@pytest.mark.parametrize("name", ["paper_a_robust", "paper_a_flexible"])
def test_a_study_row_holds_the_metrics_of_metrics_json(name):
    """run_row's metrics equal run_scenario's exactly (window-only analysis)."""
    base = load_scenario(name)
    text = f"""\
    scenario = "{name}"
    decouplers = ["rbf"]
    [set]
    "duration" = 0.4
    "metrics_window" = [0.15, 0.35]
    """
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        study = load_study(write(Path(tmp), text))
    (run,) = plan_runs(study)
    row = run_row(base, run)
    result = run_scenario(patched(base, run.changes), baseline=False)
    expected = scalar_metrics(result.metrics)
    assert expected.keys() - {"wall_time_s"} <= row.keys()
    for key, value in expected.items():
        if key != "wall_time_s":
            assert row[key] == value, key
    assert row["diverged"] is False
    assert row["sensor.end_point.noise_m"] == result.sensor["end_point"]["noise_m"]
    assert row["reduction_factor"] is None  # no none run in this study


def test_every_scalar_metric_has_a_column():
    """The metric columns are the scalar fields of Metrics, plus the reduction."""
    columns = metric_columns()
    assert {"rms_error_m", "max_error_m", "steps", "seed", "coupling_rms_m_s2"} <= set(
        columns
    )
    assert columns["steps"] == pa.int64()
    assert "window_s" not in columns and "reduction_factor" in columns


def test_a_diverged_run_is_a_row_with_its_time_and_reason(tmp_path):
    """A run past its error bound: diverged, its time and reason, no metrics."""
    text = """\
    scenario = "paper_a"
    decouplers = ["none"]
    [set]
    "duration" = 0.3
    "metrics_window" = [0.1, 0.3]
    "error_bound" = 1e-6
    """
    study = load_study(write(tmp_path, text))
    (run,) = plan_runs(study)
    row = run_row(study.scenario, run)
    assert row["diverged"] is True
    assert 0.0 < row["diverged_t_s"] < 0.3
    assert "exceeds the bound" in row["diverged_reason"]
    assert "rms_error_m" not in row
    table = pa.Table.from_pylist([row], schema=study_schema([run], study.paths))
    assert table["rms_error_m"].null_count == 1
    assert math.isfinite(table["diverged_t_s"][0].as_py())


def test_the_shipped_robustness_study_covers_what_it_claims():
    """>= 200 samples over the seed, sensor, inertia, payload, friction, frequency."""
    study = load_study("robustness")
    assert study.samples >= 200 and study.seed is not None
    assert set(study.decouplers) >= {
        "none",
        "rbf",
        "prediction_error",
        "dob",
        "tde",
        "eso",
        "feedforward",
    }
    drawn = {d.path for d in study.draws}
    for path in (
        "seed",
        "sensor.end_point.noise_m",
        "sensor.end_point.latency_s",
        "plant.model_error.mass_factor.mini_link_1",
        "plant.payload.mass",
        "plant.friction.coulomb.mini",
        "disturbance.0.frequency",
    ):
        assert path in drawn, path
    runs = plan_runs(study)
    assert len(runs) == study.n_runs == study.samples * len(study.decouplers)
    noise = [r.values["sensor.end_point.noise_m"] for r in runs]
    assert 0.0 <= min(noise) and max(noise) <= 20e-6
