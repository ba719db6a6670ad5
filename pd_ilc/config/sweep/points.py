"""A sweep's point as the run it stands for (:func:`point_run`, the one place)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ...errors import ConfigError
from ...ilc.laws import LAWS, SCHEDULES
from ...model.disturbance import Disturbance, PaperDisturbance, RandomDisturbance, SumDisturbance
from ...model.noise import GaussianNoise, MeasurementNoise
from ...model.plant_changes import PayloadSchedule, with_payload
from ...model.robot import RobotModel
from ...model.trajectory import sample
from ..experiment import Experiment
from ..keys import lookup
from ..run_spec import LawSpec, RunSpec
from .description import PARAMETERS, BaseFile, PayloadSpec, Point, Sweep, base_experiment

#: Plants with a payload, by (base, mass, frame, offset): one object per plant, so that the
#: points that carry it share it (and a batch).
_PLANTS: dict[tuple[Any, ...], Any] = {}


def point_run(sweep: Sweep, point: Point) -> RunSpec:
    """The run of one point: its base case with the point's parameters applied.

    The run's ``name`` is the case's, its ``law_spec.kind`` the law's registry name.

    Raises:
        ConfigError: a parameter value the run cannot take (the message names it).
    """
    p = dict(point.params)
    base = sweep.bases[0]
    if "robot" in p:
        base = next(b for b in sweep.bases if b.key == p["robot"])
    exp = base_experiment(base)
    names = [c.name for c in exp.cases]
    case_name = p.get("case", names[0])
    if case_name not in names:
        raise ConfigError(f"case {case_name!r} is not in {names}", name="case", value=case_name)
    base_spec = exp.cases[names.index(case_name)].law_spec
    if base_spec is None:  # pragma: no cover - experiment files build every case by name
        raise ConfigError(f"cannot sweep case {case_name!r}", name="case", value=case_name)
    scale = _positive("gain_scale", lookup(p, PARAMETERS, "gain_scale"), strict=True)
    law_spec = _law_of(base_spec.scaled(scale), p)
    law = law_spec.build(case_name)
    n_trials = sweep.trials if sweep.trials is not None else exp.settings.n_trials
    duration = sweep.duration if sweep.duration is not None else exp.settings.duration
    law.check(n_trials, exp.robot.nv)
    robot = exp.robot
    return RunSpec(
        robot=robot,
        trajectory=exp.trajectory,
        law=law,
        name=case_name,
        # The experiment's own integrator, as `pd-ilc run` uses it: both backends give the
        # same bits batched or alone (the kernel runs each member alone; the NumPy stepper
        # steps each member with the arithmetic it gets alone), so tables do not depend on
        # chunking or the sweep backend.
        settings=exp.settings.replace(
            n_trials=n_trials,
            duration=duration,
            disturbance=_disturbance_of(exp.settings.disturbance, p),
            measurement_noise=_noise_of(exp.settings.measurement_noise, p),
            plant=_plant_of(sweep, base, exp, p),
            initial_state=_initial_state_of(exp, p),
        ),
        law_spec=law_spec,
    )


def _law_of(spec: LawSpec, p: dict[str, Any]) -> LawSpec:
    """The point's law: ``law`` (default the case's) with ``schedule`` (``"fixed"``: beta = 1).

    Without ``law``, the schedule ``"fixed"`` gives the fixed law and another schedule
    the switched law (when the case's law has no schedule), as before laws could be named.
    """
    kind = str(p.get("law", spec.kind))
    if "schedule" not in p:
        return spec.as_kind(kind)
    schedule = p["schedule"]
    if isinstance(schedule, str) and schedule == "fixed":
        if "law" not in p:
            kind = "fixed" if kind in ("fixed", "switched") else kind
        if LAWS.get(kind, LAWS["fixed"]).takes_schedule:
            raise ConfigError(
                f"schedule 'fixed' (beta = 1) and law {kind!r} (which switches its gains) "
                "contradict each other; use law = 'fixed', or another schedule",
                name="schedule",
                value=schedule,
            )
        return spec.as_kind(kind)
    if isinstance(schedule, str) and schedule not in SCHEDULES:
        raise ConfigError(
            f"schedule {schedule!r} is not one of fixed, {', '.join(SCHEDULES)} or "
            "a list of numbers",
            name="schedule",
            value=schedule,
        )
    if "law" not in p and kind == "fixed":
        kind = "switched"
    if kind in LAWS and not LAWS[kind].takes_schedule:
        switching = ", ".join(k for k, info in LAWS.items() if info.takes_schedule)
        raise ConfigError(
            f"the {kind} law has no schedule (beta = 1); vary the schedule with a law that "
            f"switches its gains ({switching})",
            name="schedule",
            value=schedule,
        )
    return dataclasses.replace(spec.as_kind(kind), schedule=schedule)


def _disturbance_of(disturbance: Disturbance | None, p: dict[str, Any]) -> Disturbance | None:
    if disturbance is not None and "seed" in p:
        disturbance = _reseeded(disturbance, int(p["seed"]))
    if "disturbance_amplitude" in p and disturbance is not None:
        disturbance = _scaled(disturbance, _finite("disturbance_amplitude", p, ""))
    return disturbance


def _noise_of(noise: MeasurementNoise | None, p: dict[str, Any]) -> MeasurementNoise | None:
    if "noise_q_std" in p or "noise_dq_std" in p or (noise is not None and "seed" in p):
        own = noise if isinstance(noise, GaussianNoise) else None
        q_std = p.get("noise_q_std", 0.0 if own is None else own.q_std)
        dq_std = p.get("noise_dq_std", 0.0 if own is None else own.dq_std)
        seed = int(p["seed"]) + 1 if "seed" in p else (0 if own is None else own.seed)
        return GaussianNoise(
            q_std=_positive("noise_q_std", q_std, strict=False),
            dq_std=_positive("noise_dq_std", dq_std, strict=False),
            seed=seed,
        )
    return noise


def _initial_state_of(exp: Experiment, p: dict[str, Any]) -> tuple[Any, Any] | None:
    initial_state = exp.settings.initial_state
    if "initial_error" in p:
        offset = _finite("initial_error", p, " [rad]")
        if initial_state is None:
            start = sample(exp.trajectory, np.array([0.0]), nv=exp.robot.nv)
            q0, dq0 = start.q[0], start.dq[0]
        else:
            q0, dq0 = (np.asarray(x, dtype=float) for x in initial_state)
        initial_state = (q0 + offset, np.array(dq0, dtype=float))
    return initial_state


def _plant_of(sweep: Sweep, base: BaseFile, exp: Experiment, p: dict[str, Any]) -> Any:
    plant = exp.settings.plant
    mass = _positive("payload_mass", float(p.get("payload_mass", 0.0)), strict=False)
    if mass == 0.0:
        return plant
    if not (plant is None or isinstance(plant, RobotModel)):
        raise ConfigError(
            f"base experiment {base.path} already changes its plant between trials "
            "([plant] schedule); payload_mass needs a base without one",
            name="payload_mass",
            value=mass,
        )
    assert sweep.payload is not None  # load_sweep checked it
    spec = sweep.payload
    nominal = plant if plant is not None else exp.robot
    if spec.from_trial == 0:
        return _payload_plant(base, nominal, mass, spec)
    return PayloadSchedule(nominal, spec.frame, {spec.from_trial: mass}, spec.offset)


def _scaled(disturbance: Disturbance, factor: float) -> Disturbance:
    if isinstance(disturbance, PaperDisturbance):
        return dataclasses.replace(disturbance, amplitude=disturbance.amplitude * factor)
    if isinstance(disturbance, RandomDisturbance):
        std = tuple(s * factor for s in np.broadcast_to(disturbance.std, (disturbance.nv,)))
        return dataclasses.replace(disturbance, std=std)
    if isinstance(disturbance, SumDisturbance):
        return SumDisturbance(tuple(_scaled(p, factor) for p in disturbance.parts))
    raise ConfigError(
        f"cannot scale a disturbance of type {type(disturbance).__name__}; "
        "disturbance_amplitude scales the experiment file's paper and random disturbances",
        name="disturbance_amplitude",
        value=factor,
    )


def _reseeded(disturbance: Disturbance, seed: int) -> Disturbance:
    if isinstance(disturbance, RandomDisturbance):
        return dataclasses.replace(disturbance, seed=seed)
    if isinstance(disturbance, SumDisturbance):
        return SumDisturbance(tuple(_reseeded(p, seed) for p in disturbance.parts))
    return disturbance


def _finite(name: str, p: dict[str, Any], unit: str) -> float:
    value = float(p[name])
    if not np.isfinite(value):
        raise ConfigError(f"{name} = {value!r} must be finite{unit}", name=name, value=value)
    return value


def _positive(name: str, value: float, *, strict: bool) -> float:
    ok = np.isfinite(value) and (value > 0 if strict else value >= 0)
    if not ok:
        raise ConfigError(
            f"parameter {name} = {value!r} must be finite and {'>' if strict else '>='} 0; "
            f"fix it in the sweep file ({PARAMETERS[name].description})",
            name=name,
            value=value,
        )
    return float(value)


def _payload_plant(base: BaseFile, nominal: Any, mass: float, spec: PayloadSpec) -> Any:
    key = (base.path, base.sha256, mass, spec.frame, spec.offset)
    plant = _PLANTS.get(key)
    if plant is None:
        plant = with_payload(nominal, mass, spec.frame, offset=spec.offset)
        _PLANTS[key] = plant
    return plant


__all__ = ["point_run"]
