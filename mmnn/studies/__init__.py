"""Studies: grids and Monte Carlo over scenario settings, on Dask, persisted.

``mmnn study STUDY.toml --out DIR`` (or :func:`study`) runs every point of
a study file's grid, every Monte Carlo sample and every decoupler, on a
local Dask cluster or an existing one, and keeps one row per run in
``DIR/results.parquet``; a rerun runs only what is missing. See
``docs/studies.md``.
"""

from importlib import import_module

#: Where each public name lives: imported on first use, so that a command
#: reaching for one module (the local cluster) does not import them all.
_MODULES = {
    "DISTRIBUTIONS": "draws",
    "Distribution": "draws",
    "ResultStore": "store",
    "RunSpec": "plan",
    "Study": "spec",
    "StudyError": "errors",
    "StudyRunsFailed": "errors",
    "load_study": "spec",
    "plan_runs": "plan",
    "run_row": "run",
    "study": "engine",
    "study_schema": "schema",
}

__all__ = [
    "DISTRIBUTIONS",
    "Distribution",
    "ResultStore",
    "RunSpec",
    "Study",
    "StudyError",
    "StudyRunsFailed",
    "load_study",
    "plan_runs",
    "run_row",
    "study",
    "study_schema",
]


def __getattr__(name: str):
    """The public names of :data:`__all__`, imported on first use."""
    if name in _MODULES:
        return getattr(import_module(f".{_MODULES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
