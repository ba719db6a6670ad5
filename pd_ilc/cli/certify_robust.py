"""``pd-ilc certify EXPERIMENT --payload FRAME:MIN:MAX ...``: the certificate over a box of plants.

The options of the robust certificate (:func:`pd_ilc.analysis.robust.certify_robust`) and
their command: each case's law keeps the experiment's robot as its model while the plant
ranges over the box the options give. With ``--identified FILE --sigma K`` the box is the
identification's confidence box (:func:`pd_ilc.analysis.confidence_box.confidence_box`):
the plant is the identified robot with its identified parameters within +-K standard
deviations, and a model-based law learns on the identified robot (as it would after the
identification).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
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
        "between grid points, unless --curvature)",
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
        metavar="FILE",
        help="the confidence box of an identification: the JSON file `pd-ilc identify "
        "--json FILE` wrote (with --sigma); the plant is the identified robot, a "
        "model-based law learns on it",
    )
    group.add_argument(
        "--sigma",
        type=_sigma,
        metavar="K",
        help="the half-width of the identification's box in standard deviations, > 0 "
        "(with --identified)",
    )
    group.add_argument(
        "--vary",
        action="append",
        metavar="NAME",
        help="an identified parameter the box ranges over, by name or pattern (e.g. "
        "'payload.m', '*.viscous'; repeatable; default every one with a nonzero std; the "
        "others stay at their estimates)",
    )
    group.add_argument(
        "--curvature",
        action="store_true",
        help="also bound the norm between grid points, from the curvature of the map "
        "estimated by second differences (an estimate, not a proof; the grid search with "
        "at least 3 values per parameter; about doubles the cost)",
    )
    group.add_argument(
        "--search",
        choices=("grid", "axes"),
        default=None,
        help="grid: every combination of --grid values; axes: the centre, each parameter "
        "alone at its ends, then the worst vertex (2n+2 points; default with --identified)",
    )


def _sigma(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(
            f"expected a number of standard deviations > 0 (e.g. 2), got {text!r}"
        )
    return value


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
        args.payload
        or args.mass_scale
        or args.identified is not None
        or args.sigma is not None
        or args.vary
    )


def identification(args: argparse.Namespace) -> Any:
    """The identification ``--identified`` names, or None.

    Raises:
        ConfigError: ``--sigma`` or ``--vary`` without ``--identified``, ``--identified``
            without ``--sigma``, with ``--payload`` or ``--mass-scale``, or a folder.
        HistoryFormatError: the file is missing, or not an identification.
    """
    from ..errors import ConfigError
    from ..ilc.identified import Identification

    if args.identified is None:
        for given, flag in ((args.sigma, "--sigma"), (args.vary, "--vary")):
            if given is not None:
                shown = f"{given:g}" if isinstance(given, float) else " ".join(given)
                raise ConfigError(
                    f"{flag} {shown} needs an identification: give --identified FILE (what "
                    "`pd-ilc identify --json FILE` wrote) with it, or a range with --payload "
                    "or --mass-scale",
                    name=flag.lstrip("-"),
                    value=given,
                )
        return None
    if args.sigma is None:
        raise ConfigError(
            f"--identified {args.identified} needs the box's half-width: give --sigma K "
            "(standard deviations, e.g. --sigma 2)",
            name="sigma",
            value=None,
        )
    if args.payload or args.mass_scale:
        raise ConfigError(
            "--identified gives the box by itself (the identified parameters); leave out "
            "--payload and --mass-scale, or --identified",
            name="identified",
            value=args.identified,
        )
    if Path(args.identified).is_dir():
        raise ConfigError(
            f"--identified {args.identified} is a folder; give the JSON file `pd-ilc "
            "identify ... --json FILE` wrote",
            name="identified",
            value=args.identified,
        )
    return Identification.load(args.identified)


def parameter_set(args: argparse.Namespace, identified: Any = None) -> Any:
    """The box of the command line (payloads, then mass scales; or the identification's).

    Args:
        args: the parsed command line.
        identified: the identification of ``--identified`` (:func:`identification`).

    Raises:
        ConfigError: ``--observe`` with a range, a bad refine, or a confidence box that
            leaves the physical values (:func:`~pd_ilc.analysis.confidence_box.confidence_box`).
    """
    from ..errors import ConfigError
    from ..model.parameter_set import ParameterSet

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
    if identified is not None:
        from ..analysis.confidence_box import confidence_box

        return confidence_box(identified, args.sigma, vary=args.vary)
    return ParameterSet((*(args.payload or ()), *(args.mass_scale or ())))


def run(args: argparse.Namespace) -> int:
    """Certify the cases over the box; print the worst case and the points of each."""
    from .._version import __version__
    from ..analysis.robust import certify_robust
    from ..config.paper import resolve_experiment
    from ..errors import ConfigError
    from ._format import print_controller, write_report

    identified = identification(args)
    box = parameter_set(args, identified)
    exp = resolve_experiment(args.experiment)
    # The plant's base: the experiment's robot, or the identified one the box moves.
    robot = exp.robot if identified is None else identified.robot_model(exp.robot)
    box.check(robot)  # an unknown frame or link, before any case is certified
    search = args.search or ("grid" if identified is None else "axes")
    duration = exp.settings.duration if args.duration is None else args.duration
    names = [c.name for c in exp.cases] if not args.case else list(args.case)
    if identified is None:
        over = ", ".join(f"{r.name} {r.low:g} .. {r.high:g} [{r.unit}]" for r in box.ranges)
    else:
        over = (
            f"the identification {args.identified} at +-{args.sigma:g} sigma ({box.size} "
            f"parameters; a model-based law learns on the identified robot)"
        )
    print(
        f"pd-ilc {__version__}: robust certificate of {exp.name!r} along qd over {over}, "
        f"{exp.settings.n_trials} trials of {duration:g} s at dt = {exp.settings.dt:g} s, "
        f"{search} search"
    )
    print_controller(exp.settings.controller)
    report: dict[str, Any] = {}
    certified: dict[str, Any] = {}
    for name in names:
        spec = exp.run_of(name).replace(duration=duration)
        law, model = _law_on(spec.law, robot, identified is not None)
        try:
            cert = certify_robust(
                robot,
                exp.trajectory,
                law,
                box,
                n_trials=exp.settings.n_trials,
                duration=duration,
                dt=exp.settings.dt,
                grid=args.grid,
                refine=args.refine,
                iterations=args.iterations,
                controller=exp.settings.controller,
                search=search,
                curvature=args.curvature,
            )
        except ConfigError as exc:
            if exc.name != "law":
                raise
            print(f"\ncase {name!r}: not certified: {exc}")
            report[name] = {"certified": False, "reason": str(exc)}
            continue
        _print(name, cert, model)
        report[name] = {"certified": True, "model": model, **cert.to_dict()}
        certified[name] = cert

    def save_figure(path: Path) -> None:
        from ..plots import save_robust_figure

        save_robust_figure(certified, path)

    write_report(args, report, save_figure)
    return 0


def _law_on(law: Any, robot: Any, identified: bool) -> tuple[Any, str]:
    """The law to certify and what its model is: a model-based law's is the identified robot."""
    from ..ilc.laws.model_based import ModelBasedLaw

    if not isinstance(law, ModelBasedLaw):
        return law, "none (the law's update takes no model)"
    if not identified:
        return law, f"{law.robot.name} (the experiment's robot)"
    return dataclasses.replace(law, robot=robot), f"{robot.name} (the identified robot)"


def _print(name: str, cert: Any, model: str) -> None:
    names = cert.parameters.names
    print(
        f"\ncase {name!r} (law {cert.law}, model {model}): {len(cert.points)} plants, "
        f"pairs {list(cert.pairs)}"
    )
    if cert.search == "axes":
        _print_axes(cert)
    else:
        _print_grid(cert)
    at = ", ".join(f"{n} = {v:g}" for n, v in zip(names, cert.worst.values, strict=True))
    step = ", ".join(f"{n} {r:g}" for n, r in zip(names, cert.resolution, strict=True))
    print(
        f"worst norm {cert.norm:.6f} at {at}; worst radius {cert.spectral_radius:.6f}; "
        f"verdict: {cert.verdict} ({cert.bound}, resolution at the worst point: {step})"
    )
    if cert.between is not None:
        kappa = ", ".join(
            f"{n} {k:.3g} [1/{u}^2]"
            for n, k, u in zip(names, cert.between.curvature, cert.parameters.units, strict=True)
        )
        print(
            f"between the grid points (curvature estimate): norm <= {cert.between.norm:.6f}; "
            f"curvature {kappa}"
        )
    for warning in cert.warnings:
        print(f"warning: {warning}")


def _print_axes(cert: Any) -> None:
    """One line per parameter: its ends and the norm there, the others at the centre."""
    ranges = cert.parameters.ranges
    first = cert.points[0]  # the axis search evaluates the centre first
    at = {p.values: p for p in cert.points}
    print(f"centre: norm {first.norm:.6f}, radius {first.spectral_radius:.6f}")
    width = max(len(f"{r.name} [{r.unit}]") for r in ranges)
    print(
        f"{'parameter':<{width}} {'low':>12} {'high':>12} {'norm at low':>12} {'norm at high':>12}"
    )
    effects = []
    for i, item in enumerate(ranges):
        norms = []
        for end in (item.low, item.high):
            point = at.get((*first.values[:i], end, *first.values[i + 1 :]))
            norms.append(math.nan if point is None else point.norm)
        effects.append((max(norms), item.name))
        label = f"{item.name} [{item.unit}]"
        print(
            f"{label:<{width}} {item.low:>12.6g} {item.high:>12.6g} {norms[0]:>12.6f} "
            f"{norms[1]:>12.6f}"
        )
    norm, worst = max(effects)
    print(f"largest norm of one parameter alone: {norm:.6f} ({worst})")
    for p in cert.points:
        moved = sum(v != c for v, c in zip(p.values, first.values, strict=True))
        if p.refined or moved > 1:
            what = "refined" if p.refined else "worse vertex"
            print(f"{what}: norm {p.norm:.6f}, radius {p.spectral_radius:.6f}")


def _print_grid(cert: Any) -> None:
    names, units = cert.parameters.names, cert.parameters.units
    header = " ".join(f"{n + ' [' + u + ']':>24}" for n, u in zip(names, units, strict=True))
    print(f"{header} {'norm':>10} {'radius':>10} {'pair':>6}")
    for p in sorted(cert.points, key=lambda p: p.values):
        cells = " ".join(f"{v:>24.6g}" for v in p.values)
        mark = " (refined)" if p.refined else ""
        print(
            f"{cells} {p.norm:>10.6f} {p.spectral_radius:>10.6f} {p.trial:>3}->{p.trial + 1}{mark}"
        )
