"""Batches of trials (pd_ilc.sim.batch): a batch reproduces its members run one by one,
and a trial takes one keyword set alone, prepared and in a batch."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest
from _same import assert_same_result

import pd_ilc
from pd_ilc.errors import ConfigError, DivergenceError
from pd_ilc.model.disturbance import RandomDisturbance, SumDisturbance
from pd_ilc.sim import (
    TrialSettings,
    TrialSpec,
    prepare_trial,
    simulate_batch,
    simulate_trial,
    stack_results,
)

TRAJ = pd_ilc.paper_trajectory()
DIST = pd_ilc.PaperDisturbance()
GRID = pd_ilc.time_grid(0.3, 1e-3)


def _specs():
    """Members that differ in gains, disturbance, seed, initial error, feedforward,
    saturation and noise; the 6720 gain with an initial error forces halved intervals."""
    rng = np.random.default_rng(3)
    n = GRID.size
    ff = 20.0 * np.sin(3 * GRID)[:, None] * np.array([1.0, 0.5])
    noise = (1e-4 * rng.standard_normal((n, 2)), 1e-3 * rng.standard_normal((n, 2)))
    x0 = (np.array([0.05, 0.95]), np.array([3.0, 0.0]))
    return [
        TrialSpec(kp=210.0, kd=210.0, settings=TrialSettings(disturbance=DIST)),
        TrialSpec(kp=[400.0, 300.0], kd=[250.0, 200.0], feedforward=ff),
        TrialSpec(
            kp=6720.0, kd=6720.0, settings=TrialSettings(disturbance=DIST, initial_state=x0)
        ),
        TrialSpec(
            kp=840.0,
            kd=840.0,
            settings=TrialSettings(
                disturbance=SumDisturbance(
                    (DIST, RandomDisturbance(std=2.0, bandwidth=5.0, seed=1, nv=2))
                )
            ),
        ),
        TrialSpec(
            kp=210.0, kd=210.0, settings=TrialSettings(torque_limit=[40.0, 15.0], initial_state=x0)
        ),
        TrialSpec(
            kp=420.0, kd=420.0, settings=TrialSettings(measurement_noise=noise), feedforward=ff
        ),
    ]


# The NumPy batch stepper (backend="python") is compared with the same integrator run alone,
# to 1e-12; a native batch runs each member alone through the C++ kernel and is compared
# with the kernel's single runs. The two backends agree to rounding (tests/sim/test_kernel.py).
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
        disturbance=spec.settings.disturbance,
        initial_state=spec.settings.initial_state,
        torque_limit=spec.settings.torque_limit,
        measurement_noise=spec.settings.measurement_noise,
        integrator=integrator,
    )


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
        assert_same_result(a, b)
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
        assert_same_result(a, b)


def test_tight_tolerance_halving_in_batch(paper_robot):
    """At rtol = 1e-9 every member halves intervals, each on its own schedule."""
    tight = pd_ilc.Rodas3(rtol=1e-9, atol=1e-11, backend="python")
    grid = pd_ilc.time_grid(0.1, 1e-3)
    specs = [
        _specs()[0],
        _specs()[3],
        TrialSpec(kp=[400.0, 300.0], kd=[250.0, 200.0], settings=TrialSettings(disturbance=DIST)),
    ]
    batch = simulate_batch(paper_robot, TRAJ, specs, t=grid, integrator=tight)
    singles = [_single(paper_robot, s, grid, tight) for s in specs]
    for a, b in zip(batch, singles, strict=True):
        assert_same_result(a, b)
    assert len({r.n_steps_taken for r in batch}) == 3


def test_stack_results(paper_robot, one_by_one):
    stacked = stack_results(one_by_one)
    assert stacked["q"].shape == (len(one_by_one), GRID.size, 2)
    np.testing.assert_array_equal(stacked["torque"][2], one_by_one[2].torque)


def test_divergent_member_is_named_and_timed_like_alone(paper_robot):
    """A runaway member (a huge destabilising feedforward) fails with the same cause and
    time as alone; the message names the member."""
    grid = pd_ilc.time_grid(0.5, 1e-3)
    bad_ff = np.zeros((grid.size, 2))
    bad_ff[:, 1] = 1e7
    specs = [TrialSpec(kp=210.0, kd=210.0), TrialSpec(kp=210.0, kd=210.0, feedforward=bad_ff)]
    with pytest.raises(DivergenceError) as alone:
        _single(paper_robot, specs[1], grid, integrator=None)  # the default, as the batch's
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
    with pytest.raises(ConfigError, match="kp must be symmetric"):
        simulate_batch(paper_robot, TRAJ, [TrialSpec(kp=[[1.0, 2.0], [0.0, 1.0]], kd=1.0)], t=GRID)


def _keywords(function) -> set[str]:
    return {
        name
        for name, p in inspect.signature(function).parameters.items()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    }


def test_a_trial_takes_the_same_inputs_alone_prepared_and_in_a_batch():
    """TrialSpec's fields, prepare_trial's keywords and simulate_trial's (less the grid and
    the integrator settings, which a batch shares) are the same: gains, feedforward and one
    settings object. (prepare_trial also takes the trajectory already sampled on the grid
    and the trial's index in a run; simulate_trial the settings' keys as keywords.)"""
    fields = {f.name for f in dataclasses.fields(TrialSpec)}
    assert fields == {"kp", "kd", "feedforward", "settings"}
    assert _keywords(prepare_trial) - {"reference", "trial"} == fields
    assert _keywords(simulate_trial) - {"t", "integrator"} == fields
    assert inspect.signature(simulate_trial).parameters["conditions"].kind is (
        inspect.Parameter.VAR_KEYWORD
    )
