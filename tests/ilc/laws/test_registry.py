"""laws/registry.py: the one table of every law, one name per law, built as its class."""

from __future__ import annotations

import re

import numpy as np
import pytest

import pd_ilc
import pd_ilc.ilc.laws as laws
from pd_ilc.errors import ConfigError
from pd_ilc.ilc.laws import (
    LAWS,
    Q_CUTOFF,
    DTypeLaw,
    FixedPDLaw,
    GradientLaw,
    LearningLaw,
    ModelBasedLaw,
    NormOptimalLaw,
    PDFeedbackLaw,
    PTypeLaw,
    QFilteredPDLaw,
    QSwitchedPDLaw,
    SwitchedPDLaw,
    doubling_schedule,
    law_info,
    make_law,
    paper_schedule,
)

KP = np.diag([210.0, 180.0])
KD = np.diag([150.0, 120.0])
ROBOT = pd_ilc.load_robot("paper")
ARM = {"robot": ROBOT, "trajectory": pd_ilc.paper_trajectory()}


def _same(a: LearningLaw, b: LearningLaw) -> None:
    assert type(a) is type(b)
    assert a.name == b.name
    assert a.describe() == b.describe()


def _by_hand(kind: str) -> LearningLaw:
    """The law ``kind`` on base gains KP, KD, built from its class."""
    return {
        "switched": lambda: SwitchedPDLaw(kp0=KP, kd0=KD, schedule=paper_schedule),
        "fixed": lambda: FixedPDLaw(kp=KP, kd=KD),
        "pd-feedback": lambda: PDFeedbackLaw(kp=KP, kd=KD),
        "p-type": lambda: PTypeLaw(learning_gain=KP, kp=KP, kd=KD),
        "d-type": lambda: DTypeLaw(learning_gain=KD, kp=KP, kd=KD),
        "q-filtered": lambda: QFilteredPDLaw(kp=KP, kd=KD, cutoff=Q_CUTOFF),
        "q-switched": lambda: QSwitchedPDLaw(
            kp=KP, kd=KD, cutoff=Q_CUTOFF, schedule=paper_schedule
        ),
        "norm-optimal": lambda: NormOptimalLaw(kp=KP, kd=KD, **ARM),
        "gradient": lambda: GradientLaw(kp=KP, kd=KD, **ARM),
    }[kind]()


def _make(kind: str, **kw) -> LearningLaw:
    return make_law(kind, kp0=KP, kd0=KD, **(ARM if LAWS[kind].model_based else {}), **kw)


@pytest.mark.parametrize("kind", list(LAWS))
def test_every_law_is_built_as_its_class(kind):
    _same(_make(kind), _by_hand(kind))
    law = _make(kind, name="mine")
    assert law.name == "mine" and law.describe()["name"] == "mine"
    assert law.describe()["law"] == kind  # a label does not rename the law
    law.check(6, 2)


@pytest.mark.parametrize("kind", list(LAWS))
def test_one_name_per_law(kind):
    """The key, the class's kind, the default name and describe()["law"] are one string."""
    info = LAWS[kind]
    law = _make(kind)
    assert info.kind == kind
    assert info.law_class.kind == kind
    assert type(law) is info.law_class
    assert law.name == kind
    assert law.describe()["law"] == kind


def _camel(kind: str) -> str:
    return "".join(
        part.upper() if len(part) <= 2 else part.capitalize() for part in kind.split("-")
    )


def test_the_table_has_every_law_class_and_its_names_follow_one_convention():
    exported = {
        getattr(laws, name)
        for name in laws.__all__
        if isinstance(getattr(laws, name), type) and name.endswith("Law")
    }
    bases = {LearningLaw, ModelBasedLaw}
    assert {info.law_class for info in LAWS.values()} == exported - bases
    assert len(LAWS) == 9
    # the class is the name in CamelCase + Law, + PD for the laws that learn T^{j-1}
    pd_ilc_laws = {"switched", "fixed", "q-filtered", "q-switched"}
    for kind, info in LAWS.items():
        suffix = "PDLaw" if kind in pd_ilc_laws else "Law"
        assert info.law_class.__name__ == _camel(kind) + suffix
        assert getattr(pd_ilc, info.law_class.__name__) is info.law_class


def test_the_table_says_what_each_law_takes():
    assert list(LAWS) == [
        "switched",
        "fixed",
        "pd-feedback",
        "p-type",
        "d-type",
        "q-filtered",
        "q-switched",
        "norm-optimal",
        "gradient",
    ]
    assert [k for k, info in LAWS.items() if info.takes_schedule] == ["switched", "q-switched"]
    assert [k for k, info in LAWS.items() if info.model_based] == ["norm-optimal", "gradient"]
    assert [k for k, info in LAWS.items() if info.takes_q_cutoff] == ["q-filtered", "q-switched"]
    assert all(info.description for info in LAWS.values())
    assert "10 Hz" in LAWS["q-filtered"].description
    # the options are keyword arguments of the class; only the model-based laws have some
    for kind, info in LAWS.items():
        assert bool(info.options) == info.model_based
        fields = info.law_class.__dataclass_fields__  # type: ignore[attr-defined]
        assert all(fields[option].init for option in info.options), kind
    assert "r" in LAWS["norm-optimal"].options and "gamma" in LAWS["gradient"].options
    with pytest.raises(TypeError):
        LAWS["fixed"] = LAWS["switched"]  # type: ignore[index]


def test_experiment_file_laws_are_built_as_before():
    """An experiment file's switched law: the file's schedule and the case name."""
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
    assert isinstance(law, QSwitchedPDLaw)
    assert law.schedule is doubling_schedule and law.cutoff == 5.0 and law.name == "q-switched"
    fixed = make_law("fixed", kp0=KP, kd0=KD, q_cutoff=5.0)  # a law without Q ignores it
    _same(fixed, FixedPDLaw(kp=KP, kd=KD))


def test_bad_names_list_the_choices():
    with pytest.raises(ConfigError, match=r"unknown law 'ptype'; choose from \['switched'") as e:
        make_law("ptype", kp0=1.0, kd0=1.0)
    assert e.value.name == "law" and e.value.value == "ptype"
    assert "'gradient'" in str(e.value)  # every law, model-based ones included
    with pytest.raises(ConfigError, match=r"unknown law 'ptype'; choose from \['switched'"):
        law_info("ptype")
    assert law_info("p-type") is LAWS["p-type"]
    switching = re.escape("['switched', 'q-switched']")
    with pytest.raises(ConfigError, match=rf"the fixed law has no schedule .* {switching}") as e:
        make_law("fixed", kp0=1.0, kd0=1.0, schedule="paper")
    assert e.value.name == "schedule"
    with pytest.raises(ConfigError, match=rf"the gradient law has no schedule .* {switching}"):
        make_law("gradient", kp0=1.0, kd0=1.0, schedule="paper", **ARM)
    with pytest.raises(ConfigError, match="unknown schedule"):
        make_law("switched", kp0=1.0, kd0=1.0, schedule="fast")


def test_a_non_law_is_refused_with_the_names():
    laws.check_law(FixedPDLaw(kp=1.0, kd=1.0))
    for bad in (None, "switched", FixedPDLaw):
        with pytest.raises(
            ConfigError, match=r"law must be a learning law, e\.g\. SwitchedPDLaw.*'gradient'\]"
        ):
            laws.check_law(bad)


def test_an_entry_takes_only_options_its_class_has():
    with pytest.raises(ConfigError, match=r"options \['r'\] are no arguments of FixedPDLaw"):
        laws.LawInfo("fixed", FixedPDLaw, lambda kp0, kd0: {"kp": kp0, "kd": kd0}, options=("r",))
