"""``pd-ilc certify EXPERIMENT --payload FRAME:MIN:MAX ...``: the certificate over a box of plants.

The options of the robust certificate (:func:`pd_ilc.analysis.robust.certify_robust`) and
their command: each case's law keeps the experiment's robot as its model while the plant
ranges over the box the options give.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ._format import positive_int


def _range(text: str, what: str, unit: str, example: str) -> tuple[str, float, float]:
    parts = text.rsplit(":", 2)
    form = f"{what}:MIN:MAX [{unit}], e.g. {example}"
    if len(parts) != 3 or not all(p.strip() for p in parts):
        raise argparse.ArgumentTypeError(f"expected {form}, got {text!r}")
    name, low, high = (p.strip() for p in parts)
    try:
        return name, float(low), float(high)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected {form}: MIN and MAX are numbers, got {text!r}"
        ) from None


def payload_range(text: str) -> Any:
    """``FRAME:MIN:MAX`` [kg]: a :class:`~pd_ilc.model.parameter_set.PayloadRange`."""
    from ..errors import ConfigError
    from ..model.parameter_set import PayloadRange

    frame, low, high = _range(text, "FRAME", "kg", "tool0:0:3")
    try:
        return PayloadRange(frame=frame, low=low, high=high)
    except ConfigError as exc:  # argparse would drop a ValueError's message
        raise argparse.ArgumentTypeError(f"{text!r}: {exc}") from None


def mass_scale_range(text: str) -> Any:
    """``LINK:MIN:MAX`` (factors): a :class:`~pd_ilc.model.parameter_set.MassScaleRange`."""
    from ..errors import ConfigError
    from ..model.parameter_set import MassScaleRange

    link, low, high = _range(text, "LINK", "factor", "wrist_3_link:0.5:1.5")
    try:
        return MassScaleRange(link=link, low=low, high=high)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: {exc}") from None


def add_options(p: argparse.ArgumentParser) -> None:
    """The robust certificate's options of ``pd-ilc certify``."""
    group = p.add_argument_group(
        "robust certificate",
        "certify every plant of a box: the law keeps the experiment's robot as its model, "
        "the plant ranges over the box (several ranges: their product); the worst norm and "
        "radius on a grid refined at the worst point (grid only: nothing bounds the norm "
        "between grid points)",
    )
    group.add_argument(
        "--payload",
        action="append",
        type=payload_range,
        metavar="FRAME:MIN:MAX",
        help="a payload of MIN .. MAX [kg] at the frame FRAME (repeatable)",
    )
    group.add_argument(
        "--mass-scale",
        action="append",
        type=mass_scale_range,
        metavar="LINK:MIN:MAX",
        help="the mass and inertia of LINK's body times MIN .. MAX (repeatable)",
    )
    group.add_argument(
        "--grid",
        type=_grid_size,
        default=5,
        help="values per parameter, the range's ends included (default 5, at least 2)",
    )
    group.add_argument(
        "--refine",
        type=int,
        default=2,
        help="rounds halving the spacing next to the worst point (default 2)",
    )
    group.add_argument(
        "--identified",
        metavar="DIR",
        help="the confidence box of an identification (needs an identification; not "
        "available in this version)",
    )
    group.add_argument(
        "--sigma",
        type=float,
        metavar="K",
        help="the half-width of the identification's box in standard deviations (with "
        "--identified)",
    )


def _grid_size(text: str) -> int:
    value = positive_int(text)
    if value < 2:
        raise argparse.ArgumentTypeError(
            f"a grid needs at least 2 values per parameter (the range's ends), got {value}"
        )
    return value


def wanted(args: argparse.Namespace) -> bool:
    """Whether the command line asks for the robust certificate."""
    return bool(
        args.payload or args.mass_scale or args.identified is not None or args.sigma is not None
    )


def parameter_set(args: argparse.Namespace) -> Any:
    """The box of the command line (payloads, then mass scales).

    Raises:
        ConfigError: ``--sigma`` without ``--identified``, ``--identified`` at all (no
            identification in this version), ``--observe`` with a range, or a bad refine.
    """
    from ..errors import ConfigError
    from ..model.parameter_set import ParameterSet

    if args.sigma is not None and args.identified is None:
        raise ConfigError(
            f"--sigma {args.sigma:g} needs an identification: give --identified DIR (the "
            "folder of an identification) with it, or a range with --payload or --mass-scale",
            name="sigma",
            value=args.sigma,
        )
    if args.identified is not None:
        raise ConfigError(
            f"--identified {args.identified}: certifying over an identification's confidence "
            "box needs an identification, which this version of pd-ilc cannot read yet; give "
            "the ranges with --payload FRAME:MIN:MAX or --mass-scale LINK:MIN:MAX",
            name="identified",
            value=args.identified,
        )
    if args.observe:
        raise ConfigError(
            "--observe simulates the experiment's own plant, not the box of a robust "
            "certificate; leave out --observe, or the ranges",
            name="observe",
            value=True,
        )
    if args.refine < 0:
        raise ConfigError(
            f"--refine must be >= 0 (rounds), got {args.refine}",
            name="refine",
            value=args.refine,
        )
    return ParameterSet((*(args.payload or ()), *(args.mass_scale or ())))


def run(args: argparse.Namespace) -> int:
    """Certify the cases over the box; print the worst case and the points of each."""
    from .._version import __version__
    from ..analysis.robust import certify_robust
    from ..config.paper import resolve_experiment
    from ..errors import ConfigError
    from ._format import write_report
    from .certify import print_controller

    box = parameter_set(args)
    exp = resolve_experiment(args.experiment)
    box.check(exp.robot)  # an unknown frame or link, before any case is certified
    duration = exp.settings.duration if args.duration is None else args.duration
    names = [c.name for c in exp.cases] if not args.case else list(args.case)
    ranges = ", ".join(f"{r.name} {r.low:g} .. {r.high:g} [{r.unit}]" for r in box.ranges)
    print(
        f"pd-ilc {__version__}: robust certificate of {exp.name!r} along qd over {ranges}, "
        f"{exp.settings.n_trials} trials of {duration:g} s at dt = {exp.settings.dt:g} s"
    )
    print_controller(exp.settings.controller)
    report: dict[str, Any] = {}
    certified: dict[str, Any] = {}
    for name in names:
        spec = exp.run_of(name).replace(duration=duration)
        try:
            cert = certify_robust(
                exp.robot,
                exp.trajectory,
                spec.law,
                box,
                n_trials=exp.settings.n_trials,
                duration=duration,
                dt=exp.settings.dt,
                grid=args.grid,
                refine=args.refine,
                iterations=args.iterations,
                controller=exp.settings.controller,
            )
        except ConfigError as exc:
            if exc.name != "law":
                raise
            print(f"\ncase {name!r}: not certified: {exc}")
            report[name] = {"certified": False, "reason": str(exc)}
            continue
        _print(name, cert)
        report[name] = {"certified": True, **cert.to_dict()}
        certified[name] = cert

    def save_figure(path: Path) -> None:
        from ..plots import save_robust_figure

        save_robust_figure(certified, path)

    write_report(args, report, save_figure)
    return 0


def _print(name: str, cert: Any) -> None:
    names, units = cert.parameters.names, cert.parameters.units
    print(f"\ncase {name!r} (law {cert.law}): {len(cert.points)} plants, pairs {list(cert.pairs)}")
    header = " ".join(f"{n + ' [' + u + ']':>24}" for n, u in zip(names, units, strict=True))
    print(f"{header} {'norm':>10} {'radius':>10} {'pair':>6}")
    for p in sorted(cert.points, key=lambda p: p.values):
        cells = " ".join(f"{v:>24.6g}" for v in p.values)
        mark = " (refined)" if p.refined else ""
        print(
            f"{cells} {p.norm:>10.6f} {p.spectral_radius:>10.6f} {p.trial:>3}->{p.trial + 1}{mark}"
        )
    at = ", ".join(f"{n} = {v:g}" for n, v in zip(names, cert.worst.values, strict=True))
    step = ", ".join(f"{n} {r:g}" for n, r in zip(names, cert.resolution, strict=True))
    print(
        f"worst norm {cert.norm:.6f} at {at}; worst radius {cert.spectral_radius:.6f}; "
        f"verdict: {cert.verdict} ({cert.bound}, resolution at the worst point: {step})"
    )
    for warning in cert.warnings:
        print(f"warning: {warning}")
