"""The figure set of each result, written as PNG files: paper, experiment, comparison, sweep.

Each ``save_*`` function only lays out the ``plot_*`` functions of :mod:`.tracking`,
:mod:`.comparison` and :mod:`.sweep` on new figures, writes them and returns the paths.
They draw with matplotlib's non-interactive Agg backend unless a backend is already chosen.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._files import make_folder, storage_faults
from .comparison import plot_comparison, plot_comparison_grid
from .sweep import plot_sweep_heatmap, plot_sweep_lines, plot_sweep_side_by_side
from .tracking import plot_convergence, plot_final_tracking, plot_tracking

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..config.experiment import ExperimentResult
    from ..config.paper import PaperResult
    from ..runs.compare import Comparison


def _pyplot() -> Any:
    """matplotlib.pyplot, on the Agg backend unless one is already in use."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _write(figures: Sequence[tuple[str, Figure]], out: Path, dpi: int) -> list[Path]:
    """Lay out, write and close each (file name, figure) in ``out``; return the paths."""
    plt = _pyplot()
    paths = []
    for file_name, fig in figures:
        fig.tight_layout()
        path = out / file_name
        with storage_faults(path):
            fig.savefig(path, dpi=dpi)
        plt.close(fig)
        paths.append(path)
    return paths


def save_paper_figures(result: PaperResult, out_dir: str | Path) -> list[Path]:
    """Write the paper's Figures 2-7 as PNG files in ``out_dir``; return the paths.

    fig2: last trial tracking; fig3/fig4: position/velocity tracking per trial;
    fig5/fig6: max |e| / max |e'| per trial; fig7: fixed vs switched gains.
    """
    plt = _pyplot()
    out = Path(out_dir)
    make_folder(out)
    sw = result.switched
    figures: list[tuple[str, Figure]] = []

    def new(name: str, **kw: Any) -> Figure:
        fig = plt.figure(**kw)
        figures.append((name, fig))
        return fig

    fig = new("fig2_final_tracking.png", figsize=(9, 5.5))
    plot_final_tracking(sw, axes=fig.subplots(2, sw.nv, sharex=True, squeeze=False))
    fig.suptitle(f"Figure 2: tracking after {sw.n_trials - 1} learning updates (switched gains)")
    fig = new("fig3_position_tracking.png", figsize=(9.5, 5.5))
    plot_tracking(
        sw, kind="position", axes=fig.subplots(sw.nv, 1, sharex=True, squeeze=False).ravel()
    )
    fig = new("fig4_velocity_tracking.png", figsize=(9.5, 5.5))
    plot_tracking(
        sw, kind="velocity", axes=fig.subplots(sw.nv, 1, sharex=True, squeeze=False).ravel()
    )
    fig = new("fig5_position_error.png", figsize=(6, 4))
    ax = fig.subplots()
    plot_convergence(sw, metric="max_abs_error", ax=ax)
    ax.set_title("Figure 5: position error per trial (switched gains)")
    fig = new("fig6_velocity_error.png", figsize=(6, 4))
    ax = fig.subplots()
    plot_convergence(sw, metric="max_abs_velocity_error", ax=ax)
    ax.set_title("Figure 6: velocity error per trial (switched gains)")
    fig = new("fig7_fixed_vs_switched.png", figsize=(11, 4))
    ax1, ax2 = fig.subplots(1, 2)
    plot_convergence([result.fixed, sw], metric="max_abs_error", ax=ax1)
    plot_convergence([result.fixed, sw], metric="max_abs_velocity_error", ax=ax2)
    fig.suptitle("Figure 7: traditional (fixed gains) vs gain switching")
    return _write(figures, out, dpi=110)


def save_experiment_figures(result: ExperimentResult, out_dir: str | Path) -> list[Path]:
    """Write PNG figures of every case in ``out_dir``; return the paths.

    Per case ``<case>_``: ``final_tracking``, ``position_tracking``, ``velocity_tracking``,
    ``position_error``, ``velocity_error``; with several cases also ``comparison.png``.
    """
    plt = _pyplot()
    out = Path(out_dir)
    make_folder(out)
    figures: list[tuple[str, Figure]] = []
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
    return _write(figures, out, dpi=100)


def save_comparison_figures(comparison: Comparison, out_dir: str | Path) -> list[Path]:
    """Write the comparison figures as PNG in ``out_dir``; return the paths.

    ``comparison_grid.png``: every scenario, position and velocity error per trial;
    ``comparison_<scenario>.png``: one scenario, both errors side by side.
    """
    plt = _pyplot()
    out = Path(out_dir)
    make_folder(out)
    paths = []
    plot_comparison_grid(comparison)
    fig = plt.gcf()
    path = out / "comparison_grid.png"
    with storage_faults(path):
        fig.savefig(path, dpi=110)
    plt.close(fig)
    paths.append(path)
    for scenario in comparison.scenario_names:
        fig = plt.figure(figsize=(10, 4))
        ax1, ax2 = fig.subplots(1, 2)
        plot_comparison(comparison, scenario, metric="position_error", ax=ax1)
        plot_comparison(comparison, scenario, metric="velocity_error", ax=ax2, legend=False)
        fig.tight_layout()
        path = out / f"comparison_{scenario}.png"
        with storage_faults(path):
            fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def save_sweep_figures(
    table: Any,
    out_dir: str | Path,
    *,
    x: str,
    y: str | None = None,
    by: str | None = None,
    name: str = "sweep",
) -> list[Path]:
    """Write a sweep's figures as PNG in ``out_dir``; return the paths.

    ``<name>_final_error.png``: final max |e| over x (and y: heatmaps, one panel per value
    of ``by``); ``<name>_final_velocity_error.png``: the same for max |e'|.
    """
    plt = _pyplot()
    out = Path(out_dir)
    make_folder(out)
    paths = []
    for metric, stem in (
        ("max_abs_error", "final_error"),
        ("max_abs_velocity_error", "final_velocity_error"),
    ):
        fig: Any
        if y is not None and by is not None:
            fig, _, _ = plot_sweep_side_by_side(table, x, y, by=by, metric=metric)
        elif y is not None:
            fig = plot_sweep_heatmap(table, x, y, metric=metric)[0].figure
        else:
            fig = plot_sweep_lines(table, x, by=by, metric=metric)[0].figure
        path = out / f"{name}_{stem}.png"
        with storage_faults(path):
            fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths
