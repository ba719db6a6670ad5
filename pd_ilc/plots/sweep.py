"""The final error of a sweep over one or two parameters (:mod:`pd_ilc.runs.sweep`).

The cells and lines are the values of :func:`pd_ilc.results.tables.pivot`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..results.tables import pivot
from ._style import law_style

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D


def _sweep_label(name: str) -> str:
    units = {
        "payload_mass": "payload mass [kg]",
        "disturbance_amplitude": "disturbance amplitude [x base]",
        "gain_scale": "gain scale [x Kp0, Kd0]",
        "noise_q_std": "noise on q [rad]",
        "noise_dq_std": "noise on q' [rad/s]",
        "initial_error": "initial error [rad]",
        "max_abs_error": "final max |e| [rad]",
        "max_abs_velocity_error": "final max |e'| [rad/s]",
        "rms_error": "final RMS e [rad]",
    }
    return units.get(name, name)


def _sweep_tick(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def plot_sweep_heatmap(
    table: Any,
    x: str,
    y: str,
    *,
    metric: str = "max_abs_error",
    where: dict[str, Any] | None = None,
    ax: Axes | None = None,
    norm: Any = None,
    colorbar: bool = True,
    annotate: bool = True,
) -> tuple[Axes, Any]:
    """The final ``metric`` of a sweep over two parameters, one cell per value pair.

    Cells are the values of :func:`pd_ilc.results.tables.pivot` (the worst case over parameters not
    shown; a failed point's cell is grey and marked "failed"), coloured on a log scale.

    Args:
        table: a sweep table (pandas DataFrame, :func:`pd_ilc.runs.sweep.run_sweep`).
        x: parameter along the horizontal axis (e.g. ``"payload_mass"``).
        y: parameter along the vertical axis (e.g. ``"disturbance_amplitude"``).
        metric: the table's metric column; default the final max |e| [rad].
        where: keep only the points with these parameter values.
        ax: axes to draw in; default a new figure.
        norm: a matplotlib norm (to share one colour scale between panels).
        colorbar: add a colour bar.
        annotate: write each cell's value in it.

    Returns:
        The axes and the image (``AxesImage``).
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    xs, ys, values = pivot(table, x, y, metric=metric, where=where)
    if ax is None:
        _, ax = plt.subplots(figsize=(5.5, 4.2))
    finite = values[np.isfinite(values) & (values > 0)]
    if norm is None and finite.size:
        norm = LogNorm(
            vmin=float(finite.min()), vmax=float(max(finite.max(), finite.min() * 1.01))
        )
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.8")
    image = ax.imshow(
        np.ma.masked_invalid(values), origin="lower", aspect="auto", cmap=cmap, norm=norm
    )
    ax.set_xticks(range(len(xs)), [_sweep_tick(v) for v in xs])
    ax.set_yticks(range(len(ys)), [_sweep_tick(v) for v in ys])
    ax.set_xlabel(_sweep_label(x))
    ax.set_ylabel(_sweep_label(y))
    if annotate:
        for i in range(len(ys)):
            for k in range(len(xs)):
                v = values[i, k]
                text = "failed" if not np.isfinite(v) else f"{v:.2g}"
                ax.text(k, i, text, ha="center", va="center", fontsize=7, color="w")
    if colorbar:
        ax.figure.colorbar(image, ax=ax, label=_sweep_label(metric))
    return ax, image


def plot_sweep_lines(
    table: Any,
    x: str,
    *,
    by: str | None = None,
    metric: str = "max_abs_error",
    where: dict[str, Any] | None = None,
    ax: Axes | None = None,
) -> tuple[Axes, list[Line2D]]:
    """The final ``metric`` of a sweep over one parameter, one line per value of ``by``.

    Args:
        table: a sweep table (pandas DataFrame).
        x: the parameter on the horizontal axis.
        by: a parameter with one line per value (e.g. ``"schedule"``), or None.
        metric: the table's metric column; default the final max |e| [rad].
        where: keep only the points with these parameter values.
        ax: axes to draw in; default a new figure.

    Returns:
        The axes and the lines (failed points are gaps).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    groups = [None] if by is None else sorted(table[by].dropna().unique().tolist())
    lines = []
    for index, value in enumerate(groups):
        cond = dict(where or {})
        if by is not None:
            cond[by] = value
        xs, _, values = pivot(table, x, metric=metric, where=cond)
        colour, marker, _ = law_style(str(value), index)
        (line,) = ax.plot(
            xs, values[0], marker=marker, color=colour, label=None if by is None else str(value)
        )
        lines.append(line)
    ax.set_yscale("log")
    ax.set_xlabel(_sweep_label(x))
    ax.set_ylabel(_sweep_label(metric))
    ax.grid(True, which="both", alpha=0.3)
    if by is not None:
        ax.legend(title=by)
    return ax, lines


def plot_sweep_side_by_side(
    table: Any,
    x: str,
    y: str,
    *,
    by: str = "schedule",
    metric: str = "max_abs_error",
    axes: Sequence[Axes] | None = None,
) -> tuple[Figure, list[Axes], list[Any]]:
    """Heatmaps over (x, y), one panel per value of ``by`` (e.g. fixed vs switched gains).

    The panels share one logarithmic colour scale, so their colours compare directly.

    Args:
        table: a sweep table (pandas DataFrame).
        x: parameter along the horizontal axes.
        y: parameter along the vertical axes.
        by: the parameter with one panel per value.
        metric: the table's metric column; default the final max |e| [rad].
        axes: one axes per value of ``by``; default a new figure.

    Returns:
        The figure, the axes and the images.
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    groups = sorted(table[by].dropna().unique().tolist())
    if axes is None:
        fig, grid = plt.subplots(
            1, len(groups), figsize=(4.6 * len(groups) + 1.2, 4.2), squeeze=False
        )
        ax_list = list(grid.ravel())
    else:
        ax_list = list(axes)
        if len(ax_list) < len(groups):
            raise ValueError(f"need {len(groups)} axes (one per {by}), got {len(ax_list)}")
        fig = ax_list[0].figure
    cells = [pivot(table, x, y, metric=metric, where={by: g})[2] for g in groups]
    finite = np.concatenate([c[np.isfinite(c) & (c > 0)] for c in cells])
    norm = None
    if finite.size:
        norm = LogNorm(
            vmin=float(finite.min()), vmax=float(max(finite.max(), finite.min() * 1.01))
        )
    images = []
    for ax, group in zip(ax_list, groups, strict=False):
        _, image = plot_sweep_heatmap(
            table, x, y, metric=metric, where={by: group}, ax=ax, norm=norm, colorbar=False
        )
        ax.set_title(f"{by} = {group}")
        images.append(image)
    if images:
        fig.colorbar(images[-1], ax=ax_list[: len(groups)], label=_sweep_label(metric))
    return fig, ax_list[: len(groups)], images
