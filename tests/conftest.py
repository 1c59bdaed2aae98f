"""Shared fixtures: the paper's canonical arm and its starting configuration."""

from __future__ import annotations

import numpy as np
import pytest

import mmnn
from mmnn.resources import urdf_dir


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
