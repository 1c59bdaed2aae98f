"""The macro/mini knowledge boundary, in the import graph.

The mini's controller and every decoupler may know the mini's own model and
the measurements, never the full model: nothing in ``mmnn.controllers`` or
``mmnn.networks`` imports :class:`mmnn.MacroMiniModel` (or the coupling it
computes, the plant, or the privileged references). The simulator drives
the pieces through the interfaces of :mod:`mmnn.interfaces` only.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import mmnn

PACKAGE = Path(mmnn.__file__).parent

#: What a controller or decoupler must never import.
FORBIDDEN_NAMES = {"MacroMiniModel", "CouplingResidual", "ArmPlant", "lock_joints"}
FORBIDDEN_MODULES = (
    "baselines",
    "simulation",
    "experiments",
    "decouplers",
    "model.macro_mini",
)


def _imports(path: Path):
    """(module, name) for every import in a source file, module relative-resolved."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            module = ("." * node.level) + (node.module or "")
            for alias in node.names:
                yield module, alias.name
        elif isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, alias.name


def _sources(subpackage: str):
    return sorted((PACKAGE / subpackage).glob("*.py"))


@pytest.mark.parametrize("subpackage", ["controllers", "networks", "estimators"])
def test_controllers_and_networks_never_import_the_full_model(subpackage):
    """No module of the mini's side imports MacroMiniModel or what holds it."""
    offending = []
    for path in _sources(subpackage):
        for module, name in _imports(path):
            bare = module.lstrip(".")
            if name in FORBIDDEN_NAMES or any(
                bare == f or bare.startswith(f + ".") or bare.endswith("." + f)
                for f in FORBIDDEN_MODULES
            ):
                offending.append(f"{path.name}: from {module} import {name}")
    assert not offending, offending
    assert _sources(subpackage), "no sources found"


def test_the_check_would_catch_an_import_of_the_full_model(tmp_path):
    """The parser sees a relative import of MacroMiniModel (the test can fail)."""
    bad = tmp_path / "bad.py"
    bad.write_text("from ..model import MacroMiniModel\n")
    assert ("..model", "MacroMiniModel") in set(_imports(bad))


def test_privileged_references_live_in_baselines():
    """The oracle and the floor are in mmnn.baselines, not among the controllers."""
    import mmnn.baselines as baselines
    import mmnn.controllers as controllers

    assert {"OracleDecoupler", "SensorLimitedFloor"} <= set(baselines.__all__)
    assert not {"OracleDecoupler", "SensorLimitedFloor"} & set(controllers.__all__)
    assert not (PACKAGE / "controllers" / "oracle.py").exists()
    assert not (PACKAGE / "controllers" / "floor.py").exists()


def test_the_simulator_uses_only_the_interfaces():
    """simulation/simulator.py imports no controller, model, network or baseline."""
    path = PACKAGE / "simulation" / "simulator.py"
    allowed = {
        "..interfaces",
        "..errors",
        "..disturbances",  # the default: no disturbance
        "..sensors",  # the default: the ideal sensor
        ".._validation",
        ".recorder",
        "__future__",
        "math",
        "time",
        "collections.abc",
        "numpy",
    }
    modules = {module for module, _ in _imports(path)}
    assert modules <= allowed, modules - allowed


@pytest.mark.parametrize("name", ["paper_a_realistic", "ur5_rtde"])
def test_a_deployed_controller_holds_only_the_minis_model(name):
    """Controller.from_scenario: nothing reachable from it is the full arm.

    Every object reachable through the controller's attributes (lists,
    tuples, dicts included) is walked: no MacroMiniModel, no plant, and
    every Pinocchio model in it is the mini's own (the macro's joints as
    massless kinematics, the mini's links: the mini's mass, not the arm's).
    """
    import numpy as np
    import pinocchio as pin

    from mmnn import Controller, MacroMiniModel
    from mmnn.experiments import build_model, load_scenario
    from mmnn.simulation import ArmPlant

    def mass(model) -> float:
        return sum(inertia.mass for inertia in model.inertias)

    controller = Controller.from_scenario(name)
    seen, stack, models = set(), [controller], []
    while stack:
        obj = stack.pop()
        if id(obj) in seen or isinstance(obj, np.ndarray | str | bytes | int | float):
            continue
        seen.add(id(obj))
        assert not isinstance(obj, MacroMiniModel | ArmPlant), type(obj)
        if isinstance(obj, pin.Model):
            models.append(obj)
            continue
        if isinstance(obj, dict):
            stack.extend(obj.values())
        elif isinstance(obj, list | tuple | set):
            stack.extend(obj)
        elif hasattr(obj, "__dict__"):
            stack.extend(vars(obj).values())
    assert models, "the controller holds the mini's model"
    arm = mass(build_model(load_scenario(name)).pinocchio_model)
    masses = {mass(model) for model in models}
    assert len(masses) == 1 and 0.0 < masses.pop() < 0.5 * arm
