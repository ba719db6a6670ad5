"""Histories the viewer tests draw: the paper's arm, and a folder like `pd-ilc paper` writes."""

from __future__ import annotations

from pathlib import Path

import pytest
from _browser import launch

import pd_ilc
from pd_ilc.config.paper import paper_case


@pytest.fixture(scope="module")
def paper_history() -> pd_ilc.History:
    """Three trials of 1.5 s of the paper's case (switched gains)."""
    case = paper_case(n_trials=3)
    return pd_ilc.run_ilc(
        case.robot,
        case.trajectory,
        case.switched_law(),
        n_trials=3,
        duration=1.5,
        disturbance=case.disturbance,
        name="switched",
    )


@pytest.fixture(scope="module")
def results_dir(tmp_path_factory, paper_history) -> Path:
    """A folder laid out like ``pd-ilc paper --out DIR`` (only the switched history)."""
    out = tmp_path_factory.mktemp("paper")
    paper_history.save(out / "switched")
    return out


@pytest.fixture(scope="session")
def browser():
    """One headless Chromium for every viewer test."""
    yield from launch()
