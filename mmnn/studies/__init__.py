"""Studies: grids and Monte Carlo over scenario settings, on Dask, persisted.

``mmnn study STUDY.toml --out DIR`` (or :func:`study`) runs every point of
a study file's grid, every Monte Carlo sample and every decoupler, on a
local Dask cluster or an existing one, and keeps one row per run in
``DIR/results.parquet``; a rerun runs only what is missing. See
``docs/studies.md``.
"""

from .draws import DISTRIBUTIONS, Distribution
from .engine import study
from .errors import StudyError, StudyRunsFailed
from .plan import RunSpec, plan_runs
from .run import run_row
from .schema import study_schema
from .spec import Study, load_study
from .store import ResultStore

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
