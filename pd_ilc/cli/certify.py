"""``pd-ilc certify``: the convergence certificate of an experiment's laws (lifted model)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .._version import __version__
from . import certify_robust
from ._format import output_file, positive_float, print_controller, write_report


def add(sub: Any) -> None:
    """Add the ``certify`` subcommand to ``sub``."""
    p = sub.add_parser(
        "certify",
        help="certify convergence of each case's law from the lifted model",
        description="For each case whose law updates its feedforward linearly in the error "
        "(switched, fixed, p-type, d-type, q-filtered, q-switched, norm-optimal, gradient "
        "with a fixed gamma), the trial-to-trial map of the missing feedforward, "
        "A_j = I - L_j G_j (Q (I - L_j G_j) for the Q-filtered laws), along qd: its "
        "spectral radius (< 1: asymptotic convergence) and induced 2-norm (< 1: monotonic). "
        "With --observe the case is simulated and each predicted next-trial error is shown "
        "next to the observed one. With --payload or --mass-scale, the worst case over a "
        "box of plants while the law keeps the experiment's robot as its model.",
    )
    p.add_argument("experiment", help="an experiment TOML file, or 'paper'")
    p.add_argument("--case", action="append", help="only this case (repeatable)")
    p.add_argument(
        "--observe", action="store_true", help="simulate the cases: predicted vs observed"
    )
    p.add_argument(
        "--iterations", type=int, default=20, help="Lanczos steps for the norm (default 20)"
    )
    p.add_argument("--duration", type=positive_float, help="trial length [s] (default the file's)")
    p.add_argument(
        "--json", type=output_file("--json"), help="write the certificates as JSON here"
    )
    p.add_argument(
        "--plot", type=output_file("--plot"), help="write a PNG of radius, norm and errors here"
    )
    certify_robust.add_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Certify the cases, print one table per case."""
    if certify_robust.wanted(args):
        return certify_robust.run(args)
    from ..analysis.certificate import certify
    from ..config.paper import resolve_experiment
    from ..errors import ConfigError
    from ..runs.runner import run_specs

    exp = resolve_experiment(args.experiment)
    duration = exp.settings.duration if args.duration is None else args.duration
    names = [c.name for c in exp.cases] if not args.case else list(args.case)
    print(
        f"pd-ilc {__version__}: certificate of {exp.name!r} along qd, "
        f"{exp.settings.n_trials} trials of {duration:g} s at dt = {exp.settings.dt:g} s"
    )
    print_controller(exp.settings.controller)
    report: dict[str, Any] = {}
    certified: dict[str, Any] = {}
    for name in names:
        spec = exp.run_of(name).replace(duration=duration)
        history = run_specs([spec])[0].result() if args.observe else None
        try:
            cert = certify(
                exp.robot,
                exp.trajectory,
                spec.law,
                n_trials=exp.settings.n_trials,
                duration=duration,
                dt=exp.settings.dt,
                history=history,
                iterations=args.iterations,
                controller=exp.settings.controller,
            )
        except ConfigError as exc:
            if exc.name != "law":
                raise
            print(f"\ncase {name!r}: not certified: {exc}")
            report[name] = {"certified": False, "reason": str(exc)}
            continue
        print(f"\ncase {name!r} (law {cert.law}):")
        print(
            f"{'j->j+1':>7} {'beta':>11} {'radius':>10} {'norm':>10} {'monotonic':>9} "
            f"{'predicted':>10} {'observed':>10} {'switch':>10} {'gain > 1 [Hz]':>17}"
        )
        for p in cert.pairs:
            pred = "-" if p.predicted is None else f"{p.predicted:.3e}"
            obs = "-" if p.observed is None else f"{p.observed:.3e}"
            sw = "-" if p.switch_norm is None else f"{p.switch_norm:.3e}"
            band = "-" if p.growth_band is None else "{:.3g}-{:.3g}".format(*p.growth_band)
            print(
                f"{p.trial:>3}->{p.trial + 1:<3} {p.beta:>5g}->{p.beta_next:<5g} "
                f"{p.spectral_radius:>10.6f} {p.norm:>10.6f} {'yes' if p.monotonic else 'no':>9} "
                f"{pred:>10} {obs:>10} {sw:>10} {band:>17}"
            )
        for warning in cert.warnings:
            print(f"warning: {warning}")
        report[name] = {"certified": True, **cert.to_dict()}
        certified[name] = cert

    def save_figure(path: Path) -> None:
        from ..plots import save_certificate_figure

        save_certificate_figure(certified, path)

    write_report(args, report, save_figure)
    return 0
