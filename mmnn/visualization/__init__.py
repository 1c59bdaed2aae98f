"""Figures and animations; a leaf: nothing in the core imports it."""

from .figures import paper_figures
from .plots import plot_attenuation, plot_run

__all__ = ["paper_figures", "plot_attenuation", "plot_run"]
