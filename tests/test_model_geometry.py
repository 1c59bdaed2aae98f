"""Visual geometry as plain numbers (:mod:`mmnn.model.geometry`).

The shapes are the URDF's ``<visual>`` elements; their world poses agree
with the model's own frame placements and with the planar arm's closed-form
kinematics.
"""

from __future__ import annotations

import numpy as np
import pytest

from mmnn import MacroMiniModel
from mmnn.errors import ModelLoadError
from mmnn.experiments import build_model, load_scenario
from mmnn.model.geometry import VisualGeometry

# urdf/planar_macro_mini.urdf: (link, radius [m], length [m], parent joint)
PLANAR_VISUALS = [
    ("base_link", 0.06, 0.05, "universe"),
    ("macro_link", 0.04, 1.0, "macro_joint"),
    ("mini_link_1", 0.02, 0.3, "mini_joint_1"),
    ("mini_link_2", 0.015, 0.2, "mini_joint_2"),
]


def test_planar_shapes_are_the_urdf_visuals(model):
    """Four cylinders with the URDF's sizes, colours and parent joints."""
    geometry = VisualGeometry(model)
    assert len(geometry) == len(PLANAR_VISUALS)
    for shape, (link, radius, length, joint) in zip(
        geometry.shapes, PLANAR_VISUALS, strict=True
    ):
        assert shape.name.startswith(link)
        assert shape.kind == "cylinder"
        np.testing.assert_allclose(shape.size, (radius, length), rtol=1e-12)
        assert shape.parent_joint == joint
        assert shape.fixed == (joint == "universe")
        assert shape.mesh_path is None
        assert 0.0 <= min(shape.rgba) and max(shape.rgba) <= 1.0
    # the mini's first link is "mini_blue" (0.20 0.45 0.80 1.0)
    np.testing.assert_allclose(
        geometry.shapes[2].rgba, (0.2, 0.45, 0.8, 1.0), atol=1e-6
    )


def test_world_poses_match_frames_and_closed_form(model):
    """Pose = link frame x local placement; link centres by planar kinematics."""
    geometry = VisualGeometry(model)
    rng = np.random.default_rng(4)
    lengths = (1.0, 0.3, 0.2)  # [m]
    for q in rng.uniform(-1.5, 1.5, size=(5, 3)):
        poses = geometry.transforms(q)
        assert poses.shape == (4, 4, 4)
        for shape, pose in zip(geometry.shapes[1:], poses[1:], strict=True):
            link = shape.name.rsplit("_", 1)[0]
            rotation, position = model.frame_placement(q, link)
            frame = np.eye(4)
            frame[:3, :3], frame[:3, 3] = rotation, position
            np.testing.assert_allclose(pose, frame @ shape.placement, atol=1e-12)
        # the visual of link i sits at its mid-length, in the plane z = 0
        angles = np.cumsum(q)
        joints = np.concatenate(
            [
                [0.0],
                np.cumsum(
                    [lk * np.exp(1j * a) for lk, a in zip(lengths, angles, strict=True)]
                ),
            ]
        )
        for i in range(3):
            mid = joints[i] + 0.5 * lengths[i] * np.exp(1j * angles[i])
            np.testing.assert_allclose(
                poses[i + 1][:3, 3], [mid.real, mid.imag, 0.0], atol=1e-12
            )
    np.testing.assert_allclose(
        geometry.transforms_along(np.zeros((2, 3))),
        np.array([geometry.transforms(np.zeros(3))] * 2),
    )


def test_composed_arm_shapes_point_at_existing_meshes():
    """UR5 + mini: the UR5's links are Collada meshes with their own materials."""
    model = build_model(load_scenario("ur5_spatial_sinusoid"))
    geometry = VisualGeometry(model)
    meshes = [s for s in geometry.shapes if s.kind == "mesh"]
    assert len(meshes) == 7  # base, shoulder, upper arm, forearm, 3 wrists
    for shape in meshes:
        assert shape.mesh_path.is_absolute() and shape.mesh_path.is_file()
        assert shape.mesh_path.suffix == ".dae"
        assert shape.mesh_material
    assert {s.kind for s in geometry.shapes} == {"mesh", "cylinder", "sphere"}
    assert geometry.transforms(
        load_scenario("ur5_spatial_sinusoid").initial.q
    ).shape == (
        len(geometry),
        4,
        4,
    )


def test_model_without_urdf_is_refused(model):
    """A model built from a Pinocchio object has no visuals to show."""
    bare = MacroMiniModel(
        model._model, model.macro_joints, model.mini_joints, model.end_effector
    )
    with pytest.raises(ModelLoadError, match="not built from a URDF"):
        VisualGeometry(bare)
