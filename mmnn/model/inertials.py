"""Physical validity of a robot description's inertias.

urdfdom drops a link's ``<inertial>`` it cannot parse (``mass="nan"``,
``mass="heavy"``) with a message on stderr, and Pinocchio then builds the
arm without that link's mass: the run goes on with another robot's numbers.
A mass of zero, a negative moment or a tensor that is not positive definite
parse fine and fail later, as a diverged simulation. The checks here refuse
such a description when it is loaded, naming the link:

- :func:`check_urdf_inertials` reads the URDF's XML itself: every
  ``<inertial>`` must hold a ``<mass value>`` and an ``<inertia ixx..izz>``
  that are finite numbers (and an ``<origin>``, if any, of finite numbers);
  its mass must be >= 0, and a link with mass must have a rotational
  inertia that is symmetric positive semi-definite and satisfies the
  triangle inequality;
- :func:`check_model_inertias` checks the loaded Pinocchio model: every
  moving joint must carry mass (a massless frame on a fixed joint, such as an
  end-effector frame, is merged into its parent joint's body and is fine),
  and the inertia of the bodies it carries must be physically valid.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import InvalidParameter, ModelLoadError
from .plant_model import check_inertia

#: The attributes of ``<inertia>``, all required by the URDF specification.
INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


class InvalidInertia(ModelLoadError):
    """A link's inertia is missing, not a number, or physically impossible.

    Attributes:
        source: the robot description (URDF path).
        link: the offending link (or links, for a joint's merged body).
        reason: what is wrong with it.
    """

    def __init__(self, source: object, link: str, reason: str):
        self.link = link
        super().__init__(source, f"link {link!r}: {reason}")


def check_urdf_inertials(path: str | Path, root: ET.Element | None = None) -> None:
    """Require every ``<inertial>`` of a URDF to be readable and physical.

    Args:
        path: the URDF file.
        root: its parsed ``<robot>`` element, when already read.

    Raises:
        ModelLoadError: the file is not well-formed XML.
        InvalidInertia: a mass, moment or origin that is not a finite
            number, a missing ``<mass>`` or ``<inertia>``, a negative mass,
            or a rotational inertia that is not symmetric positive
            semi-definite or violates the triangle inequality.
    """
    path = Path(path)
    if root is None:
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError as err:
            raise ModelLoadError(path, f"malformed XML ({err})") from err
    for link in root.iter("link"):
        name = link.get("name", "?")
        for inertial in link.findall("inertial"):
            _check_inertial(path, name, inertial)


def _number(source: Path, link: str, text: str | None, what: str) -> float:
    """``text`` as a finite float, or InvalidInertia naming ``what``."""
    if text is None:
        raise InvalidInertia(source, link, f"{what} is missing")
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is None or not np.isfinite(value):
        raise InvalidInertia(source, link, f"{what} = {text!r} is not a finite number")
    return value


def _check_inertial(source: Path, link: str, inertial: ET.Element) -> None:
    origin = inertial.find("origin")
    if origin is not None:
        for key in ("xyz", "rpy"):
            text = origin.get(key)
            if text is None:
                continue
            parts = text.split()
            if len(parts) != 3:
                raise InvalidInertia(
                    source, link, f"inertial origin {key} = {text!r} needs 3 numbers"
                )
            for part in parts:
                _number(source, link, part, f"inertial origin {key} {text!r}")
    mass_element = inertial.find("mass")
    mass = _number(
        source,
        link,
        None if mass_element is None else mass_element.get("value"),
        "<mass value>",
    )
    inertia = inertial.find("inertia")
    if inertia is None:
        raise InvalidInertia(source, link, "<inertial> has no <inertia> element")
    i = {key: _number(source, link, inertia.get(key), key) for key in INERTIA_KEYS}
    if mass < 0.0:
        raise InvalidInertia(source, link, f"mass {mass:g} kg is negative")
    if mass == 0.0:
        return  # a massless frame; whether its joint carries mass is checked later
    rotational = np.array(
        [
            [i["ixx"], i["ixy"], i["ixz"]],
            [i["ixy"], i["iyy"], i["iyz"]],
            [i["ixz"], i["iyz"], i["izz"]],
        ]
    )  # (3, 3) [kg m^2], in the inertial frame (eigenvalues do not depend on it)
    body = pin.Inertia.Zero()  # the constructor itself refuses some tensors
    body.mass = mass
    body.inertia = rotational
    try:
        check_inertia(body, "link")
    except InvalidParameter as err:
        raise InvalidInertia(
            source,
            link,
            f"rotational inertia {_tensor(i)} [kg m^2]: {err.requirement}",
        ) from err


def _tensor(values: dict) -> str:
    return "(" + ", ".join(f"{k}={values[k]:g}" for k in INERTIA_KEYS) + ")"


def _joint_links(model: pin.Model, joint: int) -> list[str]:
    """The links (BODY frames) a joint of ``model`` carries."""
    return [
        frame.name
        for frame in model.frames
        if frame.type == pin.FrameType.BODY and frame.parentJoint == joint
    ]


def check_model_inertias(model: pin.Model, source: object) -> None:
    """Require every moving joint of ``model`` to carry a physical body.

    The body of a joint is the sum of the links it carries (its own link and
    whatever is fixed to it). Its mass must be finite and > 0 and its
    rotational inertia about its centre of mass symmetric positive
    semi-definite, within the triangle inequality; its centre of mass must
    be finite.

    Args:
        model: the loaded model.
        source: where it was loaded from (for the message).

    Raises:
        InvalidInertia: names the link the joint moves (and those fixed to
            it).
    """
    for joint in range(1, model.njoints):
        links = _joint_links(model, joint) or [f"(the body of {model.names[joint]})"]
        moved = f"moved by joint {model.names[joint]!r}"
        if len(links) > 1:
            moved += f", with {', '.join(links[1:])} fixed to it,"
        body = model.inertias[joint]
        mass = float(body.mass)
        if np.isfinite(mass) and mass == 0.0:
            raise InvalidInertia(
                source,
                links[0],
                f"{moved} is massless (no <inertial>, or mass 0): a moving "
                "body needs mass > 0",
            )
        if not np.all(np.isfinite(np.asarray(body.lever))):
            raise InvalidInertia(
                source,
                links[0],
                f"{moved} has its centre of mass at {np.asarray(body.lever)}",
            )
        try:
            check_inertia(body, "body")
        except InvalidParameter as err:
            quantity = err.name.split()[-1]  # "mass" or "inertia"
            raise InvalidInertia(
                source,
                links[0],
                f"{moved} has {quantity} {err.value}: {err.requirement}",
            ) from err
