"""The macro's kinematic tree: a serial arm, or refused (see :mod:`.`)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import FrameNotFound, ModelLoadError, UnsupportedMacro
from .request import VEHICLE_MASS_RATIO

_MOVABLE = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class MacroStructure:
    """The macro's kinematic tree, as :func:`check_serial_macro` read it.

    Attributes:
        name: the macro as given.
        urdf: its URDF file.
        root: the root link.
        chain: the movable joints from the root to the attach frame.
        continuous: those of them that are ``continuous`` in the URDF.
        tool: the movable joints below the attach frame (locked).
        reach: the macro's reach L: the lengths of the joint origins along
            the chain from the first macro joint to the attach frame [m].
    """

    name: str
    urdf: Path
    root: str
    chain: tuple[str, ...]
    continuous: tuple[str, ...]
    tool: tuple[str, ...]
    reach: float


def check_serial_macro(macro: str | Path, attach: str) -> MacroStructure:
    """Read the macro's URDF tree and refuse what is not a serial arm.

    See the module's rules. The attach frame is checked first.

    Raises:
        RobotNotFound: an unknown example-robot-data name (the message lists
            the names it knows).
        ModelLoadError: a URDF that cannot be read.
        FrameNotFound: ``attach`` is not a link of the macro; the message
            lists the links.
        UnsupportedMacro: a humanoid, a hand, a legged, mobile, floating or
            multi-arm robot, named with the rule that refused it.
    """
    from ...model.robots import resolve_robot

    description = resolve_robot(macro)
    name = str(macro)
    try:
        root = ET.parse(description.urdf).getroot()
    except ET.ParseError as err:
        raise ModelLoadError(description.urdf, f"malformed XML ({err})") from err
    links = [link.get("name") for link in root.findall("link")]
    joints = []
    for element in root.findall("joint"):
        parent, child = element.find("parent"), element.find("child")
        if parent is None or child is None:
            raise ModelLoadError(
                description.urdf,
                f"joint {element.get('name')!r} has no parent or child link",
            )
        joints.append(
            (
                element.get("name"),
                element.get("type"),
                parent.get("link"),
                child.get("link"),
                element.find("mimic") is not None,
            )
        )
    if attach not in links:
        raise FrameNotFound(attach, links, f"the links of macro {name!r} (--attach)")
    floating = [(j[0], j[1]) for j in joints if j[1] in ("floating", "planar")]
    if floating:
        shown = ", ".join(f"{n!r} ({t})" for n, t in floating)
        raise UnsupportedMacro(
            name, f"joint {shown}: a mobile or floating base, not a fixed-base arm"
        )
    by_child = {j[3]: j for j in joints}
    chain, link = [], attach
    while link in by_child:
        chain.append(by_child[link])
        link = by_child[link][2]
    root_link = link
    chain.reverse()
    movable = [j for j in chain if j[1] in _MOVABLE]
    if not movable:
        raise UnsupportedMacro(
            name, f"no movable joint between the root link {root_link!r} and {attach!r}"
        )
    coupled = [j[0] for j in movable if j[4]]
    if coupled:
        raise UnsupportedMacro(
            name,
            f"mimic joint(s) {coupled} on the chain to {attach!r}: coupled joints "
            "(a hand's or a gripper's finger), not independent arm joints",
        )
    # the tool: everything carried by the attach frame's rigid body (the link
    # the attach frame is fixed to: a jaw beside a fixed tool frame is a tool)
    body = attach
    while body in by_child and by_child[body][1] == "fixed":
        body = by_child[body][2]
    below = _subtree(joints, body)
    on_chain = {j[0] for j in chain}
    chain_links = {j[3] for j in chain} | {root_link}
    off = [
        j
        for j in joints
        if j[1] in _MOVABLE and j[0] not in on_chain and j[2] not in below
    ]
    if off:
        branches = sorted({_branch_point(by_child, j, chain_links) for j in off})
        wheels = [j[0] for j in off if j[1] == "continuous"]
        kind = (
            f"continuous joints {wheels[:4]} (wheels?) make it a mobile base; "
            if wheels
            else ""
        )
        names = [j[0] for j in off]
        listed = ", ".join(names[:6]) + (", ..." if len(names) > 6 else "")
        raise UnsupportedMacro(
            name,
            f"{kind}{len(off)} movable joint(s) off the chain from {root_link!r} to "
            f"{attach!r} ({listed}), branching at {branches}: another limb, "
            "finger, head or wheel (a humanoid, a hand, a legged, mobile or "
            "multi-arm robot). A macro is one serial chain from its root to "
            "--attach (a tool below --attach is locked); give the URDF of the "
            "arm alone",
        )
    _check_vehicle(name, root, joints, root_link)
    return MacroStructure(
        name=name,
        urdf=description.urdf,
        root=root_link,
        chain=tuple(j[0] for j in movable),
        continuous=tuple(j[0] for j in movable if j[1] == "continuous"),
        tool=tuple(j[0] for j in joints if j[1] in _MOVABLE and j[2] in below),
        reach=_reach(root, [j[0] for j in chain], movable[0][0]),
    )


def _reach(root, chain: list[str], first: str) -> float:
    """Sum of the joint origins' lengths along the chain after ``first`` [m]."""
    origins = {}
    for element in root.findall("joint"):
        origin = element.find("origin")
        xyz = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
        origins[element.get("name")] = np.array([float(x) for x in xyz.split()])
    after = chain[chain.index(first) + 1 :]
    return float(sum(np.linalg.norm(origins[name]) for name in after))


def _subtree(joints, link: str) -> set[str]:
    """The links at and below ``link``."""
    children: dict[str, list[str]] = {}
    for j in joints:
        children.setdefault(j[2], []).append(j[3])
    out, stack = {link}, [link]
    while stack:
        for child in children.get(stack.pop(), []):
            if child not in out:
                out.add(child)
                stack.append(child)
    return out


def _branch_point(by_child, joint, stops: set[str]) -> str:
    """The chain link the branch holding ``joint`` leaves from."""
    link = joint[2]
    while link not in stops and link in by_child:
        link = by_child[link][2]
    return link


def _check_vehicle(name, root, joints, root_link) -> None:
    """Refuse a vehicle carrying an arm (see :data:`VEHICLE_MASS_RATIO`)."""
    if Path(name).suffix == ".urdf" or Path(name).is_file():
        return  # a URDF alone does not say that its base moves
    import example_robot_data

    loader = example_robot_data.ROBOTS.get(name)
    if loader is None or not getattr(loader, "free_flyer", False):
        return
    mass = {}
    for link in root.findall("link"):
        element = link.find("inertial/mass")
        mass[link.get("name")] = (
            float(element.get("value", 0.0)) if element is not None else 0.0
        )
    body, stack = {root_link}, [root_link]
    while stack:
        link = stack.pop()
        for j in joints:
            if j[2] == link and j[1] == "fixed" and j[3] not in body:
                body.add(j[3])
                stack.append(j[3])
    fixed = sum(mass.get(link, 0.0) for link in body)
    moving = sum(mass.values()) - fixed
    if fixed >= VEHICLE_MASS_RATIO * moving:
        ratio = fixed / max(moving, 1e-12)
        raise UnsupportedMacro(
            name,
            "example-robot-data loads it with a floating base and its body "
            f"({fixed:.3g} kg fixed to {root_link!r}) weighs {ratio:.3g}x the arm "
            f"it carries ({moving:.3g} kg): a vehicle, not a fixed-base arm",
        )
