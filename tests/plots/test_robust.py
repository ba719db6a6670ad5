"""The robust certificate's figure: 1-D lines, 2-D points coloured by the norm, handles."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest

import pd_ilc
from pd_ilc.errors import ConfigError
from pd_ilc.model.parameter_set import MassScaleRange, ParameterSet, PayloadRange
from pd_ilc.plots import plot_axis_search, plot_robust_certificate, save_robust_figure

KW = {"n_trials": 2, "duration": 0.05, "dt": 1e-3, "iterations": 8}
PAYLOAD = PayloadRange(frame="tool", low=0.0, high=2.0)
SCALE = MassScaleRange(link="link2", low=0.5, high=1.0)


def _cert(paper_robot, *ranges, grid=3, refine=1):
    law = pd_ilc.FixedPDLaw(kp=210.0, kd=210.0)
    box = ParameterSet(ranges)
    traj = pd_ilc.paper_trajectory()
    return pd_ilc.certify_robust(paper_robot, traj, law, box, grid=grid, refine=refine, **KW)


def test_one_parameter_draws_norm_and_radius_against_it(paper_robot):
    cert = _cert(paper_robot, PAYLOAD)
    _, ax = plt.subplots()
    handles = plot_robust_certificate(cert, ax=ax)
    norm = next(h for h in handles if h.get_label() == "induced 2-norm")
    order = sorted(cert.points, key=lambda p: p.values)
    np.testing.assert_allclose(norm.get_xdata(), [p.values[0] for p in order])
    np.testing.assert_allclose(norm.get_ydata(), [p.norm for p in order])
    worst = next(h for h in handles if h.get_label() == "worst")
    assert worst.get_ydata()[0] == cert.norm
    assert all(getattr(h, "axes", ax) is ax for h in handles)
    assert ax.get_xlabel() == "payload:tool [kg]"


def test_two_parameters_colour_each_point_by_its_norm(paper_robot, tmp_path):
    cert = _cert(paper_robot, PAYLOAD, SCALE, grid=2, refine=0)
    handles = plot_robust_certificate(cert)
    scatter = handles[0]
    np.testing.assert_allclose(
        scatter.get_array(), [p.norm for p in sorted(cert.points, key=lambda p: p.values)]
    )
    path = save_robust_figure({"fixed": cert}, tmp_path / "robust.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_three_parameters_are_refused_by_name(paper_robot):
    third = MassScaleRange(link="link1", low=0.5, high=1.0)
    cert = _cert(paper_robot, PAYLOAD, SCALE, third, grid=2, refine=0)
    with pytest.raises(ConfigError, match=r"1 or 2 parameters, the box has 3"):
        plot_robust_certificate(cert)


def test_the_axis_search_draws_each_parameters_ends_against_the_centre(paper_robot, tmp_path):
    third = MassScaleRange(link="link1", low=0.5, high=1.5)
    law = pd_ilc.FixedPDLaw(kp=210.0, kd=210.0)
    box = ParameterSet((PAYLOAD, SCALE, third))
    traj = pd_ilc.paper_trajectory()
    cert = pd_ilc.certify_robust(paper_robot, traj, law, box, refine=0, search="axes", **KW)
    _, ax = plt.subplots()
    low, high = plot_axis_search(cert, ax=ax)
    centre = cert.points[0]
    at = {p.values: p.norm for p in cert.points}
    labels = [t.get_text() for t in ax.get_yticklabels()]
    for i, item in enumerate(box.ranges):
        row = labels.index(f"{item.name} [{item.unit}]")
        for bars, end in ((low, item.low), (high, item.high)):
            point = (*centre.values[:i], end, *centre.values[i + 1 :])
            expected = at.get(point, centre.norm) - centre.norm
            assert bars[row].get_width() == pytest.approx(expected, abs=1e-15)
    # the largest effect is on top
    effects = [max(abs(a.get_width()), abs(b.get_width())) for a, b in zip(low, high, strict=True)]
    assert effects == sorted(effects)
    assert plot_robust_certificate(cert, ax=ax)[0].__class__ is low.__class__
    path = save_robust_figure({"fixed": cert}, tmp_path / "axes.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ConfigError, match=r"this certificate's search is 'grid'"):
        plot_axis_search(_cert(paper_robot, PAYLOAD, grid=2, refine=0))
