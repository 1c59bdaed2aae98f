"""Where the files shipped with mmnn live (URDFs, scenarios).

The URDFs sit at the top of the repository in ``urdf/``; a wheel carries them
as ``mmnn/_urdf``. Both places are searched, so an editable and a regular
install find the same files.
"""

from __future__ import annotations

from pathlib import Path

from .errors import ModelLoadError, ScenarioError

_PACKAGE_DIR = Path(__file__).resolve().parent


def urdf_dir() -> Path:
    """Directory that holds the URDFs shipped with mmnn."""
    for candidate in (_PACKAGE_DIR / "_urdf", _PACKAGE_DIR.parent / "urdf"):
        if candidate.is_dir():
            return candidate
    raise ModelLoadError("urdf/", "the URDF directory shipped with mmnn is missing")


def scenario_dir() -> Path:
    """Directory that holds the scenario files shipped with mmnn."""
    return _PACKAGE_DIR / "scenarios"


def resolve_urdf(name_or_path: str | Path) -> Path:
    """Return the path of a URDF given as a path or as a shipped file name.

    Args:
        name_or_path: an existing file path, or the name of a URDF shipped in
            ``urdf/`` (with or without the ``.urdf`` suffix).

    Raises:
        ModelLoadError: nothing by that name exists.
    """
    path = Path(name_or_path).expanduser()
    if path.is_file():
        return path.resolve()
    shipped = urdf_dir()
    for candidate in (shipped / path.name, shipped / f"{path.name}.urdf"):
        if candidate.is_file() and not path.is_absolute():
            return candidate
    available = sorted(p.name for p in shipped.glob("*.urdf"))
    raise ModelLoadError(
        name_or_path,
        f"no such file; shipped URDFs are: {', '.join(available)}",
    )


def resolve_scenario(name_or_path: str | Path) -> Path:
    """Return the path of a scenario given as a path or a shipped name.

    Raises:
        ScenarioError: nothing by that name exists.
    """
    path = Path(name_or_path).expanduser()
    if path.is_file():
        return path.resolve()
    if path.is_dir():
        raise ScenarioError(
            f"scenario {str(name_or_path)!r} is a directory, not a file"
        )
    for candidate in (scenario_dir() / path.name, scenario_dir() / f"{path.name}.toml"):
        if candidate.is_file() and not path.is_absolute():
            return candidate
    available = sorted(p.stem for p in scenario_dir().glob("*.toml"))
    raise ScenarioError(
        f"scenario {str(name_or_path)!r} not found: no such file, and not a "
        f"shipped scenario ({', '.join(available)})"
    )
