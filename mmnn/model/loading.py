"""Build Pinocchio models from URDF files, with errors wrapped into mmnn's."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pinocchio as pin

from ..errors import ModelLoadError
from ..resources import resolve_urdf
from .inertials import check_model_inertias, check_urdf_inertials


def load_urdf_model(urdf: str | Path) -> tuple[pin.Model, Path]:
    """Parse a URDF into a fixed-base Pinocchio model.

    Args:
        urdf: path to a URDF file, or the name of one shipped in ``urdf/``.

    Returns:
        The model and the resolved path of the file.

    Raises:
        ModelLoadError: the file is missing, is not well-formed XML, or is not
            a URDF Pinocchio can read.
        InvalidInertia: a link's inertia is not a finite number or is not
            physical, or a moving joint carries no mass (see
            :mod:`mmnn.model.inertials`); the message names the link.
    """
    path = resolve_urdf(urdf)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise ModelLoadError(path, f"malformed XML ({err})") from err
    if root.tag != "robot":
        raise ModelLoadError(path, f"root element is <{root.tag}>, expected <robot>")
    # before Pinocchio: urdfdom drops an <inertial> it cannot parse, silently
    check_urdf_inertials(path, root)
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as err:
        raise ModelLoadError(path, f"Pinocchio could not parse it ({err})") from err
    check_model_inertias(model, path)
    return model, path
