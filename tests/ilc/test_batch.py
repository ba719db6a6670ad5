"""Batched experiments: a batch reproduces the same experiments run one by one."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc.errors import ConfigError, DivergenceError
from pd_ilc.ilc import LearningRun, run_ilc_batch
from pd_ilc.ilc.laws import PTypeILCLaw
from pd_ilc.model.disturbance import RandomDisturbance, SumDisturbance
from pd_ilc.model.noise import GaussianNoise
from pd_ilc.sim import TrialSpec, simulate_batch, stack_results

TRAJ = pd_ilc.paper_trajectory()
DIST = pd_ilc.PaperDisturbance()
GRID = pd_ilc.time_grid(0.3, 1e-3)
SERIES = ("q", "dq", "e", "de", "torque")


def _specs():
    """Members that differ in gains, disturbance, seed, initial error, feedforward,
    saturation and noise; the 6720 gain with an initial error forces halved intervals."""
    rng = np.random.default_rng(3)
    n = GRID.size
    ff = 20.0 * np.sin(3 * GRID)[:, None] * np.array([1.0, 0.5])
    noise = (1e-4 * rng.standard_normal((n, 2)), 1e-3 * rng.standard_normal((n, 2)))
    x0 = (np.array([0.05, 0.95]), np.array([3.0, 0.0]))
    return [
        TrialSpec(kp=210.0, kd=210.0, disturbance=DIST),
        TrialSpec(kp=[400.0, 300.0], kd=[250.0, 200.0], feedforward=ff),
        TrialSpec(kp=6720.0, kd=6720.0, disturbance=DIST, initial_state=x0),
        TrialSpec(
            kp=840.0,
            kd=840.0,
            disturbance=SumDisturbance(
                (DIST, RandomDisturbance(std=2.0, bandwidth=5.0, seed=1, nv=2))
            ),
        ),
        TrialSpec(kp=210.0, kd=210.0, torque_limit=[40.0, 15.0], initial_state=x0),
        TrialSpec(kp=420.0, kd=420.0, measurement_noise=noise, feedforward=ff),
    ]


# The NumPy batch stepper (backend="python") is compared with the same integrator run alone,
# to 1e-12; a native batch runs each member alone through the C++ kernel and is compared
# with the kernel's single runs. The two backends agree to rounding (tests/test_native.py).
PYTHON = pd_ilc.Rodas3(backend="python")
NATIVE = pd_ilc.Rodas3(backend="auto")


def _single(robot, spec, grid=GRID, integrator=PYTHON):
    return pd_ilc.simulate_trial(
        robot,
        TRAJ,
        t=grid,
        kp=spec.kp,
        kd=spec.kd,
        feedforward=spec.feedforward,
        disturbance=spec.disturbance,
        initial_state=spec.initial_state,
        torque_limit=spec.torque_limit,
        measurement_noise=spec.measurement_noise,
        integrator=integrator,
    )


def _assert_same(a, b, tol=1e-12):
    for s in SERIES:
        np.testing.assert_allclose(getattr(a, s), getattr(b, s), rtol=0, atol=tol, err_msg=s)
    assert a.n_steps_taken == b.n_steps_taken
    assert a.max_error_ratio == pytest.approx(b.max_error_ratio, rel=1e-9, abs=1e-12)


@pytest.fixture(scope="module")
def one_by_one(paper_robot):
    return [_single(paper_robot, s) for s in _specs()]


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("integrator", [PYTHON, NATIVE], ids=["python", "auto"])
def test_batch_equals_one_by_one(paper_robot, one_by_one, threads, integrator):
    batch = simulate_batch(
        paper_robot, TRAJ, _specs(), t=GRID, num_threads=threads, integrator=integrator
    )
    assert len(batch) == len(one_by_one)
    alone = (
        one_by_one
        if integrator is PYTHON
        else [_single(paper_robot, s, integrator=integrator) for s in _specs()]
    )
    for a, b in zip(batch, alone, strict=True):
        _assert_same(a, b)
    # The members halved different intervals (each on its own schedule).
    steps = [r.n_steps_taken for r in batch]
    assert len(set(steps)) == len(steps)
    assert min(steps) > GRID.size - 1
    # Saturation acted on the limited member.
    assert np.abs(batch[4].torque).max(axis=0) == pytest.approx([40.0, 15.0])


def test_batch_order_does_not_matter(paper_robot, one_by_one):
    specs = _specs()[::-1]
    batch = simulate_batch(paper_robot, TRAJ, specs, t=GRID, integrator=PYTHON)
    for a, b in zip(batch, one_by_one[::-1], strict=True):
        _assert_same(a, b)


def test_tight_tolerance_halving_in_batch(paper_robot):
    """At rtol = 1e-9 every member halves intervals, each on its own schedule."""
    tight = pd_ilc.Rodas3(rtol=1e-9, atol=1e-11, backend="python")
    grid = pd_ilc.time_grid(0.1, 1e-3)
    specs = [
        _specs()[0],
        _specs()[3],
        TrialSpec(kp=[400.0, 300.0], kd=[250.0, 200.0], disturbance=DIST),
    ]
    batch = simulate_batch(paper_robot, TRAJ, specs, t=grid, integrator=tight)
    singles = [_single(paper_robot, s, grid, tight) for s in specs]
    for a, b in zip(batch, singles, strict=True):
        _assert_same(a, b)
    assert len({r.n_steps_taken for r in batch}) == 3


def test_stack_results(paper_robot, one_by_one):
    stacked = stack_results(one_by_one)
    assert stacked["q"].shape == (len(one_by_one), GRID.size, 2)
    np.testing.assert_array_equal(stacked["torque"][2], one_by_one[2].torque)


def _assert_same_history(a, b):
    assert a.name == b.name
    assert a.metadata == b.metadata
    assert a.n_trials == b.n_trials
    np.testing.assert_array_equal(a.qd, b.qd)
    for ra, rb in zip(a.trials, b.trials, strict=True):
        assert ra.index == rb.index and ra.beta == rb.beta
        np.testing.assert_array_equal(ra.kp, rb.kp)
        np.testing.assert_allclose(ra.feedforward, rb.feedforward, rtol=0, atol=1e-10)
        _assert_same(ra.result, rb.result, tol=1e-12)


def test_run_ilc_batch_equals_run_ilc(paper_robot):
    """Laws, schedules, non-repeatable disturbances, noise seeds and initial errors differ."""
    x0 = (np.array([0.02, 1.01]), np.array([3.0, 0.1]))
    rand = SumDisturbance((DIST, RandomDisturbance(std=1.0, bandwidth=4.0, seed=7, nv=2)))
    experiments = [
        LearningRun(law=pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0)),
        LearningRun(law=pd_ilc.FixedPDLaw(kp=210.0, kd=210.0), initial_state=x0),
        LearningRun(
            law=PTypeILCLaw(learning_gain=300.0, kp=300.0, kd=300.0),
            disturbance=rand,
            measurement_noise=GaussianNoise(q_std=1e-4, dq_std=1e-3, seed=5),
            name="p-noisy",
        ),
        pd_ilc.SwitchedPDLaw(kp0=100.0, kd0=150.0, schedule=[1.0, 3.0, 9.0], name="fast"),
    ]
    kw = {"n_trials": 3, "duration": 0.3, "disturbance": DIST}
    batch = run_ilc_batch(paper_robot, TRAJ, experiments, num_threads=2, integrator=PYTHON, **kw)
    singles = []
    for ex in experiments:
        if isinstance(ex, LearningRun):
            singles.append(
                pd_ilc.run_ilc(
                    paper_robot,
                    TRAJ,
                    ex.law,
                    name=ex.name,
                    initial_state=ex.initial_state,
                    measurement_noise=ex.measurement_noise,
                    integrator=PYTHON,
                    **{**kw, "disturbance": ex.disturbance or DIST},
                )
            )
        else:
            singles.append(pd_ilc.run_ilc(paper_robot, TRAJ, ex, integrator=PYTHON, **kw))
    for a, b in zip(batch, singles, strict=True):
        _assert_same_history(a, b)


def test_progress_callbacks_per_experiment(paper_robot):
    seen: list[tuple[str, int]] = []
    laws = [
        LearningRun(
            law=pd_ilc.FixedPDLaw(kp=210.0, kd=210.0),
            progress=lambda j, n, r: seen.append(("a", j)),
        ),
        LearningRun(
            law=pd_ilc.FixedPDLaw(kp=300.0, kd=300.0),
            progress=lambda j, n, r: seen.append(("b", j)),
        ),
    ]
    run_ilc_batch(paper_robot, TRAJ, laws, n_trials=2, duration=0.1)
    assert sorted(seen) == [("a", 0), ("a", 1), ("b", 0), ("b", 1)]


def test_divergent_member_is_named_and_timed_like_alone(paper_robot):
    """A runaway member (a huge destabilising feedforward) fails with the same cause and
    time as alone; the message names the member."""
    grid = pd_ilc.time_grid(0.5, 1e-3)
    bad_ff = np.zeros((grid.size, 2))
    bad_ff[:, 1] = 1e7
    specs = [TrialSpec(kp=210.0, kd=210.0), TrialSpec(kp=210.0, kd=210.0, feedforward=bad_ff)]
    with pytest.raises(DivergenceError) as alone:
        _single(paper_robot, specs[1], grid)
    with pytest.raises(DivergenceError, match="batch member 1") as batched:
        simulate_batch(paper_robot, TRAJ, specs, t=grid)
    assert batched.value.cause == alone.value.cause
    assert batched.value.time == alone.value.time
    assert batched.value.trial == 1


def test_bad_batch_inputs_name_the_value(paper_robot):
    with pytest.raises(ConfigError, match="specs is empty"):
        simulate_batch(paper_robot, TRAJ, [], t=GRID)
    with pytest.raises(ConfigError, match=r"specs\[0\] must be a TrialSpec"):
        simulate_batch(paper_robot, TRAJ, [{"kp": 1.0}], t=GRID)  # type: ignore[list-item]
    with pytest.raises(ConfigError, match="num_threads must be a positive integer"):
        simulate_batch(paper_robot, TRAJ, [TrialSpec(kp=1.0, kd=1.0)], t=GRID, num_threads=0)
    with pytest.raises(ConfigError, match="laws is empty"):
        run_ilc_batch(paper_robot, TRAJ, [])
    with pytest.raises(ConfigError, match="kp must be symmetric"):
        simulate_batch(paper_robot, TRAJ, [TrialSpec(kp=[[1.0, 2.0], [0.0, 1.0]], kd=1.0)], t=GRID)
