"""Identification from one trial against the simulation of one trial (target: at most 1).

Run:  python benchmarks/bench_identification.py [--repeats 3] [--duration 5] [--out FILE.json]

The UR5 example (``examples/ur5.toml``: its motion, its default gains, its 1 kHz grid),
``--duration`` s, on the UR5 carrying a 2 kg tool at ``tool0`` (a cylinder, 5 cm out) that
the URDF lacks, with joint friction (viscous 0.8 N m s/rad, Coulomb 0.5 N m), the URDF's
inverse dynamics along qd as feedforward. Timed, medians over ``--repeats``:

- one simulated trial: pd-ilc's default simulation (``simulate_trial``, the C++ kernel's
  Rodas4P2) of the arm with the tool;
- the identification of the tool (10 parameters) and the friction of every joint (12)
  from one trial (:func:`pd_ilc.ilc.identification.identify`, every step included:
  filtering, regressor, instrumental-variable fit, covariance, consistency, report).

The identified trial is recorded from a plant written here, apart from pd-ilc's: a 1 kHz
sampled PD (zero-order hold), RK4 at a quarter tick over ``pin.aba`` with the friction
torque, and logger noise (1e-6 rad, 1e-4 rad/s, seed 0) added to the recorded q and q'.
Reported beside the times: the identified mass and friction, and their errors.
"""

# The timed lambdas run inside their loop iteration (median_time calls them at once).

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
from _common import median_time, write_report

import pd_ilc
from pd_ilc.ilc.gains import default_gains
from pd_ilc.ilc.identification import IdentificationSet, identify
from pd_ilc.model.friction import JointFriction
from pd_ilc.model.plant_changes import with_payload
from pd_ilc.sim.result import TrialResult

EXAMPLE = Path(__file__).parents[1] / "examples" / "ur5.toml"
MASS = 2.0  # the payload [kg]
OFFSET = (0.0, 0.0, 0.05)  # its centre in tool0 [m]
VISCOUS, COULOMB = 0.8, 0.5  # [N m s/rad], [N m]
SUBSTEPS = 4  # RK4 steps per tick


def sampled_trial(robot, plant, friction, trajectory, t, kp, kd, feedforward) -> TrialResult:
    """The 1 kHz sampled PD on ``plant`` with ``friction``: tau held over each tick."""
    model, data = plant.model, plant.model.createData()
    ref = pd_ilc.sample(trajectory, t, nv=robot.nv)
    h = float(t[1] - t[0]) / SUBSTEPS
    q, v = ref.q[0].copy(), ref.dq[0].copy()
    qs, vs, taus = [], [], []

    def rate(q, v, tau):
        return v, pin.aba(model, data, q, v, tau + friction.torque(v))

    for k in range(t.size):
        tau = kp @ (ref.q[k] - q) + kd @ (ref.dq[k] - v) + feedforward[k]
        qs.append(q.copy())
        vs.append(v.copy())
        taus.append(tau)
        if k == t.size - 1:
            break
        for _ in range(SUBSTEPS):
            k1 = rate(q, v, tau)
            k2 = rate(q + h / 2 * k1[0], v + h / 2 * k1[1], tau)
            k3 = rate(q + h / 2 * k2[0], v + h / 2 * k2[1], tau)
            k4 = rate(q + h * k3[0], v + h * k3[1], tau)
            q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            v = v + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    q_all, v_all = np.array(qs), np.array(vs)
    return TrialResult(
        t=t, q=q_all, dq=v_all, e=ref.q - q_all, de=ref.dq - v_all, torque=np.array(taus),
        n_steps_taken=(t.size - 1) * SUBSTEPS, max_error_ratio=0.0,
    )  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--out", type=Path, default=None, help="also write JSON here")
    args = parser.parse_args(argv)
    experiment = pd_ilc.load_experiment(EXAMPLE)
    robot, trajectory = experiment.robot, experiment.trajectory
    tool = pin.Inertia.FromCylinder(MASS, 0.04, 0.10).inertia
    plant = with_payload(robot, MASS, "tool0", offset=OFFSET, inertia=tool)
    friction = JointFriction(np.full(robot.nv, VISCOUS), np.full(robot.nv, COULOMB))
    t = pd_ilc.time_grid(args.duration, 1e-3)
    gains = default_gains(robot, trajectory, args.duration)
    reference = pd_ilc.sample(trajectory, t, nv=robot.nv)
    feedforward = robot.inverse_dynamics_trajectory(reference.q, reference.dq, reference.ddq)

    def simulate():
        return pd_ilc.simulate_trial(
            plant, trajectory, t=t, kp=gains.kp0, kd=gains.kd0, feedforward=feedforward
        )

    rng = np.random.default_rng(0)
    clean = sampled_trial(robot, plant, friction, trajectory, t, gains.kp0, gains.kd0, feedforward)
    trial = dataclasses.replace(
        clean,
        q_noise=1e-6 * rng.standard_normal(clean.q.shape),
        dq_noise=1e-4 * rng.standard_normal(clean.dq.shape),
    )
    parameters = IdentificationSet(payload="tool0", friction=True)

    def fit():
        return identify(robot, trial, parameters, hold="zoh")

    identified = fit()
    simulate_s = median_time(simulate, args.repeats)
    identify_s = median_time(fit, args.repeats)
    ratio = identify_s / simulate_s
    mass = identified.payload.mass
    found = identified.friction.friction
    friction_error = float(
        max(np.abs(found.viscous / VISCOUS - 1).max(), np.abs(found.coulomb / COULOMB - 1).max())
    )
    print(f"UR5 example, {args.duration:g} s at 1 kHz, a {MASS:g} kg tool at tool0, friction")
    print(f"  one simulated trial (simulate_trial, default) {simulate_s * 1e3:9.1f} ms")
    print(f"  identification (payload + friction, 22 par.)  {identify_s * 1e3:9.1f} ms")
    print(f"  identification / simulation                   {ratio:9.3f}   (target <= 1)")
    print(
        f"  identified mass {mass:.4f} kg (error {abs(mass - MASS) / MASS:.2%}), "
        f"std {identified.std[0]:.2g} kg; {identified.trials[0].n_samples} samples used"
    )
    print(f"  friction: largest error {friction_error:.2%} (viscous and Coulomb, every joint)")
    report = {
        "duration_s": args.duration,
        "repeats": args.repeats,
        "simulate_s": simulate_s,
        "identify_s": identify_s,
        "identify_over_simulate": ratio,
        "target": 1.0,
        "mass_kg": mass,
        "mass_error": abs(mass - MASS) / MASS,
        "mass_std_kg": float(identified.std[0]),
        "friction_error": friction_error,
        "n_samples": identified.trials[0].n_samples,
        "consistency": identified.consistency,
    }
    if args.out is not None:
        write_report(args.out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
