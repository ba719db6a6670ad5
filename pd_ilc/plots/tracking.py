"""Tracking and convergence of learning runs (the paper's Figures 2-7).

Each function takes histories and optional axes and returns its line handles; matplotlib
is imported inside the functions only.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..ilc.history import History
from ._style import axes_for, trial_colours

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.lines import Line2D

_KINDS = {
    "position": ("q", "qd", "q [rad]", "e"),
    "velocity": ("dq", "dqd", "q' [rad/s]", "de"),
}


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
    ax_list = axes_for(history.nv, axes)
    ref = history.qd if desired == "qd" else history.dqd
    cmap = trial_colours(history.n_trials)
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

    Returns:
        The line handles (desired, then actual, per joint; positions first).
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

    Returns:
        The line handles, one per run and joint.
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
    # A log axis needs a positive value (an error that is exactly zero in every trial, e.g.
    # a perfectly tracked velocity, is drawn on a linear axis instead of warning).
    if log and any(np.any(h.metric(metric) > 0) for h in runs):
        ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return lines
