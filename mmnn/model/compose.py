"""Attach a mini arm to any macro: compose the URDFs, load the result.

:func:`assemble` takes a macro (URDF path or an ``example-robot-data`` name)
and a mini (URDF path), joins the mini's root link to a frame of the macro
with a fixed joint, and writes the combined arm as one URDF (via
``yourdfpy``) with every mesh path made absolute, so Pinocchio, meshcat or any
other tool loads it offline. Joint roles come from the composition: the
macro joints are the movable joints on the chain from the macro's root to
the attach frame, the mini joints are the mini's movable joints, and any
other movable macro joint (a gripper's fingers) is locked.

A ``continuous`` joint (an unbounded revolute joint: Pinocchio gives it
nq = 2, a cosine and a sine, and nv = 1) is written into the combined URDF
as a ``revolute`` joint (nq = nv = 1) about the same axis, with the same
origin, dynamics, effort and velocity limits (see
:func:`revolute_for_continuous`). The dynamics are identical; only the
angle's representation differs (one number instead of a point on the unit
circle), which is what every joint vector in mmnn is. mmnn enforces no
joint's position limits, so the angle stays unbounded in a simulation.
A joint named like a link (the SO-100's ``gripper``) is written as
``<name>_joint``: Pinocchio cannot reduce a model with two frames of one
name.
"""

from __future__ import annotations

import copy
import hashlib
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import FrameNotFound, InvalidParameter, ModelLoadError
from ..outputs import write_atomic
from ..resources import resolve_urdf
from .inertials import check_urdf_inertials
from .macro_mini import MacroMiniModel, lock_joints
from .robots import RobotDescription, resolve_robot

if TYPE_CHECKING:  # imported where used: trimesh and scipy.spatial, about 0.9 s
    import yourdfpy

_MOVABLE = ("revolute", "continuous", "prismatic")

#: Position limits written for a ``continuous`` joint made ``revolute`` when
#: its URDF states none [rad]: one turn either way (Kinova's URDF states the
#: same); informative only, since mmnn enforces no position limit.
CONTINUOUS_LIMIT = 2.0 * np.pi


@dataclass(frozen=True)
class Placement:
    """Pose of the mini's root link in the attach frame.

    Attributes:
        xyz: translation [m].
        rpy: roll, pitch, yaw [rad] (URDF convention, fixed axes x-y-z).
    """

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def matrix(self) -> np.ndarray:
        """Homogeneous transform, (4, 4)."""
        placement = pin.SE3(pin.rpy.rpyToMatrix(*self.rpy), np.array(self.xyz, float))
        return placement.homogeneous

    def se3(self) -> pin.SE3:
        """As a Pinocchio SE3."""
        return pin.SE3(pin.rpy.rpyToMatrix(*self.rpy), np.array(self.xyz, float))


@dataclass(frozen=True)
class Composition:
    """Result of composing a macro and a mini URDF.

    Attributes:
        urdf: the combined URDF file.
        macro_joints: movable joints from the macro's root to the attach frame.
        mini_joints: the mini's movable joints.
        locked_joints: other movable macro joints, with the position they are
            held at [rad].
        end_effector: the task frame (a link of the mini).
        macro: the macro's description.
        mini_urdf: the mini's URDF.
        attach_frame: the macro link the mini is attached to.
        placement: pose of the mini's root in the attach frame.
        continuous_joints: the joints that were ``continuous`` in their URDF,
            written as ``revolute`` (see :func:`revolute_for_continuous`).
        renamed_joints: joints renamed because a link has their name
            (``{old: new}``; see :func:`_rename_link_named_joints`).
    """

    urdf: Path
    macro_joints: tuple[str, ...]
    mini_joints: tuple[str, ...]
    locked_joints: dict
    end_effector: str
    macro: RobotDescription
    mini_urdf: Path
    attach_frame: str
    placement: Placement
    continuous_joints: tuple[str, ...] = ()
    renamed_joints: dict = field(default_factory=dict)


def assemble(
    macro: str | Path,
    mini: str | Path,
    attach_frame: str,
    placement: Placement | None = None,
    end_effector: str | None = None,
    task: str = "xyz",
    out_path: str | Path | None = None,
) -> MacroMiniModel:
    """Attach ``mini`` to ``macro`` at ``attach_frame`` and load the arm.

    Args:
        macro: URDF path, shipped URDF name, or ``example-robot-data`` name
            (``"ur5"``, ``"panda"``, ...).
        mini: URDF path or shipped URDF name (e.g. ``mini_spatial_3dof.urdf``).
        attach_frame: a link of the macro (e.g. ``"tool0"``, ``"panda_link8"``).
        placement: pose of the mini's root link in that frame.
        end_effector: the task frame; by default the mini's single leaf link.
        task: ``"xyz"`` or ``"xy"``.
        out_path: where to write the combined URDF; by default a file in the
            system's temporary directory named after the inputs.

    Returns:
        The combined :class:`MacroMiniModel` (its ``urdf_path`` is the
        combined file).

    Raises:
        RobotNotFound: the macro name is unknown to ``example-robot-data``.
        FrameNotFound: ``attach_frame`` (or ``end_effector``) does not exist;
            the message lists the links that do.
        InvalidParameter: the mini has no movable joint, or the task is
            larger than the mini's DOF.
    """
    composition = compose_urdf(
        macro, mini, attach_frame, placement, end_effector, out_path
    )
    return MacroMiniModel.from_urdf(
        composition.urdf,
        macro_joints=composition.macro_joints,
        mini_joints=composition.mini_joints,
        end_effector=composition.end_effector,
        task=task,
        locked_joints=composition.locked_joints or None,
    )


def compose_urdf(
    macro: str | Path,
    mini: str | Path,
    attach_frame: str,
    placement: Placement | None = None,
    end_effector: str | None = None,
    out_path: str | Path | None = None,
) -> Composition:
    """Write the combined URDF and work out the joint roles (see :func:`assemble`)."""
    import yourdfpy

    placement = placement or Placement()
    macro_desc = resolve_robot(macro)
    mini_path = resolve_urdf(mini)
    macro_urdf = _load(macro_desc.urdf, macro_desc.package_dirs)
    mini_urdf = _load(mini_path, (mini_path.parent,))
    macro_robot, mini_robot = macro_urdf.robot, copy.deepcopy(mini_urdf.robot)

    links = [link.name for link in macro_robot.links]
    if attach_frame not in links:
        raise FrameNotFound(
            attach_frame, links, f"the links of macro {macro_desc.name!r}"
        )
    mini_joints = [j.name for j in mini_robot.joints if j.type in _MOVABLE]
    if not mini_joints:
        raise InvalidParameter(
            "mini", str(mini_path), "the mini URDF has no movable joint"
        )
    _rename_clashes(macro_robot, mini_robot)
    continuous = revolute_for_continuous(macro_robot) + revolute_for_continuous(
        mini_robot
    )
    renamed = _rename_link_named_joints(macro_robot, mini_robot)
    mini_joints = [j.name for j in mini_robot.joints if j.type in _MOVABLE]
    end_effector = end_effector or _leaf_link(mini_robot, mini_path)
    if end_effector not in [link.name for link in mini_robot.links]:
        raise FrameNotFound(
            end_effector, [link.name for link in mini_robot.links], "the mini's links"
        )
    attach = yourdfpy.Joint(
        name=f"{attach_frame}_to_{mini_urdf.base_link}",
        type="fixed",
        parent=attach_frame,
        child=_root_link(mini_robot),
        origin=placement.matrix(),
    )
    combined = yourdfpy.Robot(
        name=f"{macro_robot.name}_with_{mini_robot.name}",
        links=list(macro_robot.links) + list(mini_robot.links),
        joints=[*list(macro_robot.joints), attach, *list(mini_robot.joints)],
        materials=_merge_materials(macro_robot.materials, mini_robot.materials),
    )
    _absolute_meshes(
        combined, macro_desc.urdf.parent, macro_desc.package_dirs, mini_path.parent
    )
    path = (
        Path(out_path)
        if out_path is not None
        else _default_path(macro_desc, mini_path, attach_frame, placement)
    )
    urdf = yourdfpy.URDF(robot=combined, build_scene_graph=False, load_meshes=False)
    try:
        write_atomic(path, lambda temporary: urdf.write_xml_file(str(temporary)))
    except OSError as err:
        raise ModelLoadError(
            path, f"cannot write the composed URDF there ({err.strerror or err})"
        ) from err
    chain = _chain_joints(macro_robot, attach_frame)
    macro_joints = [j.name for j in chain if j.type in _MOVABLE]
    locked = {
        j.name: _hold_position(j)
        for j in macro_robot.joints
        if j.type in _MOVABLE and j.name not in macro_joints and j.mimic is None
    }
    for j in macro_robot.joints:  # mimic joints follow their leader: hold them too
        if j.type in _MOVABLE and j.mimic is not None and j.name not in macro_joints:
            locked[j.name] = _hold_position(j)
    return Composition(
        urdf=path,
        macro_joints=tuple(macro_joints),
        mini_joints=tuple(mini_joints),
        locked_joints=locked,
        end_effector=end_effector,
        macro=macro_desc,
        mini_urdf=mini_path,
        attach_frame=attach_frame,
        placement=placement,
        continuous_joints=tuple(continuous),
        renamed_joints=renamed,
    )


def append_with_pinocchio(
    macro: str | Path,
    mini: str | Path,
    attach_frame: str,
    placement: Placement | None = None,
    locked_joints: Mapping[str, float] | None = None,
) -> pin.Model:
    """The same arm built by Pinocchio's ``appendModel`` (for cross-checks)."""
    placement = placement or Placement()
    macro_desc = resolve_robot(macro)
    macro_model = pin.buildModelFromUrdf(str(macro_desc.urdf))
    mini_model = pin.buildModelFromUrdf(str(resolve_urdf(mini)))
    frame = macro_model.getFrameId(attach_frame, pin.BODY)
    if frame >= macro_model.nframes:
        raise FrameNotFound(attach_frame, [f.name for f in macro_model.frames], "macro")
    model = pin.appendModel(macro_model, mini_model, frame, placement.se3())
    if locked_joints:
        model = lock_joints(model, locked_joints)
    return model


def revolute_for_continuous(robot) -> list[str]:
    """Make every ``continuous`` joint of a yourdfpy robot ``revolute``, in place.

    A continuous joint is a revolute joint without position limits;
    Pinocchio represents its angle by (cos, sin) (nq = 2, nv = 1), while
    every joint vector of mmnn holds one angle per joint (nq = nv = 1). The
    joint keeps its axis, origin, dynamics, effort and velocity limits; its
    position limits are the URDF's own when it states an interval (they are
    ignored for a continuous joint), else +-:data:`CONTINUOUS_LIMIT`. Both
    models have the same mass matrix, bias forces and kinematics at equal
    angles; mmnn enforces no position limit, so nothing else changes.

    Returns:
        The names of the joints changed.
    """
    import yourdfpy

    changed = []
    for joint in robot.joints:
        if joint.type != "continuous":
            continue
        old = joint.limit or yourdfpy.Limit()
        lower, upper = old.lower, old.upper
        if lower is None or upper is None or not lower < upper:
            lower, upper = -CONTINUOUS_LIMIT, CONTINUOUS_LIMIT
        effort = 0.0 if old.effort is None else old.effort
        velocity = 0.0 if old.velocity is None else old.velocity
        joint.type = "revolute"
        joint.limit = yourdfpy.Limit(effort, velocity, float(lower), float(upper))
        changed.append(joint.name)
    return changed


# -- helpers -----------------------------------------------------------------


def _load(path: Path, package_dirs: Sequence[Path]) -> yourdfpy.URDF:
    import yourdfpy

    check_urdf_inertials(path)  # names the link yourdfpy would not
    try:
        return yourdfpy.URDF.load(
            str(path),
            build_scene_graph=False,
            load_meshes=False,
            filename_handler=lambda name: _resolve_filename(
                name, path.parent, package_dirs
            ),
        )
    except Exception as err:  # yourdfpy raises lxml, ValueError, its own errors
        raise ModelLoadError(path, f"yourdfpy could not parse it ({err})") from err


def _resolve_filename(name: str, base: Path, package_dirs: Sequence[Path]) -> str:
    """Absolute path of a mesh reference (package://, file://, relative)."""
    if name.startswith("package://"):
        rest = name[len("package://") :]
        for root in package_dirs:
            candidate = Path(root) / rest
            if candidate.exists():
                return str(candidate.resolve())
        return name
    if name.startswith("file://"):
        return name[len("file://") :]
    candidate = Path(name)
    return str(candidate if candidate.is_absolute() else (base / candidate).resolve())


def _absolute_meshes(robot, macro_base, macro_dirs, mini_base) -> None:
    for link in robot.links:
        for element in list(link.visuals) + list(link.collisions):
            mesh = element.geometry.mesh if element.geometry is not None else None
            if mesh is None or mesh.filename is None:
                continue
            resolved = _resolve_filename(mesh.filename, macro_base, macro_dirs)
            if resolved == mesh.filename and not Path(resolved).is_absolute():
                resolved = _resolve_filename(mesh.filename, mini_base, (mini_base,))
            mesh.filename = resolved


def _root_link(robot) -> str:
    children = {j.child for j in robot.joints}
    roots = [link.name for link in robot.links if link.name not in children]
    if len(roots) != 1:
        raise ModelLoadError(robot.name, f"expected one root link, found {roots}")
    return roots[0]


def _leaf_link(robot, path: Path) -> str:
    parents = {j.parent for j in robot.joints}
    leaves = [link.name for link in robot.links if link.name not in parents]
    if len(leaves) != 1:
        raise InvalidParameter(
            "end_effector",
            None,
            f"the mini {path.name} has leaf links {leaves}; name one",
        )
    return leaves[0]


def _chain_joints(robot, link: str) -> list:
    by_child = {j.child: j for j in robot.joints}
    chain = []
    while link in by_child:
        joint = by_child[link]
        chain.append(joint)
        link = joint.parent
    return chain[::-1]


def _hold_position(joint) -> float:
    lower = (
        joint.limit.lower
        if joint.limit is not None and joint.limit.lower is not None
        else 0.0
    )
    upper = (
        joint.limit.upper
        if joint.limit is not None and joint.limit.upper is not None
        else 0.0
    )
    return float(min(max(0.0, lower), upper)) if upper >= lower else 0.0


def _rename_link_named_joints(*robots, suffix: str = "_joint") -> dict[str, str]:
    """Rename each joint that has a link's name: ``NAME`` becomes ``NAME_joint``.

    URDF allows a joint and a link of the same name (the SO-100's
    ``gripper``), but Pinocchio then has two frames of that name and its
    ``buildReducedModel`` (locked joints, the macro's and the mini's own
    models) refuses them. Mimic references follow the new names.

    Returns:
        ``{old: new}`` for the joints renamed.
    """
    links = {link.name for robot in robots for link in robot.links}
    taken = links | {j.name for robot in robots for j in robot.joints}
    renamed = {}
    for robot in robots:
        for joint in robot.joints:
            if joint.name in links:
                new = joint.name + suffix
                while new in taken:
                    new += "_"
                taken.add(new)
                renamed[joint.name] = new
                joint.name = new
    for robot in robots:
        for joint in robot.joints:
            if joint.mimic is not None and joint.mimic.joint in renamed:
                joint.mimic.joint = renamed[joint.mimic.joint]
    return renamed


def _rename_clashes(macro_robot, mini_robot, prefix: str = "mini_") -> None:
    taken_links = {link.name for link in macro_robot.links}
    taken_joints = {j.name for j in macro_robot.joints}
    renamed = {}
    for link in mini_robot.links:
        if link.name in taken_links:
            renamed[link.name] = prefix + link.name
            link.name = renamed[link.name]
    for joint in mini_robot.joints:
        joint.parent = renamed.get(joint.parent, joint.parent)
        joint.child = renamed.get(joint.child, joint.child)
        if joint.name in taken_joints:
            joint.name = prefix + joint.name


def _merge_materials(first, second) -> list:
    seen, out = set(), []
    for material in list(first) + list(second):
        if material.name not in seen:
            seen.add(material.name)
            out.append(material)
    return out


def cache_dir() -> Path:
    """The per-user directory where composed URDFs are written.

    ``$MMNN_CACHE_DIR`` if set; else the platform's user cache directory:
    ``$XDG_CACHE_HOME/mmnn`` or ``~/.cache/mmnn`` on Linux,
    ``~/Library/Caches/mmnn`` on macOS, ``%LOCALAPPDATA%/mmnn/cache`` on
    Windows. Never a directory shared by every user.
    """
    explicit = os.environ.get("MMNN_CACHE_DIR")
    if explicit:
        return Path(explicit).expanduser()
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or str(Path.home() / "AppData/Local")
        return Path(base) / "mmnn" / "cache"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches" / "mmnn"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "mmnn"


def _default_path(
    macro: RobotDescription, mini: Path, frame: str, placement: Placement
) -> Path:
    key = f"{macro.urdf}|{mini}|{frame}|{placement.xyz}|{placement.rpy}"
    digest = hashlib.sha1(key.encode()).hexdigest()[:10]
    name = f"{Path(macro.urdf).stem}_{mini.stem}_{digest}.urdf"
    return cache_dir() / "composed" / name
