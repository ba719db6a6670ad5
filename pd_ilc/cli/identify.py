"""``pd-ilc identify``: a payload, link bodies and friction from a folder's stored trials."""

from __future__ import annotations

import argparse
from typing import Any

from .._version import __version__
from ._format import nonnegative_int, output_file, positive_float, write_report

#: The unit of each parameter, by the last part of its name.
_UNITS = {
    "m": "kg",
    "mcx": "kg m",
    "mcy": "kg m",
    "mcz": "kg m",
    "viscous": "N m s/rad",
    "coulomb": "N m",
}


def add(sub: Any) -> None:
    """Add the ``identify`` subcommand to ``sub``."""
    p = sub.add_parser(
        "identify",
        help="identify a payload, link bodies and joint friction from stored trials",
        description="Fit the chosen parameters (a payload on a frame, the ten inertial "
        "parameters of links, viscous and Coulomb friction per joint) to the trials a "
        "result folder (`pd-ilc run --out`) or a session folder (`pd-ilc learn`) stores, by "
        "least squares on Pinocchio's joint-torque regressor; print the estimates with "
        "their standard deviations and a fit report per trial. Nothing is written unless "
        "--json is given.",
    )
    p.add_argument("dir", help="a result or session folder")
    p.add_argument("--payload", metavar="FRAME", help="identify a payload attached at FRAME")
    p.add_argument(
        "--link",
        metavar="NAME",
        action="append",
        default=[],
        help="identify the inertial parameters of link NAME's body (repeatable)",
    )
    p.add_argument("--friction", action="store_true", help="identify joint friction")
    p.add_argument(
        "--velocity-scale",
        type=positive_float,
        default=None,
        help="Coulomb regularisation velocity v_s [rad/s] (default 0.01)",
    )
    p.add_argument(
        "--bandwidth",
        type=positive_float,
        default=None,
        help="the differentiator's -3 dB bandwidth [Hz] (default 40)",
    )
    p.add_argument("--case", default=None, help="the case whose trials to use (default the only)")
    p.add_argument(
        "--trial",
        type=nonnegative_int,
        action="append",
        default=None,
        help="use this trial (repeatable; default every complete trial)",
    )
    p.add_argument(
        "--robot", default=None, help="the nominal robot (default the one the folder records)"
    )
    p.add_argument("--experiment", default=None, help="take the robot from this experiment file")
    p.add_argument("--json", type=output_file("--json"), help="write the identification here")
    p.set_defaults(func=run, plot=None)


def run(args: argparse.Namespace) -> int:
    """Identify, print the table and the fit report."""
    from ..errors import ConfigError
    from ..ilc.identification import DEFAULT_BANDWIDTH, IdentificationSet
    from ..model.friction import VELOCITY_SCALE
    from ..results.identification import identify_folder

    if args.payload is None and not args.link and not args.friction:
        raise ConfigError(
            "nothing to identify: give --payload FRAME, --link NAME or --friction",
            name="parameters",
            value=None,
        )
    parameters = IdentificationSet(
        payload=args.payload,
        links=tuple(args.link),
        friction=bool(args.friction),
        velocity_scale=VELOCITY_SCALE if args.velocity_scale is None else args.velocity_scale,
    )
    ident = identify_folder(
        args.dir,
        parameters,
        case=args.case,
        trials=args.trial,
        robot=args.robot,
        experiment=args.experiment,
        bandwidth=DEFAULT_BANDWIDTH if args.bandwidth is None else args.bandwidth,
    )
    trials = ", ".join(str(fit.trial) for fit in ident.trials)
    print(
        f"pd-ilc {__version__}: identification of {ident.robot} from {args.dir} "
        f"(trials {trials}; torque hold {ident.hold}; differentiator {ident.window} samples, "
        f"-3 dB at {ident.bandwidth:.3g} Hz)"
    )
    print(_parameter_table(ident))
    if ident.payload is not None:
        payload = ident.payload
        com = ", ".join(f"{c:.4g}" for c in payload.com)
        print(f"\npayload at {payload.name}: {payload.mass:.5g} kg, centre of mass ({com}) m")
    print(f"(made physically consistent by: {ident.consistency})")
    print(_fit_table(ident))
    write_report(args, ident.describe(), lambda path: None)
    return 0


def _parameter_table(ident: Any) -> str:
    urdf = {}
    for body in ident.links:
        for i, name in enumerate(ident.parameter_names):
            if name.startswith(f"{body.name}."):
                urdf[name] = body.urdf[i % 10]
    lines = [
        "",
        f"{'parameter':<34} {'estimate':>12} {'std':>10} {'rel. std':>9} {'URDF':>11}  unit",
    ]
    for name, value, std in zip(ident.parameter_names, ident.estimate, ident.std, strict=True):
        key = name.rsplit(".", 1)[1]
        unit = _UNITS.get(key, "kg m^2")
        relative = f"{100 * std / abs(value):.2g}%" if value != 0 else "-"
        nominal = f"{urdf[name]:.5g}" if name in urdf else "-"
        lines.append(f"{name:<34} {value:>12.5g} {std:>10.2g} {relative:>9} {nominal:>11}  {unit}")
    return "\n".join(lines)


def _fit_table(ident: Any) -> str:
    joints = len(ident.joint_names)
    lines = [
        "",
        "fit per trial (residual RMS per joint [N m], condition number of the scaled regressor):",
        f"{'trial':>5} {'samples':>7} {'condition':>10}  residual RMS",
    ]
    for fit in ident.trials:
        rms = " ".join(f"{r:.2e}" for r in fit.residual_rms[:joints])
        lines.append(f"{fit.trial:>5} {fit.n_samples:>7} {fit.condition_number:>10.3g}  {rms}")
        if fit.poorly_excited:
            lines.append(f"      poorly excited: {', '.join(fit.poorly_excited)}")
    return "\n".join(lines)
