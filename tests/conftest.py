"""Shared test set-up: a non-interactive matplotlib backend, figures closed after each test."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import pytest

import pd_ilc


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="session")
def paper_robot() -> pd_ilc.RobotModel:
    return pd_ilc.load_robot("paper")


@pytest.fixture(scope="session")
def paper_result():
    """The full reference case (six trials, switched and fixed), computed once."""
    from pd_ilc.runs import run_paper

    return run_paper()
