"""Identification from a result or session folder's stored trials (``pd-ilc identify``).

A folder written by ``pd-ilc run --out`` or a session (``pd-ilc learn``) stores every
complete trial (``trials/<case>/trial_NNNN.npz``, or the case's history once it is
complete); :func:`identify_folder` reads them (every file verified) and identifies with
:func:`pd_ilc.ilc.identification.identify`. The robot and the hold come from the folder:

- the robot: a session's experiment file (its fingerprint names it), else the robot a
  complete case's history records (its source, joints and locked joints, at the URDF
  loader's gravity); an experiment file or a robot given here overrides it;
- the hold: ``"zoh"`` for a run or a session with a sampled ``[controller]`` (its
  recorded torque row k acts over [t_k, t_k+1), as the drive held it), else
  ``"continuous"`` (a continuous PD).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .._arguments import check_paths
from ..config.experiment import load_experiment
from ..errors import ConfigError
from ..ilc.identification import DEFAULT_BANDWIDTH, IdentificationSet, identify
from ..ilc.identified import Identification
from ..model.robot import RobotModel, load_robot
from .folder import ResultFolder


def identify_folder(
    folder: str | Path,
    parameters: IdentificationSet,
    *,
    case: str | None = None,
    trials: Sequence[int] | None = None,
    robot: RobotModel | str | None = None,
    experiment: str | Path | None = None,
    bandwidth: float = DEFAULT_BANDWIDTH,
) -> Identification:
    """Identify ``parameters`` from the stored trials of a result or session folder.

    Args:
        folder: the folder (``pd-ilc run --out DIR``, or a session's).
        parameters: what to identify.
        case: the case whose trials are used (default the folder's only case).
        trials: the trials to use, by index (default every complete one).
        robot: the nominal robot, or what :func:`~pd_ilc.model.robot.load_robot` takes
            (default the folder's, see the module docstring).
        experiment: an experiment file whose robot to use instead.
        bandwidth: the differentiator's bandwidth [Hz].

    Returns:
        The :class:`~pd_ilc.ilc.identified.Identification` (nothing is written).

    Raises:
        HistoryFormatError: not a result folder, or a damaged file (named).
        ConfigError: no such case or trial, or the folder does not say its robot.
        IdentificationError: the trials cannot identify the set (see
            :func:`~pd_ilc.ilc.identification.identify`).
    """
    check_paths(folder=folder)
    store = ResultFolder.open(folder)
    name = _case(store, case)
    records = store.trials(name)
    if not records:
        raise ConfigError(
            f"case {name!r} in {store.root} has no complete trial yet; identify once a "
            "trial is stored",
            name="case",
            value=name,
        )
    if trials is not None:
        chosen = []
        for index in trials:
            if not 0 <= int(index) < len(records):
                raise ConfigError(
                    f"{store.root} holds trials 0 .. {len(records) - 1} of case {name!r}, "
                    f"not trial {index}; choose among those",
                    name="trials",
                    value=index,
                )
            chosen.append(records[int(index)])
        records = tuple(chosen)
    nominal = _robot(store, name, robot, experiment)
    return identify(nominal, records, parameters, hold=_hold(store), bandwidth=bandwidth)


def _case(store: ResultFolder, case: str | None) -> str:
    names = [c.name for c in store.cases()]
    if case is None:
        if len(names) == 1:
            return names[0]
        raise ConfigError(
            f"{store.root} holds cases {names}; choose one (case=..., or --case)",
            name="case",
            value=None,
        )
    if case not in names:
        raise ConfigError(
            f"{store.root} has no case {case!r}; its cases: {', '.join(names)}",
            name="case",
            value=case,
        )
    return case


def _hold(store: ResultFolder) -> str:
    # A session's log holds the torque the drive applied at each tick: held until the next
    # one where its [controller] is sampled (as a run's sampled trial), so both read alike.
    controller: Any = store.fingerprint.get("controller")
    if isinstance(controller, dict) and controller.get("hold") == "zoh":
        return "zoh"
    return "continuous"


def _robot(
    store: ResultFolder,
    case: str,
    robot: RobotModel | str | None,
    experiment: str | Path | None,
) -> RobotModel:
    if isinstance(robot, RobotModel):
        return robot
    if robot is not None:
        return load_robot(robot)
    if experiment is not None:
        return load_experiment(experiment).robot
    session = store.fingerprint.get("session")
    if isinstance(session, dict) and session.get("experiment"):
        source = Path(str(session["experiment"]))
        if source.is_file():
            return load_experiment(source).robot
    if store.case(case).complete:
        history = store.history(case)
        recorded = history.metadata.get("robot", {})
        if isinstance(recorded, dict) and "source" in recorded:
            locked = recorded.get("locked")
            return load_robot(
                str(recorded["source"]),
                joints=list(history.joint_names),
                locked=dict(locked) if isinstance(locked, dict) else None,
            )
    raise ConfigError(
        f"{store.root} does not say which robot recorded case {case!r} (the case is "
        "incomplete, or its experiment file is gone); give it (robot=..., or --robot / "
        "--experiment)",
        name="robot",
        value=None,
    )


__all__ = ["identify_folder"]
