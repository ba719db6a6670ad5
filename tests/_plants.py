"""A plant written apart from pd-ilc's simulator, for identification tests (not a test module).

A sampled PD loop as a real arm runs it: every ``dt`` the controller reads the state and
computes ``tau = Kp (qd - q) + Kd (qd' - q') + RNEA_urdf(qd, qd', qd'')``, held over the
tick (a zero-order hold); the arm is ``q'' = ABA(q, q', tau + tau_f(q'))`` with the
friction torque ``tau_f = -(b q' + c tanh(q'/v_s))``, stepped by classical RK4 with
``substeps`` steps per tick. Only Pinocchio's ABA and RNEA are used.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import pd_ilc
from pd_ilc.ilc.gains import default_gains
from pd_ilc.model.friction import JointFriction
from pd_ilc.model.plant_changes import with_payload
from pd_ilc.sim.result import TrialResult

#: The payload of the tests: 2 kg, a cylinder (radius 4 cm, length 10 cm) 5 cm out along
#: tool0's z axis, tilted by 0.3 rad about x, as a tool would be.
PAYLOAD_MASS = 2.0
PAYLOAD_OFFSET = (0.01, -0.02, 0.05)
VISCOUS = 0.8
COULOMB = 0.5


def payload_inertia() -> np.ndarray:
    """(3, 3) the tool's rotational inertia about its centre in tool0's axes [kg m^2]."""
    cylinder = pin.Inertia.FromCylinder(PAYLOAD_MASS, 0.04, 0.10).inertia
    tilt = pin.utils.rotate("x", 0.3)
    return tilt @ cylinder @ tilt.T


def ur5_case(duration: float = 2.0):
    """The UR5 example (examples/ur5.toml): robot, trajectory, grid, gains."""
    experiment = pd_ilc.load_experiment("examples/ur5.toml")
    robot = experiment.robot
    t = pd_ilc.time_grid(duration, 1e-3)
    gains = default_gains(robot, experiment.trajectory, duration)
    return robot, experiment.trajectory, t, gains


def ur5_plant(robot: pd_ilc.RobotModel, *, point_mass: bool = False) -> pd_ilc.RobotModel:
    """The UR5 carrying the test payload at tool0 (a point mass at its centre if asked)."""
    return with_payload(
        robot,
        PAYLOAD_MASS,
        "tool0",
        offset=PAYLOAD_OFFSET,
        inertia=None if point_mass else payload_inertia(),
    )


def sampled_trial(
    nominal: pd_ilc.RobotModel,
    plant: pd_ilc.RobotModel,
    friction: JointFriction,
    trajectory,
    t: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    *,
    substeps: int = 4,
) -> TrialResult:
    """One trial of the sampled loop on ``plant`` (the module docstring), noise-free.

    Returns:
        The trial: the state at each tick, and the torque held from it (``torque[k]``
        acts over [t_k, t_k+1)).
    """
    model, data = plant.model, plant.model.createData()
    ref = pd_ilc.sample(trajectory, t, nv=nominal.nv)
    feedforward = nominal.inverse_dynamics_trajectory(ref.q, ref.dq, ref.ddq)
    dt = float(t[1] - t[0])
    h = dt / substeps
    q, v = ref.q[0].copy(), ref.dq[0].copy()
    qs, vs, taus = [], [], []

    def rate(q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return v, pin.aba(model, data, q, v, tau + friction.torque(v))

    for k in range(t.size):
        tau = kp @ (ref.q[k] - q) + kd @ (ref.dq[k] - v) + feedforward[k]
        qs.append(q.copy())
        vs.append(v.copy())
        taus.append(tau)
        if k == t.size - 1:
            break
        for _ in range(substeps):
            k1 = rate(q, v, tau)
            k2 = rate(q + h / 2 * k1[0], v + h / 2 * k1[1], tau)
            k3 = rate(q + h / 2 * k2[0], v + h / 2 * k2[1], tau)
            k4 = rate(q + h * k3[0], v + h * k3[1], tau)
            q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            v = v + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    q_all, v_all, tau_all = np.array(qs), np.array(vs), np.array(taus)
    return TrialResult(
        t=np.array(t),
        q=q_all,
        dq=v_all,
        e=ref.q - q_all,
        de=ref.dq - v_all,
        torque=tau_all,
        n_steps_taken=(t.size - 1) * substeps,
        max_error_ratio=0.0,
    )


def logged(trial: TrialResult, seed: int, q_std: float = 1e-6, dq_std: float = 1e-4):
    """``trial`` as a logger records it: noise on q [rad] and q' [rad/s], seeded."""
    import dataclasses

    rng = np.random.default_rng(seed)
    return dataclasses.replace(
        trial,
        q_noise=q_std * rng.standard_normal(trial.q.shape),
        dq_noise=dq_std * rng.standard_normal(trial.dq.shape),
    )


def true_friction(nv: int) -> JointFriction:
    """The plants' friction: viscous 0.8 N m s/rad, Coulomb 0.5 N m on every joint."""
    return JointFriction(np.full(nv, VISCOUS), np.full(nv, COULOMB))
