"""Figures of an experiment (``pd-ilc run``).

Per case tracking and convergence, and a comparison of the cases; matplotlib is imported
inside the function only.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..plots.figures import plot_convergence, plot_final_tracking, plot_tracking

if TYPE_CHECKING:
    from ..spec.experiment import ExperimentResult


def save_experiment_figures(result: ExperimentResult, out_dir: str | Path) -> list[Path]:
    """Write PNG figures of every case in ``out_dir``; return the paths.

    Per case ``<case>_``: ``final_tracking``, ``position_tracking``, ``velocity_tracking``,
    ``position_error``, ``velocity_error``; with several cases also ``comparison.png``.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures: list[tuple[str, Any]] = []
    for name, hist in result.histories.items():
        nv = hist.nv
        height = min(2.2 * nv + 1.0, 40.0)
        fig = plt.figure(figsize=(max(9.0, 2.2 * min(nv, 8)), 5.5))
        plot_final_tracking(hist, axes=fig.subplots(2, nv, sharex=True, squeeze=False))
        fig.suptitle(f"{name}: tracking in the last trial")
        figures.append((f"{name}_final_tracking.png", fig))
        for kind in ("position", "velocity"):
            fig = plt.figure(figsize=(8, height))
            plot_tracking(
                hist, kind=kind, axes=fig.subplots(nv, 1, sharex=True, squeeze=False).ravel()
            )
            figures.append((f"{name}_{kind}_tracking.png", fig))
        for metric, label in (
            ("max_abs_error", "position"),
            ("max_abs_velocity_error", "velocity"),
        ):
            fig = plt.figure(figsize=(6, 4))
            ax = fig.subplots()
            plot_convergence(hist, metric=metric, ax=ax)
            ax.set_title(f"{name}: {label} error per trial")
            figures.append((f"{name}_{label}_error.png", fig))
    if len(result.histories) > 1:
        fig = plt.figure(figsize=(11, 4))
        ax1, ax2 = fig.subplots(1, 2)
        runs = list(result.histories.values())
        plot_convergence(runs, metric="max_abs_error", ax=ax1)
        plot_convergence(runs, metric="max_abs_velocity_error", ax=ax2)
        fig.suptitle(f"{result.experiment.name}: cases compared")
        figures.append(("comparison.png", fig))
    paths = []
    for file_name, fig in figures:
        fig.tight_layout()
        path = out / file_name
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths
