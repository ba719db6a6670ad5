"""Property-based tests (hypothesis, derandomized) over the documented input domains.

- a run's results are finite, or a PdIlcError is raised: never a silent NaN;
- the learning update is linear in the error (eq. 2 in the recorded torque; superposition
  in every law's feedforward);
- batched runs equal serial runs, bit for bit;
- save/load round-trips any history (History.save and the per-trial files of pd_ilc.results);
- a run is deterministic for a seed (and trials' random parts differ).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import pd_ilc
from pd_ilc.errors import PdIlcError
from pd_ilc.ilc.history import History, TrialRecord
from pd_ilc.ilc.laws import (
    DTypeLaw,
    FixedPDLaw,
    PTypeLaw,
    QFilteredPDLaw,
    SwitchedPDLaw,
    doubling_schedule,
    paper_schedule,
)
from pd_ilc.model.disturbance import PaperDisturbance, RandomDisturbance
from pd_ilc.model.noise import GaussianNoise
from pd_ilc.model.trajectory import SumOfSines, paper_trajectory
from pd_ilc.sim import Rodas3, TrialResult, simulate_trial, time_grid

FAST = settings(
    derandomize=True,
    database=None,
    deadline=None,
    max_examples=12,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
DURATION, DT = 0.05, 1e-3
EPS = np.finfo(np.float64).eps


@pytest.fixture(scope="module")
def robot():
    return pd_ilc.load_robot("paper")


def chain_urdf(masses: list[float], lengths: list[float]) -> str:
    """A planar serial chain of revolute joints about y, links along z (rods)."""
    parts = ['<robot name="chain">', '<link name="base"/>']
    parent = "base"
    for i, (m, length) in enumerate(zip(masses, lengths, strict=True)):
        inertia = m * length**2 / 12 + 1e-6
        parts.append(
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="l{i}"/><origin xyz="0 0 {lengths[i - 1] if i else 0}"/>'
            '<axis xyz="0 1 0"/><limit lower="-6" upper="6" effort="1000" velocity="100"/>'
            "</joint>"
        )
        parts.append(
            f'<link name="l{i}"><inertial><origin xyz="0 0 {length / 2}"/>'
            f'<mass value="{m}"/><inertia ixx="{inertia}" iyy="{inertia}" izz="1e-6" '
            'ixy="0" ixz="0" iyz="0"/></inertial></link>'
        )
        parent = f"l{i}"
    parts.append("</robot>")
    return "".join(parts)


def assert_all_finite(history: History) -> None:
    for trial in history.trials:
        r = trial.result
        for name in ("q", "dq", "e", "de", "torque"):
            assert np.isfinite(getattr(r, name)).all(), name
        assert np.isfinite(trial.feedforward).all()
        assert np.isfinite(trial.metrics.max_abs_error).all()


gains = st.floats(1e-1, 1e4)


@FAST
@given(
    kp0=gains,
    kd0=gains,
    schedule=st.sampled_from([paper_schedule, doubling_schedule]),
    amplitude=st.floats(-1e3, 1e3),
    offset=st.floats(-1.0, 1.0),
    limit=st.none() | st.floats(1e-3, 1e4),
    noise=st.floats(0.0, 1e-3),
    halvings=st.integers(4, 9),
)
def test_results_are_finite_or_an_error(
    robot, kp0, kd0, schedule, amplitude, offset, limit, noise, halvings
):
    try:
        history = pd_ilc.run_ilc(
            robot,
            paper_trajectory(),
            SwitchedPDLaw(kp0, kd0, schedule=schedule),
            n_trials=3,
            duration=DURATION,
            dt=DT,
            disturbance=PaperDisturbance(amplitude=amplitude),
            initial_state=([offset, 1.0], [3.0, 0.0]),
            torque_limit=None if limit is None else [limit, limit],
            measurement_noise=GaussianNoise(q_std=noise, dq_std=10 * noise, seed=1),
            integrator=Rodas3(max_halvings=halvings),
        )
    except PdIlcError as exc:
        event(f"refused: {type(exc).__name__}")
        return
    event("ran: finite")
    assert_all_finite(history)


@FAST
@given(
    masses=st.lists(st.floats(1e-2, 50.0), min_size=1, max_size=4),
    data=st.data(),
)
def test_any_chain_arm_gives_finite_results_or_an_error(tmp_path, masses, data):
    lengths = data.draw(st.lists(st.floats(0.05, 2.0), min_size=len(masses), max_size=len(masses)))
    amplitude = data.draw(st.floats(0.0, 1.5))
    path = tmp_path / "chain.urdf"
    path.write_text(chain_urdf(masses, lengths))
    robot = pd_ilc.load_robot(path)
    n = robot.nv
    trajectory = SumOfSines([[amplitude]] * n, [[2.0]] * n)
    try:
        history = pd_ilc.run_ilc(
            robot, trajectory, SwitchedPDLaw(100.0, 20.0), n_trials=2, duration=DURATION, dt=DT
        )
    except PdIlcError as exc:
        event(f"refused: {type(exc).__name__}")
        return
    event("ran: finite")
    assert_all_finite(history)


@FAST
@given(
    kp=arrays(np.float64, 2, elements=st.floats(0.0, 1e4)),
    kd=arrays(np.float64, 2, elements=st.floats(0.0, 1e3)),
    scale=st.floats(-50.0, 50.0),
)
def test_recorded_torque_is_linear_in_the_error(robot, kp, kd, scale):
    """Eq. 2 inside a trial: T = Kp e + Kd e' + Tff, read back from what was recorded."""
    t = time_grid(DURATION, DT)
    feedforward = scale * np.stack([np.sin(7 * t), np.cos(3 * t)], axis=1)
    try:
        r = simulate_trial(robot, paper_trajectory(), t=t, kp=kp, kd=kd, feedforward=feedforward)
    except PdIlcError:
        return
    law = r.e @ np.diag(kp) + r.de @ np.diag(kd) + feedforward
    # Rounding of the two forms (qd - q) Kp and qd Kp - q Kp: a few eps of each product.
    q_scale = np.abs(r.q).max() + np.abs(r.e).max() + 1.0
    dq_scale = np.abs(r.dq).max() + np.abs(r.de).max() + 1.0
    bound = 16 * EPS * (kp.max() * q_scale + kd.max() * dq_scale + np.abs(feedforward).max())
    np.testing.assert_allclose(r.torque, law, rtol=0, atol=bound)


def _fake_result(rng: np.random.Generator, n: int, nv: int, noise: bool) -> TrialResult:
    t = np.linspace(0.0, (n - 1) * 0.01, n)
    draw = lambda: rng.normal(size=(n, nv))  # noqa: E731
    return TrialResult(
        t=t,
        q=draw(),
        dq=draw(),
        e=draw(),
        de=draw(),
        torque=draw(),
        n_steps_taken=n,
        max_error_ratio=0.5,
        q_noise=draw() if noise else None,
        dq_noise=draw() if noise else None,
    )


def _combine(a: TrialResult, b: TrialResult, x: float, y: float) -> TrialResult:
    def mix(name: str):
        u, v = getattr(a, name), getattr(b, name)
        return None if u is None else x * u + y * v

    return TrialResult(
        t=a.t,
        **{k: mix(k) for k in ("q", "dq", "e", "de", "torque", "q_noise", "dq_noise")},
        n_steps_taken=a.n_steps_taken,
        max_error_ratio=a.max_error_ratio,
    )


LAWS = [
    SwitchedPDLaw(210.0, [150.0, 90.0]),
    FixedPDLaw([[200.0, 10.0], [10.0, 100.0]], 50.0),
    PTypeLaw(learning_gain=[40.0, 25.0], kp=5.0, kd=1.0),
    DTypeLaw(learning_gain=[[8.0, 1.0], [1.0, 3.0]]),
    QFilteredPDLaw(kp=210.0, kd=210.0, cutoff=8.0),
]


@FAST
@given(
    law=st.sampled_from(LAWS),
    x=st.floats(-10.0, 10.0),
    y=st.floats(-10.0, 10.0),
    seed=st.integers(0, 2**32 - 1),
    noise=st.booleans(),
)
def test_learning_update_is_linear_in_the_error(law, x, y, seed, noise):
    """Every law's next feedforward is linear in the previous trial's record."""
    rng = np.random.default_rng(seed)
    n, nv = 40, 2
    a, b = _fake_result(rng, n, nv, noise), _fake_result(rng, n, nv, noise)
    ff = lambda r: law.feedforward(1, r, n, nv)  # noqa: E731
    combined = ff(_combine(a, b, x, y))
    expected = x * ff(a) + y * ff(b)
    scale = (abs(x) + abs(y)) * (np.abs(ff(a)).max() + np.abs(ff(b)).max() + 1.0)
    np.testing.assert_allclose(combined, expected, rtol=0, atol=64 * EPS * scale)
    assert np.array_equal(law.feedforward(0, None, n, nv), np.zeros((n, nv)))


@pytest.mark.slow
@settings(FAST, max_examples=6)
@given(
    kp=st.floats(10.0, 2000.0),
    kd=st.floats(10.0, 2000.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_batched_runs_equal_serial_runs(robot, kp, kd, seed):
    from pd_ilc.ilc.loop import run_ilc_batch

    laws = [SwitchedPDLaw(kp, kd), FixedPDLaw(kd, kp), PTypeLaw(learning_gain=kp, kd=kd)]
    common = {
        "n_trials": 2,
        "duration": DURATION,
        "dt": DT,
        "disturbance": RandomDisturbance(std=1.0, bandwidth=5.0, seed=seed, nv=2),
        "measurement_noise": GaussianNoise(q_std=1e-4, dq_std=1e-3, seed=seed),
        # bit-for-bit needs the same arithmetic: serial runs on the NumPy stepper the batch
        # uses (the C++ single-trial kernel agrees to rounding: tests/test_native.py)
        "integrator": Rodas3(backend="python"),
    }
    try:
        serial = [pd_ilc.run_ilc(robot, paper_trajectory(), law, **common) for law in laws]
    except PdIlcError:
        with pytest.raises(PdIlcError):
            run_ilc_batch(robot, paper_trajectory(), laws, **common)
        return
    batched = run_ilc_batch(robot, paper_trajectory(), laws, **common)
    for a, b in zip(batched, serial, strict=True):
        assert a.metadata == b.metadata
        for ta, tb in zip(a.trials, b.trials, strict=True):
            assert np.array_equal(ta.feedforward, tb.feedforward)
            for name in ("q", "dq", "e", "de", "torque"):
                assert np.array_equal(getattr(ta.result, name), getattr(tb.result, name))


json_leaf = (
    st.none()
    | st.booleans()
    | st.integers(-(2**53), 2**53)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=10)
)
json_values = st.recursive(
    json_leaf,
    lambda children: (
        st.lists(children, max_size=3) | st.dictionaries(st.text(max_size=8), children, max_size=3)
    ),
    max_leaves=10,
)


@st.composite
def histories(draw) -> History:
    nv = draw(st.integers(1, 3))
    n = draw(st.integers(2, 6))
    n_trials = draw(st.integers(1, 3))
    noise = draw(st.booleans())
    floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
    series = lambda: draw(arrays(np.float64, (n, nv), elements=floats))  # noqa: E731
    t = np.sort(draw(arrays(np.float64, n, elements=st.floats(0, 10), unique=True)))
    trials = []
    for j in range(n_trials):
        result = TrialResult(
            t=t,
            q=series(),
            dq=series(),
            e=series(),
            de=series(),
            torque=series(),
            n_steps_taken=draw(st.integers(0, 10**6)),
            max_error_ratio=draw(st.floats(0.0, 1.0)),
            q_noise=series() if noise else None,
            dq_noise=series() if noise else None,
        )
        kp = draw(arrays(np.float64, (nv, nv), elements=floats))
        kd = draw(arrays(np.float64, (nv, nv), elements=floats))
        beta = draw(st.floats(0.1, 100.0))
        with np.errstate(all="ignore"):  # the metrics of inf/NaN data are inf/NaN
            record = TrialRecord(
                index=j, beta=beta, kp=kp, kd=kd, feedforward=series(), result=result
            )
        trials.append(record)
    names = tuple(draw(st.lists(st.text(min_size=1, max_size=6), min_size=nv, max_size=nv)))
    return History(
        name=draw(st.text(max_size=12)),
        trials=tuple(trials),
        qd=series(),
        dqd=series(),
        joint_names=names,
        metadata=draw(st.dictionaries(st.text(max_size=8), json_values, max_size=4)),
    )


def assert_same(a: History, b: History) -> None:
    assert (a.name, a.joint_names, a.metadata) == (b.name, b.joint_names, b.metadata)
    assert np.array_equal(a.qd, b.qd, equal_nan=True)
    for ta, tb in zip(a.trials, b.trials, strict=True):
        assert (ta.index, ta.beta) == (tb.index, tb.beta)
        for name in ("kp", "kd", "feedforward"):
            assert np.array_equal(getattr(ta, name), getattr(tb, name), equal_nan=True)
        for name in ("t", "q", "dq", "e", "de", "torque", "q_noise", "dq_noise"):
            u, v = getattr(ta.result, name), getattr(tb.result, name)
            assert (u is None) == (v is None)
            if u is not None:
                assert np.array_equal(u, v, equal_nan=True), name
        assert ta.result.n_steps_taken == tb.result.n_steps_taken
        assert ta.result.max_error_ratio == tb.result.max_error_ratio


@settings(FAST, max_examples=25)
@given(history=histories())
def test_save_load_round_trips_any_history(tmp_path, history):
    with np.errstate(invalid="ignore", over="ignore"):  # metrics of NaN/inf data
        History.save(history, tmp_path / "h")
        again = History.load(tmp_path / "h")
    assert_same(again, history)


@settings(FAST, max_examples=25)
@given(history=histories())
def test_trial_files_round_trip_any_trial(tmp_path_factory, history):
    from pd_ilc.results import ResultWriter

    folder = tmp_path_factory.mktemp("store")
    store = ResultWriter.create(folder, fingerprint={}, cases={"c": history.n_trials})
    with np.errstate(invalid="ignore", over="ignore"):
        for trial in history.trials:
            store.write_trial("c", trial)
        again = ResultWriter.open(folder).trials("c")
    assert_same(
        History(history.name, again, history.qd, history.dqd, history.joint_names, {}),
        History(history.name, history.trials, history.qd, history.dqd, history.joint_names, {}),
    )


@settings(FAST, max_examples=5)
@given(seed=st.integers(0, 2**63 - 1), std=st.floats(0.1, 5.0))
def test_a_run_is_deterministic_for_a_seed(robot, seed, std):
    def run(s: int) -> History:
        return pd_ilc.run_ilc(
            robot,
            paper_trajectory(),
            SwitchedPDLaw(210.0, 210.0),
            n_trials=2,
            duration=DURATION,
            dt=DT,
            disturbance=RandomDisturbance(std=std, bandwidth=5.0, seed=s, nv=2),
            measurement_noise=GaussianNoise(q_std=1e-4, dq_std=1e-3, seed=s),
        )

    a, b = run(seed), run(seed)
    assert_same(a, b)
    other = run(seed ^ 1)
    assert not np.array_equal(a.trials[0].result.q, other.trials[0].result.q)
    # Non-repeatable: each trial has its own realisation of the noise.
    assert not np.array_equal(a.trials[0].result.q_noise, a.trials[1].result.q_noise)
