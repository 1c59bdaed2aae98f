"""Shared fixtures: the paper's canonical arm and its starting configuration."""

from __future__ import annotations

import importlib.util
import signal
from pathlib import Path

import numpy as np
import pytest

import mmnn
from mmnn.resources import urdf_dir

# The Ctrl-C tests send SIGINT to the commands they start. A shell that runs
# the test command in the background (`pytest &`, nohup, some CI runners)
# starts it with SIGINT ignored, and every child would inherit that and never
# see the signal. Restore the interactive default here: children then start
# with SIGINT at its default, as under a terminal.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(scope="session")
def load_script():
    """``load_script(path, name)``: a script of the repository as a module.

    For an example or a benchmark, which are files, not modules of mmnn.
    """

    def load(path: Path, name: str):
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load


@pytest.fixture(scope="session")
def model() -> mmnn.MacroMiniModel:
    """The paper's 1+2 planar macro-mini arm (``urdf/planar_macro_mini.urdf``).

    Session-scoped: loading parses the URDF; the model holds no state that a
    test could change (its Pinocchio data is scratch space).
    """
    return mmnn.planar_macro_mini()


@pytest.fixture
def q0() -> np.ndarray:
    """The scenarios' initial configuration (0, 0.6, -1.2) [rad], a fresh copy."""
    return np.array([0.0, 0.6, -1.2])


@pytest.fixture(scope="session")
def planar_urdf_text() -> str:
    """Text of the shipped canonical URDF, for writing modified copies."""
    return (urdf_dir() / "planar_macro_mini.urdf").read_text()
