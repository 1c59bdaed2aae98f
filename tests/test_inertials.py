"""Inertias are checked when a robot description loads (:mod:`mmnn.model.inertials`).

Each bad case edits one link of the shipped canonical URDF (or of the
spatial mini before it is attached to a UR5) and expects
:class:`~mmnn.model.inertials.InvalidInertia`, naming that link, from the
loader — not a run with another robot's numbers, not a divergence at the
first step. The shipped descriptions and a composed UR5 still load, with the
massless frames on fixed joints they hold.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import mmnn
from mmnn.cli import main
from mmnn.errors import ModelLoadError
from mmnn.model.inertials import InvalidInertia
from mmnn.model.loading import load_urdf_model
from mmnn.resources import urdf_dir

PLANAR_JOINTS = {
    "macro_joints": ("macro_joint",),
    "mini_joints": ("mini_joint_1", "mini_joint_2"),
}
# The inertial block of mini_link_1 in urdf/planar_macro_mini.urdf.
MASS_1 = '<mass value="2.0"/>'
INERTIA_1 = 'ixx="0.0001" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.015"'


def edited(text: str, old: str, new: str) -> str:
    """``text`` with its first ``old`` replaced (which must be there)."""
    assert old in text, old
    return text.replace(old, new, 1)


def write(tmp_path, text: str, name: str = "arm.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


BAD_LINK_1 = {
    "mass_nan": (MASS_1, '<mass value="nan"/>', "not a finite number"),
    "mass_word": (MASS_1, '<mass value="heavy"/>', "not a finite number"),
    "mass_zero": (MASS_1, '<mass value="0"/>', "massless"),
    "mass_negative": (MASS_1, '<mass value="-2.0"/>', "negative"),
    "izz_negative": (
        INERTIA_1,
        INERTIA_1.replace('izz="0.015"', 'izz="-0.015"'),
        "positive semi-definite",
    ),
    # eigenvalues of [[1e-4, 0.1], [0.1, 0.015]] in the xy block: one < 0
    "not_positive_definite": (
        INERTIA_1,
        INERTIA_1.replace('ixy="0"', 'ixy="0.1"'),
        "positive semi-definite",
    ),
    # izz = 0.015 > ixx + iyy = 0.0101: no mass distribution has these moments
    "triangle_inequality": (
        INERTIA_1,
        INERTIA_1.replace('iyy="0.015"', 'iyy="0.01"'),
        "triangle inequality",
    ),
    "izz_nan": (
        INERTIA_1,
        INERTIA_1.replace('izz="0.015"', 'izz="nan"'),
        "not a finite number",
    ),
    "izz_missing": (INERTIA_1, INERTIA_1.replace(' izz="0.015"', ""), "missing"),
}


@pytest.mark.parametrize("case", sorted(BAD_LINK_1))
def test_a_bad_inertia_is_refused_naming_the_link(case, planar_urdf_text, tmp_path):
    """Loading raises InvalidInertia naming mini_link_1 and what is wrong."""
    old, new, reason = BAD_LINK_1[case]
    path = write(tmp_path, edited(planar_urdf_text, old, new))
    with pytest.raises(InvalidInertia) as info:
        mmnn.MacroMiniModel.from_urdf(path, **PLANAR_JOINTS)
    message = str(info.value)
    assert "mini_link_1" in message and reason in message, message
    assert info.value.link.startswith("mini_link_1")
    assert isinstance(info.value, ModelLoadError)  # callers that catch it still do


def test_a_leaf_without_inertia_is_refused_naming_it(planar_urdf_text, tmp_path):
    """mini_link_2 without <inertial>: its joint moves nothing, so it is refused."""
    text = re.sub(
        r'(<link name="mini_link_2">)\s*<inertial>.*?</inertial>',
        r"\1",
        planar_urdf_text,
        count=1,
        flags=re.S,
    )
    assert text != planar_urdf_text
    path = write(tmp_path, text)
    with pytest.raises(InvalidInertia, match="mini_link_2") as info:
        load_urdf_model(path)
    assert "mini_joint_2" in str(info.value) and "massless" in str(info.value)


def test_an_origin_that_is_not_a_number_is_refused(planar_urdf_text, tmp_path):
    """A centre of mass at x = nan names the link and the origin."""
    text = edited(
        planar_urdf_text,
        '<origin xyz="0.15 0 0" rpy="0 0 0"/>\n      <mass value="2.0"/>',
        '<origin xyz="nan 0 0" rpy="0 0 0"/>\n      <mass value="2.0"/>',
    )
    with pytest.raises(InvalidInertia, match=r"mini_link_1.*origin xyz"):
        load_urdf_model(write(tmp_path, text))


def test_a_composed_arm_checks_the_mini_it_attaches(tmp_path):
    """A mini with mass="heavy" (or -1, or 0) is refused by assemble, naming it."""
    text = (urdf_dir() / "mini_spatial_3dof.urdf").read_text()
    first = re.search(r'<link name="([^"]+)">\s*<inertial>', text).group(1)
    for value, reason in (("heavy", "finite"), ("-1", "negative"), ("0", "massless")):
        bad = re.sub(r'<mass value="[^"]*"', f'<mass value="{value}"', text, count=1)
        mini = write(tmp_path, bad, f"mini_{value}.urdf")
        with pytest.raises(InvalidInertia) as info:
            mmnn.assemble("ur5", mini, "tool0", out_path=tmp_path / f"arm_{value}.urdf")
        assert first in str(info.value) and reason in str(info.value), info.value


def test_the_shipped_descriptions_and_a_composed_ur5_load():
    """Every shipped URDF and UR5 + spatial mini load; their masses are positive."""
    for path in sorted(urdf_dir().glob("*.urdf")):
        model, _ = load_urdf_model(path)
        masses = np.array([inertia.mass for inertia in model.inertias[1:]])
        assert np.all(masses > 0), (path.name, masses)
    arm = mmnn.assemble("ur5", "mini_spatial_3dof.urdf", "tool0")
    assert arm.nv == 9
    # the canonical arm's end_effector is a massless link on a fixed joint
    assert (
        '<link name="end_effector"/>'
        in (urdf_dir() / "planar_macro_mini.urdf").read_text()
    )
    assert mmnn.planar_macro_mini().end_effector == "end_effector"


def test_mmnn_run_refuses_a_scenario_whose_arm_has_a_bad_mass(
    planar_urdf_text, tmp_path, capsys
):
    """``mmnn run`` exits 1 with a message naming the link, not a result."""
    write(tmp_path, edited(planar_urdf_text, MASS_1, '<mass value="nan"/>'))
    scenario = tmp_path / "bad.toml"
    scenario.write_text(
        'extends = "paper_a"\nname = "bad"\n[model]\nurdf = "arm.urdf"\n'
    )
    out = tmp_path / "out"
    code = main(["run", str(scenario), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1
    assert "mini_link_1" in err and "nan" in err, err
    assert not (out / "metrics.json").exists()


FINGER = """
  <joint name="finger_joint" type="revolute">
    <parent link="mini_link_2"/>
    <child link="finger"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>
  <link name="finger">
    <inertial>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
</robot>"""


def test_a_locked_joint_merges_a_valid_body_and_names_a_bad_one(
    planar_urdf_text, tmp_path
):
    """A finger held by locked_joints: its mass joins mini_link_2's, or is refused."""

    def arm(mass: str):
        text = planar_urdf_text.replace("</robot>", FINGER.format(mass=mass))
        return write(tmp_path, text, f"finger_{mass}.urdf")

    locked = {"locked_joints": {"finger_joint": 0.0}}
    held = mmnn.MacroMiniModel.from_urdf(arm("0.05"), **PLANAR_JOINTS, **locked)
    plain = mmnn.planar_macro_mini()
    assert held.nv == 3
    # 50 g at 0.21 m from mini_joint_2: its inertia about that joint grows by
    # m r^2 = 0.05 x 0.21^2 = 2.2e-3 kg m^2 (plus 1e-6 of its own)
    q = np.zeros(3)
    grown = held.mass_matrix(q)[2, 2] - plain.mass_matrix(q)[2, 2]
    np.testing.assert_allclose(grown, 0.05 * 0.21**2 + 1e-6, rtol=1e-9)
    for mass in ("-0.05", "nan"):
        with pytest.raises(InvalidInertia, match="finger"):
            mmnn.MacroMiniModel.from_urdf(arm(mass), **PLANAR_JOINTS, **locked)
