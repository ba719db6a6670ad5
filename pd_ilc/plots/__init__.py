"""Figures from results (matplotlib, imported here and nowhere below).

Every ``plot_*`` function takes ``ax=None`` (or ``axes=None``) and returns its handles;
every ``save_*`` function writes one result's figure set as PNG files and returns the paths.
"""

from .experiment import save_experiment_figures
from .figures import (
    plot_comparison,
    plot_comparison_grid,
    plot_conditions,
    plot_convergence,
    plot_final_tracking,
    plot_sweep_heatmap,
    plot_sweep_lines,
    plot_sweep_side_by_side,
    plot_tracking,
    save_comparison_figures,
    save_paper_figures,
    save_sweep_figures,
)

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
    "save_experiment_figures",
    "save_paper_figures",
    "save_sweep_figures",
]
