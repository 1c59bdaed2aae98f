"""Build Pinocchio models from URDF files, with errors wrapped into mmnn's."""

from __future__ import annotations

import math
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
    check_urdf_axes(path, root)
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as err:
        raise ModelLoadError(path, f"Pinocchio could not parse it ({err})") from err
    check_model_inertias(model, path)
    return model, path


#: Joint types that move about or along an axis.
_AXIAL = ("revolute", "continuous", "prismatic")


def check_urdf_axes(path: Path, root: ET.Element) -> None:
    """Require a non-zero, finite ``<axis xyz>`` on every moving joint.

    A zero axis makes a joint that moves nothing: Pinocchio accepts it and
    the mini's task Jacobian is singular from the first step.

    Raises:
        ModelLoadError: names the joint and its axis.
    """
    for joint in root.iter("joint"):
        if joint.get("type") not in _AXIAL:
            continue
        axis = joint.find("axis")
        if axis is None:
            continue  # URDF's default: 1 0 0
        text = axis.get("xyz", "1 0 0")
        try:
            xyz = [float(v) for v in text.split()]
        except ValueError:
            xyz = []
        if (
            len(xyz) != 3
            or not all(math.isfinite(v) for v in xyz)
            or math.hypot(*xyz) < 1e-12
        ):
            raise ModelLoadError(
                path,
                f'joint {joint.get("name")!r}: <axis xyz="{text}"/> is not an axis '
                "(three finite numbers, not all zero)",
            )
