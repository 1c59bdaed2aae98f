"""What the ``mmnn`` command does, as library functions.

Each command of the CLI is one call here, with its files written the same
way (staged and committed atomically) and a result that says what was
done:

- :func:`run`: one scenario (and its no-decoupler twin), its figures and
  animation;
- :func:`paper`: the paper's experiments with every decoupler, the figures,
  the summary and the report;
- :func:`study_report`: a study file's runs on Dask, its figures and index;
- :func:`sweep_frequency`: attenuation against the disturbance's frequency;
- :func:`view`: a result directory as a meshcat animation, or live;
- :func:`cell`: a complete scenario for a mini on any serial macro;
- :func:`tune`: the league's tuning for any scenarios, its tuned scenario
  and table.
- :func:`serve`, :func:`control`: the two sides of the real loop, in
  wall-clock time (``docs/real-loop.md``).

This package is a leaf beside the CLI: the library's core never imports it.
"""

from importlib import import_module

_MODULES = {
    "CellOutcome": "_cell",
    "ControlOutcome": "_realtime",
    "ServeOutcome": "_realtime",
    "PaperOutcome": "_paper",
    "RunOutcome": "_run",
    "StudyOutcome": "_study",
    "SweepOutcome": "_sweep",
    "TuneRunOutcome": "_tune",
    "cell": "_cell",
    "control": "_realtime",
    "paper": "_paper",
    "run": "_run",
    "serve": "_realtime",
    "study_report": "_study",
    "sweep_frequency": "_sweep",
    "tune": "_tune",
    "view": "_view",
}

__all__ = sorted(_MODULES)


def __getattr__(name: str):
    """Each workflow imported on first use (they bring in plotting, Dask)."""
    if name in _MODULES:
        return getattr(import_module(f".{_MODULES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
