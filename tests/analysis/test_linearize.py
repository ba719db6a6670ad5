"""The linearisation along qd (eq. 9) against finite differences and the 2-link closed form."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc.analysis.linearize import linearize
from pd_ilc.errors import ConfigError, ShapeError

# The paper's Section 5 arm (PAPER_NOTES): masses, lengths, centres of mass, own inertias.
M1, M2, L1, R1, R2, I1C, I2C, G = 10.0, 5.0, 1.0, 0.5, 0.5, 0.83, 0.3, 9.81


@pytest.fixture(scope="module")
def ur5() -> pd_ilc.RobotModel:
    import example_robot_data

    model = example_robot_data.load("ur5").model
    return pd_ilc.RobotModel(model=model, name="ur5", source="ur5")


def _ur5_trajectory() -> pd_ilc.SumOfSines:
    rng = np.random.default_rng(7)
    return pd_ilc.SumOfSines(
        amplitudes=rng.uniform(0.2, 0.8, (6, 2)),
        frequencies=rng.uniform(0.5, 3.0, (6, 2)),
        phases=rng.uniform(0, 2 * np.pi, (6, 2)),
        offsets=rng.uniform(-0.5, 0.5, 6),
    )


def _fd_jacobian(f, x: np.ndarray, h: float) -> np.ndarray:
    cols = []
    for i in range(x.size):
        dx = np.zeros_like(x)
        dx[i] = h
        cols.append((f(x + dx) - f(x - dx)) / (2 * h))
    return np.stack(cols, axis=1)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


CASES = ["paper", "ur5"]


@pytest.fixture(params=CASES)
def case(request, paper_robot, ur5):
    if request.param == "paper":
        return paper_robot, pd_ilc.paper_trajectory()
    return ur5, _ur5_trajectory()


def test_matches_finite_differences_of_rnea(case):
    robot, traj = case
    t = np.linspace(0.0, 5.0, 7)
    lin = linearize(robot, traj, t)
    qd, dqd, ddqd = traj.evaluate(t)
    h = 1e-6
    for k in range(t.size):
        q, v, a = qd[k], dqd[k], ddqd[k]
        f_fd = _fd_jacobian(lambda x, v=v, a=a: robot.inverse_dynamics(x, v, a), q, h)
        cc1_fd = _fd_jacobian(lambda x, q=q, a=a: robot.inverse_dynamics(q, x, a), v, h)
        d_fd = _fd_jacobian(lambda x, q=q, v=v: robot.inverse_dynamics(q, v, x), a, h)
        assert _rel(lin.F[k], f_fd) < 1e-6
        assert _rel(lin.C[k] + lin.C1[k], cc1_fd) < 1e-6
        assert _rel(lin.D[k], d_fd) < 1e-6
        np.testing.assert_allclose(lin.H[k], robot.inverse_dynamics(q, v, a), rtol=1e-12)


def test_coriolis_factorisation_properties(case):
    """C q' is the velocity term of RNEA, and D' - 2C is skew-symmetric along qd."""
    robot, traj = case
    t = np.linspace(0.3, 4.7, 5)
    lin = linearize(robot, traj, t)
    qd, dqd, _ = traj.evaluate(t)
    h = 1e-5
    d_plus = linearize(robot, traj, t + h).D
    d_minus = linearize(robot, traj, t - h).D
    d_dot = (d_plus - d_minus) / (2 * h)
    for k in range(t.size):
        zero = np.zeros(robot.nv)
        velocity_term = robot.inverse_dynamics(qd[k], dqd[k], zero) - robot.gravity(qd[k])
        assert _rel(lin.C[k] @ dqd[k], velocity_term) < 1e-10
        n = d_dot[k] - 2 * lin.C[k]
        assert np.abs(n + n.T).max() < 1e-6 * np.abs(n).max()


def test_c1_dot_matches_time_derivative_on_a_fine_grid(case):
    robot, traj = case
    step = 1e-4
    t0 = np.array([0.7, 2.1, 3.9])
    lin = linearize(robot, traj, t0)
    # Independent: 5-point stencil of C1 on the trajectory with a different step.
    offsets = np.array([-2, -1, 1, 2]) * 2 * step
    weights = np.array([1, -8, 8, -1]) / (12 * 2 * step)
    c1 = [linearize(robot, traj, t0 + o).C1 for o in offsets]
    c1_dot = sum(w * c for w, c in zip(weights, c1, strict=True))
    assert _rel(lin.C1_dot, c1_dot) < 1e-6


def _closed_form(q, dq, ddq):
    """D, C, C1, F, H of the paper's 2-link arm (PAPER_NOTES), C1 and F derived by hand."""
    i1 = I1C + M1 * R1**2 + M2 * L1**2
    i2 = I2C + M2 * R2**2
    a = M2 * R2 * L1
    q1, q2 = q
    v1, v2 = dq
    s2, c2 = np.sin(q2), np.cos(q2)
    D = np.array([[i1 + i2 + 2 * a * c2, i2 + a * c2], [i2 + a * c2, i2]])
    C = a * s2 * np.array([[-v2, -(v1 + v2)], [v1, 0.0]])
    Gv = np.array(
        [
            (M1 * R1 + M2 * L1) * G * np.cos(q1) + M2 * R2 * G * np.cos(q1 + q2),
            M2 * R2 * G * np.cos(q1 + q2),
        ]
    )
    # C q' = a s2 [-(2 v1 v2 + v2^2), v1^2]; d(C q')/dq' - C = C1 (G has no q' term).
    dcq_dv = a * s2 * np.array([[-2 * v2, -2 * (v1 + v2)], [2 * v1, 0.0]])
    C1 = dcq_dv - C
    # F = dD/dq qd'' + d(C q')/dq + dG/dq; only q2 enters D and C.
    dD_dq2 = -a * s2 * np.array([[2.0, 1.0], [1.0, 0.0]])
    dcq_dq2 = a * c2 * np.array([-(2 * v1 * v2 + v2**2), v1**2])
    s1, s12 = np.sin(q1), np.sin(q1 + q2)
    dG = np.array(
        [
            [-(M1 * R1 + M2 * L1) * G * s1 - M2 * R2 * G * s12, -M2 * R2 * G * s12],
            [-M2 * R2 * G * s12, -M2 * R2 * G * s12],
        ]
    )
    F = dG.copy()
    F[:, 1] += dD_dq2 @ ddq + dcq_dq2
    H = D @ ddq + C @ dq + Gv
    return D, C, C1, F, H


def _closed_form_c1_dot(q, dq, ddq):
    """d/dt of C1 = a sin q2 [[-q2', -(q1'+q2')], [q1', 0]] along the motion."""
    a = M2 * R2 * L1
    v1, v2 = dq
    a1, a2 = ddq
    s2, c2 = np.sin(q[1]), np.cos(q[1])
    return a * c2 * v2 * np.array([[-v2, -(v1 + v2)], [v1, 0.0]]) + a * s2 * np.array(
        [[-a2, -(a1 + a2)], [a1, 0.0]]
    )


def test_two_link_closed_form(paper_robot):
    traj = pd_ilc.paper_trajectory()
    t = np.linspace(0.0, 5.0, 51)
    lin = linearize(paper_robot, traj, t)
    qd, dqd, ddqd = traj.evaluate(t)
    for k in range(t.size):
        D, C, C1, F, H = _closed_form(qd[k], dqd[k], ddqd[k])
        np.testing.assert_allclose(lin.D[k], D, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(lin.C[k], C, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(lin.C1[k], C1, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(lin.F[k], F, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(lin.H[k], H, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(
            lin.C1_dot[k], _closed_form_c1_dot(qd[k], dqd[k], ddqd[k]), rtol=1e-6, atol=1e-6
        )


def test_arrays_are_read_only_and_shaped(paper_robot):
    lin = linearize(paper_robot, pd_ilc.paper_trajectory(), np.linspace(0, 1, 11))
    assert lin.nv == 2 and lin.n_t == 11
    assert lin.D.shape == (11, 2, 2) and lin.H.shape == (11, 2)
    with pytest.raises(ValueError, match="read-only"):
        lin.F[0, 0, 0] = 1.0


def test_rejects_bad_inputs(paper_robot, ur5):
    with pytest.raises(ShapeError, match="the trajectory has 2 joints but the robot has 6"):
        linearize(ur5, pd_ilc.paper_trajectory(), np.linspace(0, 1, 3))
    with pytest.raises(ConfigError, match="time_step must be a finite positive number"):
        linearize(paper_robot, pd_ilc.paper_trajectory(), np.linspace(0, 1, 3), time_step=0.0)


def test_friction_is_in_the_linearisation(paper_robot):
    """With joint friction, C + C1 and H are those of the inverse dynamics RNEA - tau_f:
    C1 gains the friction's damping at qd', H its torque; D and F do not change."""
    from pd_ilc.model.friction import JointFriction
    from pd_ilc.model.plant_changes import with_friction

    friction = JointFriction([0.8, 0.5], [0.5, 0.3], 0.5)
    robot = with_friction(paper_robot, friction)
    traj = pd_ilc.paper_trajectory()
    t = np.linspace(0.0, 2.0, 5)
    lin, rigid = linearize(robot, traj, t), linearize(paper_robot, traj, t)
    qd, dqd, ddqd = traj.evaluate(t)
    for k in range(t.size):
        q, v, a = qd[k], dqd[k], ddqd[k]
        cc1_fd = _fd_jacobian(lambda x, q=q, a=a: robot.inverse_dynamics(q, x, a), v, 1e-6)
        assert _rel(lin.C[k] + lin.C1[k], cc1_fd) < 1e-6
        np.testing.assert_allclose(
            lin.C1[k] - rigid.C1[k], np.diag(friction.damping(v)), rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(lin.H[k], robot.inverse_dynamics(q, v, a), rtol=1e-12)
    np.testing.assert_array_equal(lin.D, rigid.D)
    np.testing.assert_array_equal(lin.F, rigid.F)
    assert np.abs(lin.C1_dot - rigid.C1_dot).max() > 1e-3  # the damping varies along qd'


def test_friction_damping_raises_the_paper_condition_lp(paper_robot):
    """lp = l_min(Kd0 + 2 C1 - 2 K D): the friction's damping in C1 raises it by at least
    twice the smallest damping along qd (Weyl's inequality)."""
    from pd_ilc.analysis.conditions import margins
    from pd_ilc.model.friction import JointFriction
    from pd_ilc.model.plant_changes import with_friction

    friction = JointFriction([0.8, 0.5], [0.5, 0.3], 0.5)
    robot = with_friction(paper_robot, friction)
    traj = pd_ilc.paper_trajectory()
    t = np.linspace(0.0, 2.0, 41)
    kd0 = 210.0 * np.eye(2)
    rough = margins(linearize(robot, traj, t), kd0, 1.0)
    rigid = margins(linearize(paper_robot, traj, t), kd0, 1.0)
    least = 2.0 * friction.damping(traj.evaluate(t)[1]).min(axis=1)
    assert np.all(rough.lp - rigid.lp >= least - 1e-9)
