"""The settings types of pd_ilc.sim.settings: the check of a settings argument."""

from __future__ import annotations

import pytest

import pd_ilc
from pd_ilc.config import RunSpec
from pd_ilc.errors import ConfigError
from pd_ilc.sim import RunSettings, TrialSettings, TrialSpec
from pd_ilc.sim.settings import check_settings


def test_check_settings_accepts_its_class_and_subclasses():
    check_settings(TrialSettings(), TrialSettings, "TrialSpec.settings")
    check_settings(RunSettings(), TrialSettings, "TrialSpec.settings")
    check_settings(RunSettings(), RunSettings, "RunSpec.settings")


def test_check_settings_names_where_and_what():
    with pytest.raises(
        ConfigError, match=r"^RunSpec\.settings must be a RunSettings, got TrialSettings\("
    ) as info:
        check_settings(TrialSettings(), RunSettings, "RunSpec.settings")
    assert info.value.name == "settings"


def test_every_front_door_refuses_settings_of_another_type(paper_robot):
    law = pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0)
    qd = pd_ilc.paper_trajectory()
    with pytest.raises(ConfigError, match=r"^TrialSpec\.settings must be a TrialSettings, got"):
        TrialSpec(kp=1.0, kd=1.0, settings={"torque_limit": 1.0})
    with pytest.raises(ConfigError, match=r"^LearningRun\.settings must be a TrialSettings"):
        pd_ilc.LearningRun(law, settings=3)
    with pytest.raises(ConfigError, match=r"^RunSpec\.settings must be a RunSettings, got"):
        RunSpec(paper_robot, qd, law, settings=TrialSettings())
