"""Figures and animations; a leaf: nothing in the core imports it."""

from .figures import paper_figures
from .meshcat_live import play_live
from .meshcat_recorder import record_html, record_result_dir
from .plots import plot_attenuation, plot_run
from .report import write_paper_report

__all__ = [
    "paper_figures",
    "play_live",
    "plot_attenuation",
    "plot_run",
    "record_html",
    "record_result_dir",
    "write_paper_report",
]
