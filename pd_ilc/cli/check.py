"""``pd-ilc check``: the paper's sufficient gain conditions (eq. 10) along qd.

With a sampled ``[controller]`` it also reports the range of beta whose gains beta Kp0,
beta Kd0 keep the sampled joint loop stable (:mod:`pd_ilc.analysis.sampled_stability`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .._version import __version__
from ._format import output_file, positive_float, write_report


def add(sub: Any) -> None:
    """Add the ``check`` subcommand to ``sub``."""
    p = sub.add_parser(
        "check",
        help="evaluate the paper's sufficient gain conditions (eq. 10) along qd",
        description="Evaluate eq. 10 (sufficient, first-order conditions) for Kd0 and "
        "K = Kp0/Kd0 along the desired trajectory, under both readings of the sign of F/K, "
        "and the smallest scale s such that s Kd0 satisfies them. With a sampled [controller], "
        "also the range of beta whose gains keep the sampled joint loop stable (a frozen-time "
        "check along qd).",
    )
    p.add_argument("experiment", help="an experiment TOML file, or 'paper'")
    p.add_argument("--json", type=output_file("--json"), help="write the report as JSON here")
    p.add_argument(
        "--plot", type=output_file("--plot"), help="write a PNG of the margins along t here"
    )
    p.add_argument(
        "--reading",
        choices=["eq10", "proof"],
        default="eq10",
        help="sign of F/K in lr for the verdict: 'eq10' (-2F/K, default) or 'proof' (+2F/K)",
    )
    p.add_argument(
        "--dt", type=positive_float, help="evaluation grid step [s] (default the experiment's)"
    )
    p.set_defaults(func=run)


def _sampled_range(case: Any, controller: Any) -> dict[str, Any]:
    """Print the range of beta the sampled joint loop passes the stability check with."""
    from ..analysis.sampled_stability import sampled_loop, stable_beta
    from ..errors import UnstableGainsError

    law = case.base_law()
    loop = sampled_loop(case.robot, case.trajectory, controller, case.settings.duration)
    where = f"{controller.frequency:g} Hz, hold {controller.hold}, delay {controller.delay}"
    try:
        beta = stable_beta(loop, law.kp0, law.kd0)
    except UnstableGainsError as exc:
        print(f"sampled loop ({where}): NOT stable at beta = 1: {exc}")
        return {"stable_beta": None, "scale": exc.scale, "radius": exc.radius}
    top = "any" if beta == float("inf") else f"{beta:.4g}"
    check = loop.check(law.kp0, law.kd0)
    print(
        f"sampled loop ({where}): stable for beta in [1, {top}] (spectral radius below "
        f"{check.bound:.6g} at {loop.t.size} points along qd; a frozen-time check, "
        "necessary along the motion, not a proof for the time-varying loop)"
    )
    return {"stable_beta": None if beta == float("inf") else beta, "bound": check.bound}


def run(args: argparse.Namespace) -> int:
    """Evaluate eq. 10 for the case, print the margins and the verdict."""
    from ..analysis.conditions import check_conditions
    from ..config.paper import resolve_experiment

    case = resolve_experiment(args.experiment)
    report = check_conditions(
        case.robot,
        case.trajectory,
        kp0=case.base_law().kp0,
        kd0=case.base_law().kd0,
        duration=case.settings.duration,
        dt=case.settings.dt if args.dt is None else args.dt,
        verdict_reading=args.reading,
    )
    print(
        f"pd-ilc {__version__}: eq. 10 for {case.name!r} along qd on "
        f"[0, {case.settings.duration:g}] s "
        f"({report.t.size} samples), K = {report.k:g}"
    )
    print(f"{'reading':<8} {'lp_min':>10} {'lr_min':>10} {'coupling':>12} {'ok':>5} {'min s':>8}")
    for name, m in report.readings.items():
        tag = "  <- verdict" if name == report.verdict_reading else ""
        print(
            f"{name:<8} {m.lp_min:>10.4g} {m.lr_min:>10.4g} {m.coupling_margin:>12.4g} "
            f"{'yes' if m.satisfied else 'no':>5} {report.min_scales[name]:>8.4g}{tag}"
        )
    v = report.verdict
    print(
        f"lp min at t = {v.t_lp_min:.3f} s, lr min at t = {v.t_lr_min:.3f} s, coupling norm "
        f"max at t = {v.t_coupling_norm_max:.3f} s"
    )
    verdict = "satisfied" if report.satisfied else "NOT satisfied"
    print(f"verdict ({report.verdict_reading}): {verdict}")
    print(f"note: {report.note}")
    summary = report.summary()
    controller = case.settings.controller
    if controller is not None and controller.sampled:
        summary["sampled_loop"] = _sampled_range(case, controller)

    def save_figure(path: Path) -> None:
        from ..plots import save_conditions_figure

        save_conditions_figure(report, path)

    write_report(args, summary, save_figure)
    return 0
