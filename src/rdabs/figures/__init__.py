"""Plotting functions for the paper's Figures 1 and 2 and the comparison figure (matplotlib, Agg, no
pyplot).

Pure functions of plain data (DataFrames, :class:`rdabs.domains.MDP`) returning a
:class:`matplotlib.figure.Figure`; :func:`save_figure` writes the PDF and PNG atomically.
"""

from .comparison import comparison_figure
from .figure1 import figure1, frontier_xy, trace_xy
from .figure2 import figure2, sysadmin_frontier_xy
from .io import save_figure
from .schematics import draw_domain, draw_doorkey, draw_four_rooms, draw_sysadmin_ring, draw_taxi

__all__ = [
    "comparison_figure",
    "figure1",
    "figure2",
    "save_figure",
    "frontier_xy",
    "trace_xy",
    "sysadmin_frontier_xy",
    "draw_domain",
    "draw_four_rooms",
    "draw_taxi",
    "draw_doorkey",
    "draw_sysadmin_ring",
]
