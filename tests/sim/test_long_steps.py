"""Steps longer than the grid in the C++ kernel, against converged references.

Three methods: RODAS3 with ``max_stride > 1`` (steps over several grid intervals), the
explicit :class:`~pd_ilc.sim.integrators.Dopri5` and the default
:class:`~pd_ilc.sim.integrators.Rodas4P2` (steps anywhere). The inner grid points are
interpolated and the feedforward a step cannot see is bounded and charged to its error
estimate. Checked here: convergence to the reference as the tolerance shrinks, at every grid
point (so the interpolation too), on smooth and rough feedforward, at stiff gains; batches;
bad settings.
"""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
import pytest
from _arms import chain_urdf

import pd_ilc
from pd_ilc import sim
from pd_ilc.errors import ConfigError, DivergenceError
from pd_ilc.sim import TrialSettings

pytestmark = pytest.mark.skipif(
    not sim.native_available(), reason="the C++ kernel pd_ilc.sim._kernel is not built"
)

TRAJ = pd_ilc.paper_trajectory()
DIST = pd_ilc.PaperDisturbance()
T = pd_ilc.time_grid(2.0, 1e-3)
# Converged far below every tolerance checked here (those are >= 1e-6).
REFERENCE = pd_ilc.Rodas3(rtol=1e-9, atol=1e-11)


def long_rodas3(rtol: float) -> pd_ilc.Rodas3:
    return pd_ilc.Rodas3(rtol=rtol, atol=rtol * 1e-2, max_stride=32)


def dopri5(rtol: float) -> pd_ilc.Dopri5:
    return sim.Dopri5(rtol=rtol, atol=rtol * 1e-2)


def rodas4p2(rtol: float) -> pd_ilc.Rodas4P2:
    return pd_ilc.Rodas4P2(rtol=rtol, atol=rtol * 1e-2)


METHODS = pytest.mark.parametrize(
    "method", [long_rodas3, dopri5, rodas4p2], ids=["rodas3", "dopri5", "rodas4p2"]
)


def _state(result):
    return np.hstack([result.q, result.dq])


def _paper(integrator, t=T, **kw):
    robot = pd_ilc.load_robot("paper")
    kw.setdefault("kp", 210.0)
    kw.setdefault("kd", 210.0)
    return pd_ilc.simulate_trial(robot, TRAJ, t=t, disturbance=DIST, integrator=integrator, **kw)


def _six_joint():
    model = pin.buildSampleModelManipulator()
    return pd_ilc.RobotModel(model=model, name="sample6", source="pin sample manipulator")


def _six_joint_trial(integrator, feedforward=None):
    robot = _six_joint()
    traj = pd_ilc.SumOfSines(
        amplitudes=np.full((6, 1), 0.3),
        frequencies=np.linspace(1.0, 2.0, 6)[:, None],
        phases=np.linspace(0.0, np.pi, 6)[:, None],
    )
    gain = 100.0 * np.maximum(np.diag(robot.mass_matrix(np.zeros(6))), 0.05)
    return pd_ilc.simulate_trial(
        robot, traj, t=T, kp=gain, kd=gain, feedforward=feedforward, integrator=integrator
    )


@METHODS
@pytest.mark.parametrize("case", ["paper", "six-joint"])
def test_long_steps_converge_to_the_reference_as_the_tolerance_shrinks(case, method):
    """Error at every grid point (inner ones interpolated) falls with rtol and stays of the
    order of the tolerance; at loose tolerances the steps really span several intervals."""
    run = _paper if case == "paper" else _six_joint_trial
    ref = _state(run(REFERENCE))
    errors, steps = [], []
    for rtol in (1e-3, 1e-4, 1e-5, 1e-6):
        res = run(method(rtol))
        errors.append(float(np.abs(_state(res) - ref).max()))
        steps.append(res.n_steps_taken)
        assert res.max_error_ratio <= 1.0
        assert errors[-1] < 10 * rtol, (rtol, errors[-1])
    assert all(a > b for a, b in itertools.pairwise(errors)), errors
    if method is dopri5 and case == "six-joint":
        # Stiff (gain 5 on light links): the explicit steps are bounded by stability, not
        # accuracy, so their number hardly depends on rtol (still below the grid's).
        assert max(steps) < min(1.5 * min(steps), T.size - 1), steps
    else:
        assert steps[0] < (T.size - 1) / 3, steps  # long steps were taken
        assert steps == sorted(steps), steps


@METHODS
def test_a_learned_feedforward_is_followed_with_long_steps(method):
    """Trial 1 of the paper's law replays trial 0's torque (smooth): long steps still
    converge to the grid-aligned reference of the same trial."""
    first = _paper(REFERENCE)
    ff = np.asarray(first.torque)
    ref = _state(_paper(REFERENCE, feedforward=ff))
    for rtol in (1e-4, 1e-6):
        res = _paper(method(rtol), feedforward=ff)
        assert np.abs(_state(res) - ref).max() < 10 * rtol
    assert _paper(method(1e-4), feedforward=ff).n_steps_taken < (T.size - 1) / 2


@METHODS
def test_a_feedforward_spike_between_step_ends_is_not_skipped(method):
    """A one-sample torque spike changes the motion by far more than the tolerance; a long
    step over it would miss it entirely, but the unseen-forcing bound makes the steps
    shrink around it, so the result matches the grid-aligned reference."""
    ff = np.zeros((T.size, 2))
    spike = 1234  # t = 1.234 s, inside what would otherwise be one long step
    ff[spike] = [20.0, -10.0]
    ref = _state(_paper(REFERENCE, feedforward=ff))
    without = _state(_paper(REFERENCE))
    assert np.abs(ref - without).max() > 1e-3  # the spike matters
    res = _paper(method(1e-5), feedforward=ff)
    assert res.n_steps_taken < (T.size - 1) / 2  # long steps elsewhere
    error = np.abs(_state(res) - ref).max()
    assert error < 1e-4 and error < 1e-2 * np.abs(ref - without).max()


@METHODS
def test_measurement_noise_keeps_the_steps_on_the_grid(method):
    """Noise enters the forcing sample by sample: no step may span it."""
    rng = np.random.default_rng(0)
    noise = (1e-4 * rng.standard_normal((T.size, 2)), 1e-3 * rng.standard_normal((T.size, 2)))
    res = _paper(method(1e-4), measurement_noise=noise)
    assert res.n_steps_taken >= T.size - 1
    ref = _paper(REFERENCE, measurement_noise=noise)
    assert np.abs(_state(res) - _state(ref)).max() < 1e-3


def test_the_default_steps_to_the_kinks_of_noise_and_stays_accurate():
    """Noise puts a kink in the replayed forcing at every grid point: the default ends its
    short steps on the grid points where a kink matters, so it neither crosses them (a
    step with a kink inside fails its error estimate again and again) nor loses accuracy,
    and takes fewer steps than RODAS3's halved grid intervals."""
    rng = np.random.default_rng(0)
    noise = (1e-4 * rng.standard_normal((T.size, 2)), 1e-3 * rng.standard_normal((T.size, 2)))
    ref = _state(_paper(REFERENCE, measurement_noise=noise))
    default = _paper(pd_ilc.Rodas4P2(), measurement_noise=noise)
    grid = _paper(pd_ilc.Rodas3(), measurement_noise=noise)
    assert np.abs(_state(default) - ref).max() < 1e-6  # rtol
    assert default.n_steps_taken < min(2 * (T.size - 1), grid.n_steps_taken)


LIGHT_T = pd_ilc.time_grid(1.0, 1e-3)
LIGHT_REFERENCE = pd_ilc.Rodas3(rtol=1e-10, atol=1e-12, max_halvings=22)


def _light_chain(tmp_path):
    """An 8-joint chain of light links under pd-ilc's default gains (a stiff loop: Kd from
    290 on the first joint to 0.17 on the last): ``trial(integrator, feedforward=None)``."""
    robot = pd_ilc.load_robot(chain_urdf(tmp_path / "chain8.urdf", 8))
    traj = pd_ilc.SumOfSines(
        amplitudes=np.full((8, 1), 0.3),
        frequencies=np.linspace(1.0, 2.0, 8)[:, None],
        phases=np.linspace(0.0, np.pi, 8)[:, None],
    )
    gains = pd_ilc.ilc.default_gains(robot, traj, 1.0)
    kp, kd = np.diag(gains.kp0), np.diag(gains.kd0)

    def trial(settings, feedforward=None):
        return pd_ilc.simulate_trial(
            robot, traj, t=LIGHT_T, kp=kp, kd=kd, feedforward=feedforward, integrator=settings
        )

    return trial


@pytest.mark.slow
def test_a_light_chains_learned_feedforward_is_crossed_in_long_steps(tmp_path):
    """The light chain replays trial 0's torque. What a step does not see of it (its kinks,
    and what lies between the stages) moves a stiff joint only as far as its loop lets it
    within the step: the default bounds it by the closed loop's response, not by the
    open-loop M^-1. It converges to the reference as rtol shrinks, and its steps grow as
    rtol loosens: at rtol 1e-5 fewer than half the grid's intervals (416 when written; 1001
    with the open-loop bound, whose step counts did not even fall with the tolerance)."""
    trial = _light_chain(tmp_path)
    ff = np.asarray(trial(LIGHT_REFERENCE).torque)
    ref = _state(trial(LIGHT_REFERENCE, ff))
    errors, steps = [], []
    for rtol in (1e-5, 1e-6, 1e-7):
        res = trial(rodas4p2(rtol), ff)
        errors.append(float(np.abs(_state(res) - ref).max()))
        steps.append(res.n_steps_taken)
        assert errors[-1] < rtol, (rtol, errors[-1])
    assert all(a > b for a, b in itertools.pairwise(errors)), errors
    assert steps == sorted(steps), steps
    assert steps[0] < (LIGHT_T.size - 1) / 2, steps


@pytest.mark.slow
@pytest.mark.parametrize("joint", [0, 7], ids=["heavy", "light"])
def test_a_spike_on_a_light_chain_is_not_skipped(tmp_path, joint):
    """The closed-loop bound is smaller than the open-loop one, so check that it still sees
    a one-sample torque spike of 1 N m on the chain's first joint and on its lightest, most
    damped one (which it moves by 2e-3 and by 1.0 in the state): the default and Bdf end
    within their tolerance of the reference."""
    trial = _light_chain(tmp_path)
    ff = np.zeros((LIGHT_T.size, 8))
    ff[567, joint] = 1.0
    ref = _state(trial(LIGHT_REFERENCE, ff))
    assert np.abs(ref - _state(trial(LIGHT_REFERENCE))).max() > 1e-3  # the spike matters
    for settings, rtol in ((pd_ilc.Rodas4P2(), 1e-6), (pd_ilc.Bdf(rtol=1e-8, atol=1e-10), 1e-8)):
        error = np.abs(_state(trial(settings, ff)) - ref).max()
        assert error < rtol, (settings.name, error)  # 1.3e-7 and 5.1e-9 when written


@pytest.mark.parametrize("gain", [2100.0, 6720.0])
def test_long_steps_are_stable_at_the_papers_high_gains(gain):
    """Where RK4 at 1 ms blows up (from 1260 on), long RODAS3 steps stay accurate (and
    Dopri5 too, with steps short enough for stability: more of them)."""
    # (rtol 1e-11 is out of reach in double precision at gain 6720; 1e-9 is converged here)
    ref = _state(_paper(pd_ilc.Rodas3(rtol=1e-9, atol=1e-11), kp=gain, kd=gain))
    res = _paper(long_rodas3(1e-5), kp=gain, kd=gain)
    assert np.all(np.isfinite(_state(res)))
    assert np.abs(_state(res) - ref).max() < 1e-4
    explicit = _paper(dopri5(1e-5), kp=gain, kd=gain)
    assert np.abs(_state(explicit) - ref).max() < 1e-4
    assert explicit.n_steps_taken > res.n_steps_taken
    # Rodas4P2 is L-stable: the stiffness costs it no steps, unlike Dopri5.
    default = _paper(rodas4p2(1e-5), kp=gain, kd=gain)
    assert np.abs(_state(default) - ref).max() < 1e-4
    assert 2 * default.n_steps_taken < explicit.n_steps_taken


def test_max_stride_one_is_the_grid_aligned_kernel():
    """max_stride = 1 is the default stepping, bit for bit."""
    a = _paper(pd_ilc.Rodas3())
    b = _paper(pd_ilc.Rodas3(max_stride=1, backend="native"))
    np.testing.assert_array_equal(_state(a), _state(b))
    assert a.n_steps_taken == b.n_steps_taken


@METHODS
def test_a_batch_with_long_steps_equals_its_members_alone(method):
    """Batches on the native backend run each member alone: the same bits, on 1 or 2
    threads."""
    robot = pd_ilc.load_robot("paper")
    settings = method(1e-5)
    specs = [
        pd_ilc.TrialSpec(
            kp=210.0 * (1 + 0.5 * i), kd=210.0, settings=TrialSettings(disturbance=DIST)
        )
        for i in range(4)
    ]
    alone = [
        pd_ilc.simulate_trial(
            robot, TRAJ, t=T, kp=s.kp, kd=s.kd, disturbance=DIST, integrator=settings
        )
        for s in specs
    ]
    for threads in (1, 2):
        batch = pd_ilc.simulate_batch(
            robot, TRAJ, specs, t=T, integrator=settings, num_threads=threads
        )
        for a, b in zip(alone, batch, strict=True):
            np.testing.assert_array_equal(_state(a), _state(b))
            np.testing.assert_array_equal(a.torque, b.torque)


def test_a_runaway_loop_is_reported_at_its_grid_time():
    """Divergence inside a long step is named at the first grid time out of range, as the
    grid-aligned kernel names it (to within a few grid steps)."""
    ff = np.zeros((T.size, 2))
    ff[500:] = [1e7, 0.0]
    times = []
    methods = (
        pd_ilc.Rodas3(rtol=1e-4, atol=1e-6),
        long_rodas3(1e-4),
        dopri5(1e-4),
        rodas4p2(1e-4),
    )
    for settings in methods:
        with pytest.raises(DivergenceError) as info:
            _paper(settings, feedforward=ff)
        assert info.value.cause == "control"
        times.append(info.value.time)
    assert times[0] > 0.5
    assert all(abs(times[0] - other) < 5e-3 for other in times[1:])


@pytest.mark.parametrize("bad", [0, -3, 1.5, True, "4", 10**6])
def test_bad_max_stride_is_refused(bad):
    with pytest.raises(ConfigError, match="max_stride"):
        pd_ilc.Rodas3(max_stride=bad)


def test_long_steps_need_the_native_backend():
    with pytest.raises(ConfigError, match="needs the C\\+\\+ kernel"):
        pd_ilc.Rodas3(max_stride=8, backend="python")
    settings = pd_ilc.Rodas3(max_stride=8)
    assert settings.resolved_backend() == "native"
    assert settings.describe()["max_stride"] == 8


def test_dopri5_settings():
    with pytest.raises(ConfigError, match="C\\+\\+ kernel only"):
        sim.Dopri5(backend="python")
    with pytest.raises(ConfigError, match="max_stride"):
        sim.Dopri5(max_stride=0)
    settings = sim.Dopri5(rtol=1e-7)
    assert settings.describe() == {
        "method": "dopri5",
        "rtol": 1e-7,
        "atol": 1e-8,
        "max_halvings": 12,
        "max_stride": 32,
        "backend": "native",
    }


def test_rodas4_settings():
    with pytest.raises(ConfigError, match="Rodas4P2 runs in the C\\+\\+ kernel only"):
        pd_ilc.Rodas4P2(backend="python")
    with pytest.raises(ConfigError, match="max_stride"):
        pd_ilc.Rodas4P2(max_stride=0)
    assert pd_ilc.Rodas4P2().describe() == {
        "method": "rodas4p2",
        "rtol": 1e-6,
        "atol": 1e-8,
        "max_halvings": 12,
        "max_stride": 32,
        "backend": "native",
    }


def test_every_method_is_an_integrator_of_its_own_kind():
    """Dopri5 and Rodas4P2 are not Rodas3 (code that needs RODAS3, like the NumPy stepper,
    can tell)."""
    for cls in (sim.Dopri5, pd_ilc.Rodas3, pd_ilc.Rodas4P2):
        assert isinstance(cls(), pd_ilc.Integrator)
    assert not isinstance(sim.Dopri5(), pd_ilc.Rodas3)
    assert not isinstance(pd_ilc.Rodas4P2(), pd_ilc.Rodas3)
