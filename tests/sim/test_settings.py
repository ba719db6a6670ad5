"""The settings types of pd_ilc.sim.settings: each front door checks a settings argument."""

from __future__ import annotations

import pytest

import pd_ilc
from pd_ilc.config import RunSpec
from pd_ilc.errors import ArgumentTypeError
from pd_ilc.sim import TrialSettings, TrialSpec


def test_every_front_door_refuses_settings_of_another_type(paper_robot):
    law = pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0)
    qd = pd_ilc.paper_trajectory()
    with pytest.raises(ArgumentTypeError, match=r"^settings must be a TrialSettings .*\(dict\)$"):
        TrialSpec(kp=1.0, kd=1.0, settings={"torque_limit": 1.0})
    with pytest.raises(ArgumentTypeError, match=r"^settings must be a TrialSettings .*\(int\)$"):
        pd_ilc.LearningRun(law, settings=3)
    with pytest.raises(
        ArgumentTypeError, match=r"^settings must be a RunSettings.*TrialSettings\("
    ):
        RunSpec(paper_robot, qd, law, settings=TrialSettings())
