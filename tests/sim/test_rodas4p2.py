"""Rodas4P2, the default integrator, against the closed form of a linear closed loop.

A single prismatic joint under gravity with PD feedback on a sine is a linear ODE with
sinusoidal forcing: its exact solution is one matrix exponential of the loop augmented with
the sine's oscillator. Rodas4P2 must converge to it as the tolerance shrinks (its global error
proportional to the tolerance), in the soft case and in a stiff one (eigenvalues -1 and
-1e5 [1/s]) where an explicit method needs a thousand times more steps. Also: what the
default is, with and without the C++ kernel.
"""

from __future__ import annotations

import numpy as np
import pytest
from _slider import T, _exact, _trial

import pd_ilc
from pd_ilc import sim
from pd_ilc.sim import integrators

pytestmark = pytest.mark.skipif(
    not sim.native_available(), reason="the C++ kernel pd_ilc.sim._kernel is not built"
)


@pytest.mark.parametrize(("kp", "kd"), [(400.0, 40.0), (1e5, 1e5)], ids=["soft", "stiff"])
def test_converges_to_the_closed_form_in_proportion_to_the_tolerance(kp, kd):
    exact = _exact(kp, kd)
    errors = []
    for rtol in (1e-5, 1e-7, 1e-9):
        res = _trial(pd_ilc.Rodas4P2(rtol=rtol, atol=rtol * 1e-2), kp, kd)
        error = float(np.abs(np.hstack([res.q, res.dq]) - exact).max())
        assert error < 10 * rtol, (rtol, error)
        errors.append(error)
    # 100 times the tolerance, at least 20 times the accuracy (not a fixed floor)
    assert errors[0] > 20 * errors[1] > 400 * errors[2]


def test_order_four_in_fixed_steps():
    """Steps of the grid's size (a tolerance no step fails, max_stride 1): halving the step
    divides the error by 2^4."""
    errors = []
    for dt in (2e-2, 1e-2, 5e-3, 2.5e-3):
        t = pd_ilc.time_grid(1.0, dt)
        fixed = pd_ilc.Rodas4P2(rtol=1e3, atol=1e3, max_stride=1)
        res = _trial(fixed, 400.0, 40.0, t)
        # free steps of the grid's mean size, so the last may fall a rounding error short
        assert t.size - 1 <= res.n_steps_taken <= t.size
        errors.append(float(np.abs(np.hstack([res.q, res.dq]) - _exact(400.0, 40.0, t)).max()))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(orders, 4.0, atol=0.1)


def test_a_stiff_loop_costs_rodas4p2_no_more_steps_than_the_grid():
    """Eigenvalues -1 and -1e5 [1/s]: Dopri5 must keep h |lambda| inside its stability
    region (h < 3.3e-5 s), Rodas4P2 (L-stable) steps over the fast mode."""
    implicit = _trial(pd_ilc.Rodas4P2(rtol=1e-6, atol=1e-8), 1e5, 1e5)
    explicit = _trial(pd_ilc.Dopri5(rtol=1e-6, atol=1e-8, max_halvings=20), 1e5, 1e5)
    exact = _exact(1e5, 1e5)
    for res in (implicit, explicit):
        assert np.abs(np.hstack([res.q, res.dq]) - exact).max() < 1e-5
    assert implicit.n_steps_taken < T.size - 1
    assert explicit.n_steps_taken > 10 * (T.size - 1)


def test_the_default_is_rodas4p2_and_rodas3_without_the_kernel(monkeypatch):
    assert integrators.default_integrator() == pd_ilc.Rodas4P2()
    assert integrators.as_integrator(None) == pd_ilc.Rodas4P2()
    assert integrators.as_integrator("rodas4p2") == pd_ilc.Rodas4P2()
    assert integrators.default_integrator(rtol=1e-8, atol=1e-10) == pd_ilc.Rodas4P2(1e-8, 1e-10)
    monkeypatch.setattr(integrators, "native_available", lambda: False)
    integrators._warn_fallback.cache_clear()
    with pytest.warns(integrators.NativeFallbackWarning, match="NumPy integrator"):
        fallback = integrators.default_integrator()
    assert fallback == pd_ilc.Rodas3()
    assert fallback.resolved_backend() == "python"
