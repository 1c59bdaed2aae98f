"""The compiled Pinocchio helper (:mod:`mmnn.model._native`): same numbers, in place.

The helper makes, for many states in one call, the Pinocchio calls the
batched loop and the window analysis otherwise make one by one from Python.
It runs Pinocchio's own compiled algorithms, so its results must equal the
Python path's bit for bit (``assert_array_equal``, no tolerance): any
difference means a call, an argument or an order of operations differs.
Each comparison is made in one process with the helper switched on and off
(:data:`mmnn.model._native.ROWS` set to None, what ``MMNN_NATIVE=0`` does).

Without the helper (no compiler at install) these tests are skipped, unless
``MMNN_REQUIRE_NATIVE=1`` (CI), where its absence fails.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from mmnn.experiments import build_experiment, load_scenario
from mmnn.model import MiniModels, _native
from mmnn.model.mini import MiniModel

#: Seeded random states per comparison.
N_STATES = 40


def _require_helper():
    if _native.ROWS is None:
        message = f"compiled helper: {_native.native_status()}"
        if os.environ.get("MMNN_REQUIRE_NATIVE") == "1":
            pytest.fail(f"{message}; MMNN_REQUIRE_NATIVE=1 requires it")
        pytest.skip(message)


@pytest.fixture
def helper(monkeypatch):
    """The helper module; ``python_path()`` switches it off for this test."""
    _require_helper()
    rows = _native.ROWS

    def python_path():
        monkeypatch.setattr(_native, "ROWS", None)

    return rows, python_path


def _arm(name):
    experiment = build_experiment(load_scenario(name))
    return experiment.simulator.plant.model, experiment


def _states(model, rng, n=N_STATES):
    q = rng.uniform(-np.pi, np.pi, size=(n, model.nv))
    v = rng.normal(0.0, 2.0, size=(n, model.nv))
    return q, v


def test_status_names_the_pinocchio_it_was_built_against():
    _require_helper()
    import pinocchio as pin

    assert _native.ROWS.PINOCCHIO_VERSION == pin.__version__
    assert pin.__version__ in _native.native_status()


def test_a_pinocchio_upgrade_turns_it_off_with_a_warning():
    """Built against another Pinocchio: refused, and said so (not quietly)."""
    _require_helper()
    with pytest.warns(_native.NativeHelperDisabled, match="but 99.0.0 is installed"):
        rows, status = _native._load("99.0.0")
    assert rows is None and "reinstall mmnn" in status


@pytest.mark.parametrize("name", ["paper_a", "ur5_spatial_sinusoid"])
def test_task_states_equal_the_python_calls(helper, name):
    """The true end-point of many states: compiled == task_state_unchecked."""
    _, python_path = helper
    model, _ = _arm(name)
    q, v = _states(model, np.random.default_rng(3))
    x, xd = model.task_states(q, v)
    python_path()
    x_py, xd_py = model.task_states(q, v)
    np.testing.assert_array_equal(x, x_py)
    np.testing.assert_array_equal(xd, xd_py)
    assert x.shape == (N_STATES, model.task_dim) and np.ptp(x, axis=0).min() > 0.1


@pytest.mark.parametrize("name", ["paper_a", "ur5_spatial_sinusoid"])
@pytest.mark.parametrize("n", [1, N_STATES])
def test_forward_dynamics_rows_equal_the_python_calls(helper, name, n):
    """The plant's ABA of many states (and of one): compiled == pin.aba's."""
    _, python_path = helper
    model, _ = _arm(name)
    rng = np.random.default_rng(5)
    q, v = _states(model, rng, n)
    tau = rng.normal(0.0, 20.0, size=(n, model.nv))
    native = np.full((n, model.nv), np.nan)
    model.batch_forward_dynamics_function(n)(q, v, tau, native)
    python_path()
    python = np.full((n, model.nv), np.nan)
    model.batch_forward_dynamics_function(n)(q, v, tau, python)
    np.testing.assert_array_equal(native, python)
    assert np.isfinite(native).all()
    assert n == 1 or np.ptp(native, axis=0).min() > 0.0  # distinct states


@pytest.mark.parametrize("name", ["paper_a", "ur5_spatial_sinusoid"])
def test_dynamics_rows_equal_the_python_calls(helper, name):
    """M, nle, J and J-dot v of many states (the floor's): compiled == Python."""
    _, python_path = helper
    model, _ = _arm(name)
    q, v = _states(model, np.random.default_rng(7))
    n, nv, m = N_STATES, model.nv, model.task_dim

    def terms():
        out = tuple(
            np.full(shape, np.nan)
            for shape in ((n, nv, nv), (n, nv), (n, m, nv), (n, m))
        )
        model.dynamics_rows(q, v, out)
        return out

    native = terms()
    python_path()
    for a, b in zip(native, terms(), strict=True):
        assert np.isfinite(a).all()
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(native[0], np.swapaxes(native[0], 1, 2))


@pytest.mark.parametrize("name", ["paper_a", "ur5_spatial_sinusoid"])
def test_mini_terms_equal_each_mini_model_alone(helper, name):
    """Every run's eq. (7) terms, each on its own (differing) mini model."""
    _, python_path = helper
    _, experiment = _arm(name)
    (base,) = experiment.simulator.controller.law.models.minis
    minis = [base]
    for scale in (1.3, 0.7):  # a mini that believes in other inertias
        mounted = base._model.copy()
        for i in range(1 + base.n_macro, mounted.njoints):
            mounted.inertias[i].mass = mounted.inertias[i].mass * scale
        minis.append(
            MiniModel(
                mounted, base.n_macro, mounted.frames[base._ee].name, base.task_dim
            )
        )
    rng = np.random.default_rng(5)
    q, v = _states(base._model, rng, n=len(minis))
    batch = MiniModels(minis)
    terms, expected = batch.terms(), batch.terms()
    for out in (*terms, *expected):
        out.fill(np.nan)  # every entry must be written
    batch.evaluate_readings(q, v, terms)  # the full velocity rows, macro's included
    python_path()
    batch.evaluate_readings(q, v, expected)
    for got, want in zip(terms, expected, strict=True):
        assert got.shape[0] == len(minis) and np.isfinite(got).all()
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(terms[0], np.swapaxes(terms[0], 1, 2))
    assert not np.array_equal(terms[0][0], terms[0][1])  # the models differ


def test_coupling_rows_equal_the_python_calls(helper):
    """The window analysis' Pinocchio part, flange included, on a 6-DOF macro."""
    _, python_path = helper
    model, _ = _arm("ur5_spatial_sinusoid")
    rng = np.random.default_rng(7)
    q, v = _states(model, rng)
    a = rng.normal(0.0, 5.0, size=(N_STATES, model.n_macro))
    coupling, flange = model.coupling_and_flange_rows(q, v, a)
    python_path()
    coupling_py, flange_py = model.coupling_and_flange_rows(q, v, a)
    np.testing.assert_array_equal(coupling, coupling_py)
    np.testing.assert_array_equal(flange, flange_py)
    assert np.abs(coupling).max() > 0.1


def test_outputs_are_written_in_place_or_refused(helper):
    """A strided, read-only or misshapen array is refused with its name."""
    rows, _ = helper
    model, _ = _arm("paper_a")
    q, v = _states(model, np.random.default_rng(1), n=4)
    pin_model, data, frame = model._model, model._model.createData(), model._ee
    x, xd = np.full((4, 3), np.nan), np.full((4, 3), np.nan)
    rows.task_states(pin_model, data, frame, q, v, x, xd)
    assert np.isfinite(x).all() and np.isfinite(xd).all()
    strided = np.empty((4, 6))[:, ::2]
    with pytest.raises(ValueError, match="x must be a C-contiguous"):
        rows.task_states(pin_model, data, frame, q, v, strided, xd)
    frozen = np.empty((4, 3))
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match="xd must be a C-contiguous"):
        rows.task_states(pin_model, data, frame, q, v, x, frozen)
    with pytest.raises(ValueError, match="v has 8 values, expected 4 x 3"):
        rows.task_states(pin_model, data, frame, q, v[:, :2].copy(), x, xd)
    with pytest.raises(ValueError, match="must be a float64 array"):
        rows.task_states(pin_model, data, frame, q.astype(np.float32), v, x, xd)
    with pytest.raises(ValueError, match="frame id out of range"):
        rows.task_states(pin_model, data, 10_000, q, v, x, xd)
