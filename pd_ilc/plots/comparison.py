"""Error per trial of every law of a comparison (:func:`pd_ilc.runs.compare.compare`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ._style import axes_for, law_style

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.lines import Line2D

    from ..runs.compare import Comparison

_COMPARE_LABELS = {
    "position_error": "max |e| [rad]",
    "velocity_error": "max |e'| [rad/s]",
    "rms_error": "RMS e [rad]",
}


def plot_comparison(
    comparison: Comparison,
    scenario: str,
    *,
    metric: str = "position_error",
    ax: Axes | None = None,
    legend: bool = True,
) -> list[Line2D]:
    """Error per trial of every law in one scenario (log scale).

    A law that diverged ends with a cross at its last finite trial.

    Args:
        comparison: the result of :func:`pd_ilc.runs.compare.compare`.
        scenario: the scenario's name.
        metric: ``"position_error"``, ``"velocity_error"`` or ``"rms_error"``.
        ax: the axis (default a new figure).
        legend: draw a legend on this axis.

    Returns:
        One line handle per law, in the comparison's order.
    """
    import matplotlib.pyplot as plt

    if metric not in _COMPARE_LABELS:
        raise ValueError(f"metric must be one of {sorted(_COMPARE_LABELS)}, got {metric!r}")
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.6))
    assert ax is not None
    trials = np.arange(comparison.n_trials)
    lines: list[Line2D] = []
    for i, law in enumerate(comparison.laws):
        outcome = comparison.outcome(scenario, law)
        values = outcome.metric(metric)
        colour, marker, style = law_style(law, i)
        label = (
            law if not outcome.diverged else f"{law} (diverged at trial {outcome.diverged_trial})"
        )
        (line,) = ax.plot(
            trials, values, color=colour, marker=marker, ls=style, lw=1.4, ms=4.5, label=label
        )
        lines.append(line)
        if outcome.diverged and np.isfinite(values).any():
            last = int(np.flatnonzero(np.isfinite(values))[-1])
            ax.plot([last], [values[last]], marker="X", color=colour, ms=10, ls="none")
    description = next(s.description for s in comparison.scenarios if s.name == scenario)
    ax.set_title(f"{scenario}\n{description}", fontsize=8.5)
    ax.set_xlabel("trial j")
    ax.set_ylabel(_COMPARE_LABELS[metric])
    ax.set_xticks(trials)
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    if legend:
        ax.legend(fontsize=7)
    return lines


def plot_comparison_grid(
    comparison: Comparison,
    *,
    metrics: Sequence[str] = ("position_error", "velocity_error"),
    axes: Sequence[Axes] | np.ndarray | None = None,
) -> list[Line2D]:
    """Error per trial per law per scenario: one row per metric, one column per scenario.

    Args:
        comparison: the result of :func:`pd_ilc.runs.compare.compare`.
        metrics: the rows.
        axes: len(metrics) x n_scenarios axes, row-major (default a new figure with one
            legend for all panels below them).

    Returns:
        The line handles, panel by panel.
    """
    import matplotlib.pyplot as plt

    names = comparison.scenario_names
    n_rows, n_cols = len(metrics), len(names)
    fig = None
    if axes is None:
        fig, grid = plt.subplots(
            n_rows, n_cols, figsize=(3.3 * n_cols, 2.9 * n_rows + 0.9), squeeze=False
        )
        ax_list = list(grid.ravel())
    else:
        ax_list = axes_for(n_rows * n_cols, axes)
    lines: list[Line2D] = []
    for r, metric in enumerate(metrics):
        for c, scenario in enumerate(names):
            ax = ax_list[r * n_cols + c]
            lines += plot_comparison(comparison, scenario, metric=metric, ax=ax, legend=False)
            if r > 0:
                ax.set_title("")
            if c > 0:
                ax.set_ylabel("")
    if fig is not None:
        handles = lines[: len(comparison.laws)]
        fig.legend(
            handles,
            list(comparison.laws),
            loc="lower center",
            ncol=min(len(handles), 7),
            fontsize=8,
            frameon=False,
        )
        fig.suptitle(f"{comparison.case}: error per trial, per law and scenario", fontsize=11)
        fig.tight_layout(rect=(0, 0.06, 1, 0.97))
    return lines
