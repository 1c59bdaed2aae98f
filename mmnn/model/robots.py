"""Find robot descriptions: a URDF path, a shipped URDF, or a library robot.

Library robots come from ``example-robot-data`` through its Python loaders,
offline (the data ships in the wheel).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import ModelLoadError, RobotNotFound
from ..resources import resolve_urdf


@dataclass(frozen=True)
class RobotDescription:
    """Where a robot's URDF and its meshes live.

    Attributes:
        name: what was asked for.
        urdf: the URDF file.
        package_dirs: directories that hold the ``package://`` packages.
        q_reference: the library's reference posture, if it has one [rad].
    """

    name: str
    urdf: Path
    package_dirs: tuple[Path, ...] = ()
    q_reference: tuple[float, ...] | None = None


def resolve_robot(name_or_path: str | Path) -> RobotDescription:
    """Locate a robot by URDF path, shipped URDF name, or library name.

    Raises:
        RobotNotFound: not a file, not shipped, and unknown to
            ``example-robot-data`` (the message lists the names it knows).
    """
    text = str(name_or_path)
    if text.endswith(".urdf") or Path(text).is_file():
        path = resolve_urdf(text)
        return RobotDescription(text, path, (path.parent, *path.parents[:3]))
    import example_robot_data

    if text not in example_robot_data.ROBOTS:
        raise RobotNotFound(text, example_robot_data.ROBOTS, "example-robot-data")
    try:
        loader = example_robot_data.ROBOTS[text]()
    except Exception as err:  # the loaders raise many kinds
        raise ModelLoadError(
            text, f"example-robot-data could not load it ({err})"
        ) from err
    urdf = Path(loader.df_path).resolve()
    root = Path(loader.model_path).resolve()
    q_ref = (
        tuple(float(x) for x in loader.robot.q0)
        if loader.robot.q0 is not None
        else None
    )
    # meshes are package://example-robot-data/robots/...: the package root is
    # two levels above the robots directory
    return RobotDescription(text, urdf, (root.parent.parent, root, root.parent), q_ref)
