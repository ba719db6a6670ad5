"""The certificate's figure: handles returned, drawn where asked, one line set per case."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest

import pd_ilc
from pd_ilc.analysis.certificate import certify
from pd_ilc.plots import plot_certificate, save_certificate_figure


@pytest.fixture(scope="module")
def certificates(paper_robot):
    traj = pd_ilc.paper_trajectory()
    kw = {"n_trials": 3, "duration": 0.2, "dt": 1e-3}
    out = {}
    for law in (pd_ilc.FixedPDLaw(kp=210.0, kd=210.0), pd_ilc.SwitchedPDLaw(kp0=210, kd0=210)):
        history = pd_ilc.run_ilc(paper_robot, traj, law, **kw)
        out[law.name] = certify(paper_robot, traj, law, history=history, iterations=8, **kw)
    return out


def test_plot_certificate_draws_on_given_axes_and_returns_its_lines(certificates):
    _, axes = plt.subplots(1, 2)
    lines = plot_certificate(certificates, axes=axes)
    # per case: radius and norm on the first axes, observed and predicted on the second
    assert len(lines) == 4 * len(certificates)
    assert {line.axes for line in lines} == set(axes)
    radius = next(line for line in lines if line.get_label() == "fixed")
    expected = [p.spectral_radius for p in certificates["fixed"].pairs]
    np.testing.assert_allclose(radius.get_ydata(), expected)
    assert axes[1].get_yscale() == "log"


def test_save_certificate_figure_writes_a_png(certificates, tmp_path):
    path = save_certificate_figure(certificates, tmp_path / "cert.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
