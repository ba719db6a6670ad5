"""``save_experiment_figures`` under its first 0.2 path (``pd_ilc.experiment_plots`` in 0.1).

It lives in :mod:`pd_ilc.plots.figure_sets` now; import it from :mod:`pd_ilc.plots`.
"""

from .figure_sets import save_experiment_figures

__all__ = ["save_experiment_figures"]
