"""Bdf (variable-order BDF in the C++ kernel) against the closed form of a linear loop and
against Rodas4P2 on a long chain, where the multistep method keeps its step count.

The closed form is the linear slider of ``test_rodas4p2``: one prismatic joint under
gravity with PD feedback on a sine, exact by one matrix exponential.
"""

from __future__ import annotations

import numpy as np
import pytest
from _arms import chain_urdf
from _slider import T, _exact, _trial

import pd_ilc
from pd_ilc import sim
from pd_ilc.sim import integrators

pytestmark = pytest.mark.skipif(
    not sim.native_available(), reason="the C++ kernel pd_ilc.sim._kernel is not built"
)


@pytest.mark.parametrize(("kp", "kd"), [(400.0, 40.0), (1e5, 1e5)], ids=["soft", "stiff"])
def test_converges_to_the_closed_form_as_the_tolerance_shrinks(kp, kd):
    """The global error follows the tolerance less closely than Rodas4P2's (a multistep
    method's error accumulates over its steps; here error / rtol grows from 1.4 at 1e-5 to
    10.5 at 1e-9 in the soft case), so the bound is 20 rtol."""
    exact = _exact(kp, kd)
    errors = []
    for rtol in (1e-5, 1e-7, 1e-9):
        res = _trial(pd_ilc.Bdf(rtol=rtol, atol=rtol * 1e-2), kp, kd)
        error = float(np.abs(np.hstack([res.q, res.dq]) - exact).max())
        assert error < 20 * rtol, (rtol, error)
        errors.append(error)
    # 100 times the tolerance, at least 10 times the accuracy
    assert errors[0] > 10 * errors[1] > 100 * errors[2]


def test_a_stiff_loop_costs_bdf_fewer_steps_than_the_grid():
    """Eigenvalues -1 and -1e5 [1/s]: BDF is stable on the fast mode (A(alpha)-stable at
    every order it uses here) and steps over it."""
    res = _trial(pd_ilc.Bdf(rtol=1e-6, atol=1e-8), 1e5, 1e5)
    assert np.abs(np.hstack([res.q, res.dq]) - _exact(1e5, 1e5)).max() < 1e-5
    assert res.n_steps_taken < (T.size - 1) / 2


@pytest.mark.slow
def test_on_a_long_chain_bdf_matches_the_reference_in_fewer_steps_than_rodas4p2(tmp_path):
    """A 12-joint chain under pd-ilc's default gains: BDF at rtol 1e-8 is within 2e-8 rad
    of a tight RODAS3 reference, in fewer steps than Rodas4P2 at the same tolerance (a
    multistep method has no internal stages whose order a stiff, turning Jacobian
    reduces)."""
    robot = pd_ilc.load_robot(chain_urdf(tmp_path / "chain12.urdf", 12))
    n = robot.nv
    traj = pd_ilc.SumOfSines(
        amplitudes=np.full((n, 1), 0.3),
        frequencies=np.linspace(1.0, 2.0, n)[:, None],
        phases=np.linspace(0.0, np.pi, n)[:, None],
    )
    t = pd_ilc.time_grid(1.0, 1e-3)
    gains = pd_ilc.ilc.default_gains(robot, traj, 1.0)
    kp, kd = np.diag(gains.kp0), np.diag(gains.kd0)

    def trial(settings):
        return pd_ilc.simulate_trial(robot, traj, t=t, kp=kp, kd=kd, integrator=settings)

    ref = trial(pd_ilc.Rodas3(rtol=1e-10, atol=1e-12, max_halvings=22))
    bdf = trial(pd_ilc.Bdf(rtol=1e-8, atol=1e-10))
    rodas = trial(pd_ilc.Rodas4P2(rtol=1e-8, atol=1e-10, max_halvings=20))
    assert np.abs(bdf.q - ref.q).max() < 2e-8
    assert np.abs(rodas.q - ref.q).max() < 2e-8
    assert bdf.n_steps_taken < rodas.n_steps_taken  # 407 against 1204 when written


def test_bdf_is_named_and_native_only():
    assert integrators.as_integrator("bdf") == pd_ilc.Bdf()
    assert pd_ilc.Bdf().max_halvings == 30 and pd_ilc.Bdf().describe()["method"] == "bdf"
    with pytest.raises(pd_ilc.errors.ConfigError, match="runs in the C\\+\\+ kernel only"):
        pd_ilc.Bdf(backend="python")


def test_a_feedforward_spike_between_steps_is_not_skipped():
    """A one-sample torque spike inside what would be one long BDF step: the bound on the
    replayed feedforward a step does not see shrinks the steps around it (without it the
    error was 1.5e-2 rad)."""
    robot = pd_ilc.load_robot("paper")
    traj, t = pd_ilc.paper_trajectory(), pd_ilc.time_grid(2.0, 1e-3)
    ff = np.zeros((t.size, 2))
    ff[1234] = [20.0, -10.0]

    def state(settings, feedforward):
        res = pd_ilc.simulate_trial(
            robot, traj, t=t, kp=210.0, kd=210.0, feedforward=feedforward, integrator=settings
        )
        return np.hstack([res.q, res.dq]), res.n_steps_taken

    reference, _ = state(pd_ilc.Rodas3(rtol=1e-9, atol=1e-11), ff)
    without, _ = state(pd_ilc.Rodas3(rtol=1e-9, atol=1e-11), None)
    assert np.abs(reference - without).max() > 1e-3  # the spike matters
    result, steps = state(pd_ilc.Bdf(rtol=1e-5, atol=1e-7), ff)
    assert steps < (t.size - 1) / 2  # long steps elsewhere
    error = np.abs(result - reference).max()
    assert error < 1e-4 and error < 1e-2 * np.abs(reference - without).max()
