"""What a history records of its run (pd_ilc.ilc.provenance)."""

from __future__ import annotations

import json

import pd_ilc
from pd_ilc.ilc.provenance import run_metadata
from pd_ilc.model.plant_changes import with_payload
from pd_ilc.sim import RunSettings
from pd_ilc.sim.plant import SimulatedPlant


def test_a_model_plant_is_recorded_by_its_inertias_not_by_its_objects(paper_robot):
    law = pd_ilc.FixedPDLaw(kp=100.0, kd=100.0)
    traj = pd_ilc.paper_trajectory()

    def entry(plant):
        return run_metadata(paper_robot, traj, law, RunSettings(plant=plant))["plant"]

    one, again = with_payload(paper_robot, 1.0, "tool"), with_payload(paper_robot, 1.0, "tool")
    assert entry(one) == entry(again)  # equal plants, equal records (no addresses)
    assert json.dumps(entry(one))  # JSON-able
    assert entry(SimulatedPlant(one)) == entry(one)
    heavier = entry(with_payload(paper_robot, 1.5, "tool"))
    assert heavier["inertia_sha256"] != entry(one)["inertia_sha256"]
    assert heavier["masses"][-1] == entry(one)["masses"][-1] + 0.5
    assert "at 0x" not in json.dumps(entry(one))
