"""A linear closed loop with a closed form, for the integrators' tests.

A single prismatic joint under gravity with PD feedback on a sine is a linear ODE with
sinusoidal forcing: its exact solution is one matrix exponential of the loop augmented with
the sine's oscillator.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg import expm

import pd_ilc

MASS = 2.0  # [kg]
AMPLITUDE, OMEGA = 0.3, 4.0  # qd = A sin(w t) [m, rad/s]
T = pd_ilc.time_grid(1.0, 1e-3)


def _slider() -> pd_ilc.RobotModel:
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelPZ(), pin.SE3.Identity(), "slider")
    model.appendBodyToJoint(joint, pin.Inertia.FromBox(MASS, 0.1, 0.1, 0.1), pin.SE3.Identity())
    return pd_ilc.RobotModel(model=model, name="slider", source="one prismatic joint")


def _exact(kp: float, kd: float, t: np.ndarray = T) -> np.ndarray:
    """(n, 2) exact (q, q') on t: z = (q, q', sin wt, cos wt, 1), z' = A z."""
    g = 9.81  # gravity acts along the joint's axis (-z)
    a = np.zeros((5, 5))
    a[0, 1] = 1.0
    a[1] = [-kp / MASS, -kd / MASS, kp * AMPLITUDE / MASS, kd * AMPLITUDE * OMEGA / MASS, -g]
    a[2, 3], a[3, 2] = OMEGA, -OMEGA
    z0 = np.array([0.0, AMPLITUDE * OMEGA, 0.0, 1.0, 1.0])  # starts on qd(0), qd'(0)
    return np.array([(expm(a * time) @ z0)[:2] for time in t])


def _trial(
    settings: pd_ilc.Integrator, kp: float, kd: float, t: np.ndarray = T
) -> pd_ilc.TrialResult:
    trajectory = pd_ilc.SumOfSines(amplitudes=[[AMPLITUDE]], frequencies=[[OMEGA]], phases=[[0.0]])
    return pd_ilc.simulate_trial(_slider(), trajectory, t=t, kp=kp, kd=kd, integrator=settings)
