"""The law registry: every law and schedule by name, built as each front door built it."""

from __future__ import annotations

import numpy as np
import pytest

from pd_ilc.errors import ConfigError
from pd_ilc.ilc.laws import (
    LAWS,
    Q_CUTOFF,
    SCHEDULES,
    DTypeILCLaw,
    FeedbackOnlyLaw,
    FixedPDLaw,
    LearningLaw,
    PTypeILCLaw,
    QFilteredPDLaw,
    SwitchedPDLaw,
    doubling_schedule,
    make_law,
    paper_schedule,
    resolve_schedule,
)

KP = np.diag([210.0, 180.0])
KD = np.diag([150.0, 120.0])


def _same(a: LearningLaw, b: LearningLaw) -> None:
    assert type(a) is type(b)
    assert a.name == b.name
    assert a.describe() == b.describe()


def _expected(kind: str) -> LearningLaw:
    """What compare.make_law built from a case with base gains KP, KD and the paper's
    schedule (the switched laws) before the registry."""
    return {
        "switched": SwitchedPDLaw(kp0=KP, kd0=KD, schedule=paper_schedule),
        "fixed": FixedPDLaw(kp=KP, kd=KD),
        "pd-feedback": FeedbackOnlyLaw(kp=KP, kd=KD),
        "p-type": PTypeILCLaw(learning_gain=KP, kp=KP, kd=KD),
        "d-type": DTypeILCLaw(learning_gain=KD, kp=KP, kd=KD),
        "q-filtered": QFilteredPDLaw(kp=KP, kd=KD, cutoff=Q_CUTOFF),
        "q-switched": QFilteredPDLaw(
            kp=KP, kd=KD, cutoff=Q_CUTOFF, schedule=paper_schedule, name="q-switched"
        ),
    }[kind]


@pytest.mark.parametrize("kind", list(LAWS))
def test_every_law_is_built_as_before(kind):
    _same(make_law(kind, kp0=KP, kd0=KD), _expected(kind))
    law = make_law(kind, kp0=KP, kd0=KD, name="mine")
    assert law.name == "mine" and law.describe()["name"] == "mine"
    law.check(6, 2)


def test_the_registry_lists_seven_laws_with_descriptions():
    assert list(LAWS) == [
        "switched",
        "fixed",
        "pd-feedback",
        "p-type",
        "d-type",
        "q-filtered",
        "q-switched",
    ]
    assert [k for k, info in LAWS.items() if info.takes_schedule] == ["switched", "q-switched"]
    assert all(info.description for info in LAWS.values())
    assert "10 Hz" in LAWS["q-filtered"].description


def test_experiment_file_laws_are_built_as_before():
    """spec.experiment built the switched law with the file's schedule and case name."""
    for raw, schedule in (("paper", paper_schedule), ("doubling", doubling_schedule)):
        law = make_law("switched", kp0=210.0, kd0=210.0, schedule=raw, name="case0")
        _same(law, SwitchedPDLaw(kp0=210.0, kd0=210.0, schedule=schedule, name="case0"))
    law = make_law("switched", kp0=210.0, kd0=210.0, schedule=[1, 3.0, 9.0], name="c")
    _same(law, SwitchedPDLaw(kp0=210.0, kd0=210.0, schedule=[1.0, 3.0, 9.0], name="c"))
    assert law.describe()["schedule"] == [1.0, 3.0, 9.0]
    _same(
        make_law("fixed", kp0=210.0, kd0=210.0, name="c"),
        FixedPDLaw(kp=210.0, kd=210.0, name="c"),
    )


def test_q_switched_takes_the_schedule_and_cutoff():
    law = make_law("q-switched", kp0=KP, kd0=KD, schedule="doubling", q_cutoff=5.0)
    assert isinstance(law, QFilteredPDLaw)
    assert law.schedule is doubling_schedule and law.cutoff == 5.0 and law.name == "q-switched"


def test_resolve_schedule():
    assert dict(SCHEDULES) == {"paper": paper_schedule, "doubling": doubling_schedule}
    assert resolve_schedule("paper") is paper_schedule
    assert resolve_schedule([1, 2.5]) == (1.0, 2.5)
    assert resolve_schedule(list(np.array([1, 2]))) == (1.0, 2.0)
    assert resolve_schedule(doubling_schedule) is doubling_schedule
    with pytest.raises(ConfigError, match=r"unknown schedule 'linear'; choose from \['paper'"):
        resolve_schedule("linear")
    with pytest.raises(ConfigError, match=r"expected a list of numbers beta\(0\)"):
        resolve_schedule([1.0, "2"])  # type: ignore[list-item]
    with pytest.raises(ConfigError, match=r"expected a list of numbers"):
        resolve_schedule([1.0, True])
    with pytest.raises(ConfigError, match=r"schedule must be one of \['paper', 'doubling'\]"):
        resolve_schedule(3.0)  # type: ignore[arg-type]


def test_bad_names_list_the_choices():
    with pytest.raises(ConfigError, match=r"unknown law 'ptype'; choose from \['switched'") as e:
        make_law("ptype", kp0=1.0, kd0=1.0)
    assert e.value.name == "law" and e.value.value == "ptype"
    with pytest.raises(
        ConfigError, match=r"the fixed law has no schedule .* \['switched', 'q-switched'\]"
    ) as e:
        make_law("fixed", kp0=1.0, kd0=1.0, schedule="paper")
    assert e.value.name == "schedule"
    with pytest.raises(ConfigError, match="unknown schedule"):
        make_law("switched", kp0=1.0, kd0=1.0, schedule="fast")
