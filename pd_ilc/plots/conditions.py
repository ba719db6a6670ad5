"""The convergence conditions (eq. 10) along the desired motion."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._files import storage_faults
from ._style import axes_for
from .figure_sets import _pyplot

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.lines import Line2D

    from ..analysis.conditions import ConditionReport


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
    ax_list = axes_for(2, axes)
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


def save_conditions_figure(report: ConditionReport, path: str | Path) -> Path:
    """Write :func:`plot_conditions` of ``report`` (margins over time) as a PNG file."""
    plt = _pyplot()
    fig = plt.figure(figsize=(11.5, 6.5))
    plot_conditions(report, axes=fig.subplots(2, 1, sharex=True))
    fig.tight_layout()
    with storage_faults(path):
        fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
