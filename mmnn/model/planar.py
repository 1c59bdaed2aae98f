"""The paper's canonical arm: a 1-DOF macro carrying a 2-DOF planar mini."""

from __future__ import annotations

from .macro_mini import MacroMiniModel

#: Shipped URDF of the canonical arm (``urdf/planar_macro_mini.urdf``).
PLANAR_URDF = "planar_macro_mini.urdf"

#: Joint split of the canonical arm.
PLANAR_MACRO_JOINTS = ("macro_joint",)
PLANAR_MINI_JOINTS = ("mini_joint_1", "mini_joint_2")

#: Link parameters of the canonical arm: lengths [m] and masses [kg].
PLANAR_LENGTHS = (1.0, 0.3, 0.2)
PLANAR_MASSES = (20.0, 2.0, 1.0)


def planar_macro_mini() -> MacroMiniModel:
    """Load the paper's 1+2 planar macro-mini arm (task: world x, y)."""
    return MacroMiniModel.from_urdf(
        PLANAR_URDF,
        macro_joints=PLANAR_MACRO_JOINTS,
        mini_joints=PLANAR_MINI_JOINTS,
        end_effector="end_effector",
        task="xy",
    )
