"""A run's log as data (:class:`mmnn.simulation.SimulationLog`): pandas, xarray.

The shapes people use: a DataFrame indexed by time with one flat column per
component, an xarray Dataset with named dimensions, typed attributes.
"""

from __future__ import annotations

import builtins
import typing

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_array_equal

from mmnn.errors import MmnnError
from mmnn.experiments import load_scenario, run_scenario
from mmnn.experiments.sweep import patched
from mmnn.simulation import SimulationLog
from mmnn.simulation.log import COLUMNS


@pytest.fixture(scope="module")
def flexible():
    """A short run of the flexible-macro scenario: every column, a passive joint."""
    scenario = patched(
        load_scenario("paper_a_flexible"),
        {"duration": 0.05, "metrics_window": [0.0, 0.05]},
    )
    return run_scenario(scenario, baseline=False)


def test_to_pandas_is_indexed_by_t_in_seconds(flexible):
    """A float64 index named t holding log.t (not a TimedeltaIndex)."""
    log = flexible.log
    df = log.to_pandas()
    assert df.index.name == "t" and df.index.dtype == np.float64
    assert not isinstance(df.index, pd.TimedeltaIndex)
    assert_array_equal(df.index.to_numpy(), log.t)
    assert len(df) == log.steps == 50


def test_to_pandas_has_a_flat_column_per_component_of_every_held_column(flexible):
    """<quantity>/<joint or axis>, or <quantity> alone; every COLUMNS entry held."""
    log = flexible.log
    df = log.to_pandas()
    assert all(isinstance(c, str) for c in df.columns)
    expected = []
    for name in COLUMNS:
        if name == "t" or name not in log.arrays:
            continue
        parts = log.column_names(name)
        expected += [f"{name}/{p}" for p in parts] if parts else [name]
    expected += ["error/x", "error/y"]
    assert list(df.columns) == expected
    assert "q/macro_joint" in df and "condition" in df
    assert "deflection/macro_joint_flex" in df
    for j, joint in enumerate(log.joint_names):
        assert_array_equal(df[f"tau/{joint}"].to_numpy(), log.tau[:, j])
    assert_array_equal(df["error/y"].to_numpy(), log.error[:, 1])


def test_to_pandas_units_name_every_column_and_t(flexible):
    df = flexible.log.to_pandas()
    units = df.attrs["units"]
    assert set(units) == {*df.columns, "t"}
    assert units["t"] == "s" and units["q/macro_joint"] == "rad"
    assert units["tau/mini_joint_1"] == "N m" and units["error/x"] == "m"
    assert units["condition"] == "1"


def test_to_pandas_of_a_log_read_back_is_the_same(flexible, tmp_path):
    path = flexible.log.save(tmp_path / "timeseries.npz")
    again = SimulationLog.load(path).to_pandas()
    pd.testing.assert_frame_equal(again, flexible.log.to_pandas())


def test_to_xarray_has_named_dimensions_and_units(flexible):
    log = flexible.log
    ds = log.to_xarray()
    assert ds["q"].dims == ("t", "joint") and ds["x"].dims == ("t", "axis")
    assert ds["deflection"].dims == ("t", "passive")
    assert ds["condition"].dims == ("t",)
    assert list(ds["joint"].values) == list(log.joint_names)
    assert ds["tau"].attrs["units"] == "N m" and ds["t"].attrs["units"] == "s"
    assert_array_equal(ds["q"].sel(joint="mini_joint_2").values, log.q[:, 2])


def test_to_xarray_without_xarray_says_how_to_get_it(flexible, monkeypatch):
    real = builtins.__import__

    def no_xarray(name, *args, **kwargs):
        if name == "xarray":
            raise ImportError("No module named 'xarray'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_xarray)
    with pytest.raises(MmnnError, match="pip install xarray"):
        flexible.log.to_xarray()


def test_every_column_is_a_typed_attribute_of_the_class():
    """log.q is declared on the class (editors see it), typed as an array."""
    for name in COLUMNS:
        attribute = vars(SimulationLog).get(name)
        assert attribute is not None, name
        assert typing.get_type_hints(type(attribute).__get__)["return"] is np.ndarray
        assert COLUMNS[name][1] in attribute.__doc__
    assert "__getattr__" not in vars(SimulationLog)


def test_a_column_the_log_lacks_is_an_attribute_error(flexible):
    log = SimulationLog(0.001, ("a",), 1, ("x",), {"t": np.zeros(2)}, 2)
    assert not hasattr(log, "deflection")
    with pytest.raises(AttributeError, match="holds no 'q' column"):
        log.q  # noqa: B018


def test_metrics_to_pandas_is_one_row_with_list_fields_spread(flexible):
    metrics = flexible.metrics
    df = metrics.to_pandas(macro_joints=["macro_joint"])
    assert len(df) == 1
    row = df.iloc[0]
    assert row["rms_error_m"] == metrics.rms_error_m
    assert row["window_s/start"] == 0.0 and row["window_s/stop"] == 0.05
    assert row["rms_error_axis_m/x"] == metrics.rms_error_axis_m[0]
    assert row["rms_error_axis_m/y"] == metrics.rms_error_axis_m[1]
    assert row["macro_amplitude_axis_rad/macro_joint"] == metrics.macro_amplitude_rad
    assert "flange_peak_to_peak_axis_m/z" in df
    assert not [c for c in df.columns if isinstance(df.iloc[0][c], list)]
