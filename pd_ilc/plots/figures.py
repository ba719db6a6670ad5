"""Figures of learning runs. Every function takes results and optional axes, returns handles.

matplotlib is imported here only; no function computes anything a result does not hold.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..ilc.history import History

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from ..analysis.conditions import ConditionReport
    from ..runs.compare import Comparison
    from ..spec.paper import PaperResult

_KINDS = {
    "position": ("q", "qd", "q [rad]", "e"),
    "velocity": ("dq", "dqd", "q' [rad/s]", "de"),
}


def _axes_for(n: int, axes: Sequence[Axes] | np.ndarray | None, ncols: int = 1) -> list[Axes]:
    import matplotlib.pyplot as plt

    if axes is not None:
        ax_list = list(np.ravel(np.asarray(axes, dtype=object)))
        if len(ax_list) < n:
            raise ValueError(f"need {n} axes, got {len(ax_list)}")
        return ax_list
    _, grid = plt.subplots(n, ncols, figsize=(7, 2.6 * n), sharex=True, squeeze=False)
    return list(grid.ravel())


def _kind(kind: str) -> tuple[str, str, str, str]:
    if kind not in _KINDS:
        raise ValueError(f"kind must be one of {sorted(_KINDS)}, got {kind!r}")
    return _KINDS[kind]


def plot_tracking(
    history: History,
    *,
    kind: str = "position",
    trials: Sequence[int] | None = None,
    axes: Sequence[Axes] | np.ndarray | None = None,
) -> list[Line2D]:
    """Desired and actual motion of each joint, one curve per trial (Figures 3 and 4).

    Args:
        history: the run.
        kind: ``"position"`` or ``"velocity"``.
        trials: which trials (default all).
        axes: one axis per joint (default a new figure).

    Returns:
        The line handles (desired first for each joint).
    """
    series, desired, label, _ = _kind(kind)
    chosen = list(range(history.n_trials)) if trials is None else list(trials)
    ax_list = _axes_for(history.nv, axes)
    ref = history.qd if desired == "qd" else history.dqd
    cmap = _trial_colours(history.n_trials)
    lines: list[Line2D] = []
    for i, ax in enumerate(ax_list[: history.nv]):
        lines += ax.plot(history.t, ref[:, i], "k--", lw=1.6, label="desired")
        for j in chosen:
            tr = history.trials[j]
            y = getattr(tr.result, series)[:, i]
            lines += ax.plot(
                history.t, y, color=cmap[j], lw=1.0, label=f"trial {j} (beta {tr.beta:g})"
            )
        ax.set_ylabel(f"{history.joint_names[i]}\n{label}")
        ax.grid(True, alpha=0.3)
    ax_list[history.nv - 1].set_xlabel("t [s]")
    ax_list[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax_list[0].set_title(f"{kind} tracking per trial ({history.name})")
    return lines


def plot_final_tracking(
    history: History, *, axes: Sequence[Axes] | np.ndarray | None = None
) -> list[Line2D]:
    """Position and velocity of the last trial against the desired motion (Figure 2).

    Args:
        history: the run.
        axes: 2 x nv axes, positions in the first row (default a new figure).
    """
    import matplotlib.pyplot as plt

    if axes is None:
        _, grid = plt.subplots(
            2, history.nv, figsize=(4 * history.nv, 5), sharex=True, squeeze=False
        )
        ax_grid = grid
    else:
        ax_grid = np.asarray(axes, dtype=object).reshape(2, history.nv)
    last = history.trials[-1]
    lines: list[Line2D] = []
    for row, kind in enumerate(("position", "velocity")):
        series, desired, label, _ = _kind(kind)
        ref = history.qd if desired == "qd" else history.dqd
        for i in range(history.nv):
            ax = ax_grid[row][i]
            lines += ax.plot(history.t, ref[:, i], "k--", lw=1.6, label="desired")
            lines += ax.plot(
                history.t,
                getattr(last.result, series)[:, i],
                color="C3",
                lw=1.0,
                label=f"trial {last.index}",
            )
            ax.set_ylabel(label)
            ax.set_title(f"{history.joint_names[i]} {kind}", fontsize=9)
            ax.grid(True, alpha=0.3)
        ax_grid[row][0].legend(fontsize=7)
    for i in range(history.nv):
        ax_grid[1][i].set_xlabel("t [s]")
    return lines


def plot_convergence(
    histories: History | Sequence[History],
    *,
    metric: str = "max_abs_error",
    ax: Axes | None = None,
    log: bool = True,
) -> list[Line2D]:
    """A metric per trial, per joint, for one or several runs (Figures 5, 6 and 7).

    Args:
        histories: one history or several (e.g. fixed and switched).
        metric: ``"max_abs_error"``, ``"max_abs_velocity_error"`` or ``"rms_error"``.
        ax: the axis (default a new figure).
        log: logarithmic y axis.
    """
    import matplotlib.pyplot as plt

    runs = [histories] if isinstance(histories, History) else list(histories)
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    assert ax is not None
    markers = "os^vD<>"
    lines: list[Line2D] = []
    for r, hist in enumerate(runs):
        values = hist.metric(metric)
        trials = np.arange(hist.n_trials)
        for i in range(hist.nv):
            lines += ax.plot(
                trials,
                values[:, i],
                marker=markers[i % len(markers)],
                color=f"C{r}",
                ls="-" if i == 0 else "--",
                label=f"{hist.name}: {hist.joint_names[i]}",
            )
    units = {
        "max_abs_error": "max |e| [rad]",
        "max_abs_velocity_error": "max |e'| [rad/s]",
        "rms_error": "RMS e [rad]",
    }
    ax.set_xlabel("trial j")
    ax.set_ylabel(units.get(metric, metric))
    ax.set_xticks(np.arange(max(h.n_trials for h in runs)))
    if log:
        ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return lines


def _trial_colours(n: int) -> list[Any]:
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("viridis")
    return [cmap(x) for x in np.linspace(0.0, 0.9, max(n, 1))]


def save_paper_figures(result: PaperResult, out_dir: str | Path) -> list[Path]:
    """Write the paper's Figures 2-7 as PNG files in ``out_dir``; return the paths.

    fig2: last trial tracking; fig3/fig4: position/velocity tracking per trial;
    fig5/fig6: max |e| / max |e'| per trial; fig7: fixed vs switched gains.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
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

    paths = []
    for name, fig in figures:
        fig.tight_layout()
        path = out / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


# -- comparison and convergence conditions ---------------------------------------------------
_COMPARE_LABELS = {
    "position_error": "max |e| [rad]",
    "velocity_error": "max |e'| [rad/s]",
    "rms_error": "RMS e [rad]",
}
_LAW_STYLES = {
    "switched": ("C3", "o", "-"),
    "fixed": ("C0", "s", "-"),
    "pd-feedback": ("0.45", "x", ":"),
    "p-type": ("C2", "^", "--"),
    "d-type": ("C4", "v", "--"),
    "q-filtered": ("C1", "D", "-."),
    "q-switched": ("C5", "P", "-."),
}


def _law_style(name: str, index: int) -> tuple[Any, str, str]:
    return _LAW_STYLES.get(name, (f"C{(index + 6) % 10}", "o", "-"))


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
        colour, marker, style = _law_style(law, i)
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
        ax_list = _axes_for(n_rows * n_cols, axes)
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


def plot_conditions(
    report: ConditionReport, *, axes: Sequence[Axes] | np.ndarray | None = None
) -> list[Line2D]:
    """The eq. 10 margins along t: lp, lr under both readings, and the coupling term.

    Args:
        report: the result of :func:`pd_ilc.analysis.conditions.evaluate_conditions`.
        axes: two axes (default a new figure): lp and lr; lp lr against ||.||^2.

    Returns:
        The line handles.
    """
    ax_list = _axes_for(2, axes)
    ax1, ax2 = ax_list[0], ax_list[1]
    t = report.t
    verdict = report.verdict_reading
    lines: list[Line2D] = []
    lines += ax1.plot(t, report.readings[verdict].lp, color="C0", lw=1.3, label="lp(t)")
    for name, colour in (("eq10", "C3"), ("proof", "C2")):
        tag = " (verdict)" if name == verdict else ""
        sign = "-" if name == "eq10" else "+"
        lines += ax1.plot(
            t,
            report.readings[name].lr,
            color=colour,
            lw=1.1,
            ls="-" if name == verdict else "--",
            label=f"lr(t), {sign}2F/K [{name}]{tag}",
        )
    ax1.axhline(0.0, color="k", lw=0.8)
    ax1.set_ylabel("smallest eigenvalue of\nthe symmetric part [N m s/rad]")
    ax1.grid(True, alpha=0.3)
    ax1.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ok = "satisfied" if report.satisfied else "NOT satisfied"
    ax1.set_title(
        f"eq. 10 along qd, Kd0 = {np.diag(report.kd0).round(1).tolist()}, K = {report.k:g}: "
        f"{ok} ({verdict}); min scale {report.min_scale:.3g}",
        fontsize=9,
    )
    for name, colour in (("eq10", "C3"), ("proof", "C2")):
        m = report.readings[name]
        lines += ax2.plot(
            t,
            m.lp * m.lr,
            color=colour,
            lw=1.1,
            ls="-" if name == verdict else "--",
            label=f"lp(t) lr(t) [{name}]",
        )
    v = report.verdict
    norm2 = v.coupling_norm**2
    lines += ax2.plot(t, norm2, color="k", lw=1.2, label="||F/K - (C + C1 - K D)||^2")
    lines.append(
        ax2.axhline(
            v.lp_min * v.lr_min,
            color="C3",
            ls=":",
            lw=1.5,
            label=f"min lp x min lr [{verdict}] = {v.lp_min * v.lr_min:.3g}",
        )
    )
    lines.append(
        ax2.axhline(
            v.coupling_norm_max**2,
            color="k",
            ls=":",
            lw=1.5,
            label=f"max ||.||^2 = {v.coupling_norm_max**2:.3g}",
        )
    )
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("coupling [(N m s/rad)^2]")
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax2.set_title(
        "coupling (verdict: the dotted red line must lie above the dotted black one); "
        "sufficient, first-order conditions",
        fontsize=9,
    )
    return lines


def save_comparison_figures(comparison: Comparison, out_dir: str | Path) -> list[Path]:
    """Write the comparison figures as PNG in ``out_dir``; return the paths.

    ``comparison_grid.png``: every scenario, position and velocity error per trial;
    ``comparison_<scenario>.png``: one scenario, both errors side by side.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    plot_comparison_grid(comparison)
    fig = plt.gcf()
    path = out / "comparison_grid.png"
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
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


# -- sweeps (pd_ilc.runs.sweep) ----------------------------------------------------------------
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

    Cells are the values of :func:`pd_ilc.runs.sweep.pivot` (the worst case over parameters not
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

    from ..runs.sweep import pivot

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

    from ..runs.sweep import pivot

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    groups = [None] if by is None else sorted(table[by].dropna().unique().tolist())
    lines = []
    for index, value in enumerate(groups):
        cond = dict(where or {})
        if by is not None:
            cond[by] = value
        xs, _, values = pivot(table, x, metric=metric, where=cond)
        colour, marker, _ = _law_style(str(value), index)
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

    from ..runs.sweep import pivot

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
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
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
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths
