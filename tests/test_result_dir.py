"""A result directory is read back with its own arm (:mod:`...result_dir`).

A scenario beside its own URDF — named like the shipped one, so that a
lookup that ignores where the scenario was lies would silently find the
shipped arm — is run for 0.2 s. ``mmnn view`` must rebuild that arm (the
mass matrix is the modified URDF's), and refuse once the URDF has changed
or is gone, naming the file and both hashes.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

import mmnn
from mmnn.cli import main
from mmnn.experiments import build_model, load_scenario, run_scenario
from mmnn.experiments.sweep import patched
from mmnn.visualization.meshcat_recorder import record_result_dir
from mmnn.visualization.result_dir import (
    ModelFileChanged,
    TwinMismatch,
    read_result_dir,
)

JOINTS = {
    "macro_joints": ("macro_joint",),
    "mini_joints": ("mini_joint_1", "mini_joint_2"),
}
Q = np.array([0.0, 0.6, -1.2])  # [rad], the scenarios' start


def heavier(text: str, mass: str) -> str:
    """The canonical URDF with mini_link_2 of another mass [kg]."""
    old = '<mass value="1.0"/>'
    assert text.count(old) == 1
    return text.replace(old, f'<mass value="{mass}"/>')


@pytest.fixture
def run_dir(tmp_path, planar_urdf_text, monkeypatch):
    """A 0.2 s run of experiment A on a mini with a 1.5 kg second link."""
    own = tmp_path / "scenario"
    own.mkdir()
    (own / "planar_macro_mini.urdf").write_text(heavier(planar_urdf_text, "1.5"))
    (own / "own.toml").write_text(
        'extends = "paper_a"\nname = "own"\n[model]\nurdf = "planar_macro_mini.urdf"\n'
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # relative names must not resolve from here
    scenario = patched(
        load_scenario(own / "own.toml"),
        {"duration": 0.2, "metrics_window": [0.0, 0.2]},
    )
    out = tmp_path / "run"
    run_scenario(scenario, out_dir=out)
    return out, own / "planar_macro_mini.urdf"


def test_view_rebuilds_the_arm_of_the_run(run_dir, tmp_path):
    """The arm read back is the scenario's own URDF, not the shipped one."""
    out, urdf = run_dir
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["model_files"]["urdf"]["path"] == str(urdf.resolve())
    result = read_result_dir(out)
    assert result.verified and result.twin is not None
    rebuilt = build_model(result.scenario).mass_matrix(Q)
    own = mmnn.MacroMiniModel.from_urdf(urdf, **JOINTS).mass_matrix(Q)
    shipped = mmnn.planar_macro_mini().mass_matrix(Q)
    np.testing.assert_allclose(rebuilt, own, rtol=1e-12)
    # the 0.5 kg difference changes the mini's inertia by far more than that
    assert np.abs(own - shipped).max() > 1e-2
    recording = record_result_dir(out, tmp_path / "view.html", fps=10.0)
    assert recording.path.is_file() and recording.twin


def test_view_refuses_a_urdf_changed_since_the_run(
    run_dir, tmp_path, planar_urdf_text, capsys
):
    """A changed URDF: ModelFileChanged naming the file and both sha256."""
    out, urdf = run_dir
    recorded = hashlib.sha256(urdf.read_bytes()).hexdigest()
    urdf.write_text(heavier(planar_urdf_text, "1.6"))
    now = hashlib.sha256(urdf.read_bytes()).hexdigest()
    html = tmp_path / "view.html"
    with pytest.raises(ModelFileChanged) as info:
        record_result_dir(out, html)
    message = str(info.value)
    assert str(urdf.resolve()) in message
    assert recorded in message and now in message
    assert not html.exists()

    assert main(["view", str(out), "--html", str(html)]) == 1
    err = capsys.readouterr().err
    assert "mmnn: error:" in err and recorded in err and "Traceback" not in err

    urdf.unlink()
    with pytest.raises(ModelFileChanged, match="is missing"):
        read_result_dir(out)


def test_a_twin_from_another_arm_is_refused(run_dir, tmp_path):
    """A twin whose metrics record other model files is not shown beside it."""
    out, _ = run_dir
    other = tmp_path / "other"
    scenario = patched(
        load_scenario("paper_a"), {"duration": 0.2, "metrics_window": [0.0, 0.2]}
    )
    run_scenario(scenario, baseline=False, out_dir=other)
    with pytest.raises(TwinMismatch, match="not the same arm"):
        read_result_dir(out, twin=other)
