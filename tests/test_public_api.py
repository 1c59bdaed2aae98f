"""The public API: every exported name exists, and each ``__all__`` is sorted.

"Sorted" is the isort-style order ruff's RUF022 enforces and the package
follows: SCREAMING_CASE constants first, then CamelCase classes, then the
rest, each group in natural order. Also the layering of STYLE.md: only
:mod:`mmnn.model` imports Pinocchio, only :mod:`mmnn.visualization`
imports matplotlib or meshcat.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

import mmnn

PACKAGE_DIR = Path(mmnn.__file__).resolve().parent
SUBPACKAGES = sorted(
    f"mmnn.{info.name}" for info in pkgutil.iter_modules(mmnn.__path__) if info.ispkg
)


def isort_key(name: str) -> tuple:
    """RUF022's isort-style key: (casing class, natural-order parts)."""
    if name.isupper() or (name.upper() == name and any(c.isalpha() for c in name)):
        group = 0  # SCREAMING_SNAKE_CASE
    elif name[:1].isupper():
        group = 1  # CamelCase
    else:
        group = 2
    parts = tuple(
        (0, int(chunk), "") if chunk.isdigit() else (1, 0, chunk)
        for chunk in re.split(r"(\d+)", name)
        if chunk
    )
    return group, parts


def test_isort_key_orders_constants_classes_then_functions():
    """The key itself: TASKS < CouplingResidual < RK4 < RK10 < lock_joints."""
    names = [
        "lock_joints",
        "RK10Integrator",
        "TASKS",
        "CouplingResidual",
        "RK4Integrator",
    ]
    assert sorted(names, key=isort_key) == [
        "TASKS",
        "CouplingResidual",
        "RK4Integrator",
        "RK10Integrator",
        "lock_joints",
    ]


def test_subpackages_are_found():
    """The discovery sees the package's subpackages (the tests below are not empty)."""
    for name in ("mmnn.model", "mmnn.controllers", "mmnn.networks", "mmnn.simulation"):
        assert name in SUBPACKAGES


@pytest.mark.parametrize("module_name", ["mmnn", *SUBPACKAGES])
def test_every_exported_name_exists(module_name):
    """Each name in ``__all__`` is an attribute of the (sub)package, once."""
    module = importlib.import_module(module_name)
    exported = getattr(module, "__all__", None)
    assert exported is not None, f"{module_name} has no __all__"
    assert exported, f"{module_name}.__all__ is empty"
    missing = [name for name in exported if not hasattr(module, name)]
    assert not missing, f"{module_name}.__all__ lists missing names {missing}"
    assert len(set(exported)) == len(exported), f"duplicates in {module_name}.__all__"
    namespace: dict = {}
    exec(f"from {module_name} import *", namespace)
    assert set(exported) <= namespace.keys()


@pytest.mark.parametrize("module_name", ["mmnn", *SUBPACKAGES])
def test_all_is_sorted(module_name):
    """``__all__`` is in isort-style order (RUF022)."""
    exported = list(importlib.import_module(module_name).__all__)
    assert exported == sorted(exported, key=isort_key)


def test_version_is_a_release_string():
    """``mmnn.__version__`` looks like a PEP 440 release (N.N[.N]...)."""
    assert re.fullmatch(r"\d+\.\d+(\.\d+)*([ab]|rc)?\d*(\.dev\d+)?", mmnn.__version__)


def imported_top_modules(path: Path) -> set[str]:
    """Top-level module names a source file imports."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def sources_outside(subpackage: str) -> list[Path]:
    return sorted(
        path
        for path in PACKAGE_DIR.rglob("*.py")
        if subpackage not in path.relative_to(PACKAGE_DIR).parts[:1]
    )


def test_only_the_model_layer_imports_pinocchio():
    """Controllers, networks, simulator... receive numbers, not Pinocchio objects."""
    offenders = [
        str(path.relative_to(PACKAGE_DIR))
        for path in sources_outside("model")
        if "pinocchio" in imported_top_modules(path)
    ]
    assert not offenders


def test_only_visualization_imports_plotting_libraries():
    """Visualization is a leaf: core modules never import matplotlib or meshcat."""
    offenders = [
        str(path.relative_to(PACKAGE_DIR))
        for path in sources_outside("visualization")
        if imported_top_modules(path) & {"matplotlib", "meshcat"}
    ]
    assert not offenders


#: What the command line and the runs' module leave for first use: each costs
#: a process (the command, every worker) 0.1-1 s of import, and a command that
#: does not use it should not pay for it.
IMPORTED_ON_FIRST_USE = (
    "distributed",
    "matplotlib",
    "meshcat",
    "pyarrow",
    "scipy.cluster",
    "scipy.signal",
    "scipy.stats",
    "trimesh",
    "yourdfpy",
)


def test_the_command_line_imports_heavy_modules_on_first_use():
    """``import mmnn.cli`` (every command's start) loads none of them."""
    probe = (
        "import sys, mmnn.cli, mmnn.experiments.paper; "
        f"print(sorted(set({IMPORTED_ON_FIRST_USE!r}) & set(sys.modules)))"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    )
    assert done.stdout.strip() == "[]", done.stdout
