"""Figures from results (matplotlib, imported here and nowhere below).

Every ``plot_*`` function takes ``ax=None`` (or ``axes=None``) and returns its handles;
every ``save_*`` function writes one result's figure set as PNG files and returns the paths.

Modules: :mod:`.tracking` (tracking and convergence per trial), :mod:`.comparison` (laws
compared per scenario), :mod:`.conditions` (the eq. 10 margins), :mod:`.certificate` (the
convergence certificate per trial pair), :mod:`.robust` (the robust certificate over its
parameter box), :mod:`.sweep` (sweep heatmaps and lines),
:mod:`.figure_sets` (the ``save_*`` functions, which only compose the others).
"""

from .certificate import plot_certificate, save_certificate_figure
from .comparison import plot_comparison, plot_comparison_grid
from .conditions import plot_conditions, save_conditions_figure
from .figure_sets import (
    save_comparison_figures,
    save_experiment_figures,
    save_paper_figures,
    save_sweep_figures,
)
from .robust import plot_axis_search, plot_robust_certificate, save_robust_figure
from .sweep import plot_sweep_heatmap, plot_sweep_lines, plot_sweep_side_by_side
from .tracking import plot_convergence, plot_final_tracking, plot_tracking

__all__ = [
    "plot_axis_search",
    "plot_certificate",
    "plot_comparison",
    "plot_comparison_grid",
    "plot_conditions",
    "plot_convergence",
    "plot_final_tracking",
    "plot_robust_certificate",
    "plot_sweep_heatmap",
    "plot_sweep_lines",
    "plot_sweep_side_by_side",
    "plot_tracking",
    "save_certificate_figure",
    "save_comparison_figures",
    "save_conditions_figure",
    "save_experiment_figures",
    "save_paper_figures",
    "save_robust_figure",
    "save_sweep_figures",
]
