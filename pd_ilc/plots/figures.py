"""The plot functions under their first 0.2 path; they live in their own modules now.

Kept so that ``from pd_ilc.plots.figures import plot_comparison`` still works; import them
from :mod:`pd_ilc.plots` instead (:mod:`.tracking`, :mod:`.comparison`,
:mod:`.conditions`, :mod:`.sweep`, :mod:`.figure_sets`).
"""

from .comparison import plot_comparison, plot_comparison_grid
from .conditions import plot_conditions
from .figure_sets import save_comparison_figures, save_paper_figures, save_sweep_figures
from .sweep import plot_sweep_heatmap, plot_sweep_lines, plot_sweep_side_by_side
from .tracking import plot_convergence, plot_final_tracking, plot_tracking

__all__ = [
    "plot_comparison",
    "plot_comparison_grid",
    "plot_conditions",
    "plot_convergence",
    "plot_final_tracking",
    "plot_sweep_heatmap",
    "plot_sweep_lines",
    "plot_sweep_side_by_side",
    "plot_tracking",
    "save_comparison_figures",
    "save_paper_figures",
    "save_sweep_figures",
]
