"""One trial of the plant: the robot under PD feedback plus a replayed feedforward.

Inside trial j the applied torque is

    T(t) = Kp e(t) + Kd e'(t) + Tff(t),     e = qd - q,

with ``Tff`` the feedforward (the previous trial's torque T^{j-1} in the paper's law), and
the plant is ``q'' = ABA(q, q', T - Ta)`` (the disturbance enters on the left of eq. 1).
``Tff`` is known on the output grid and replayed by linear interpolation in time.

The default integrator is Rodas4P2 (Steinebach 2020: the structure of Hairer & Wanner's
RODAS4, *Solving ODEs II*, VI.4, with coefficients that avoid its order reduction on stiff
tracking problems) in the C++ kernel: a linearly-implicit Rosenbrock method, order 4,
L-stable and stiffly accurate, with
an embedded order-3 error estimate that chooses every step, not tied to the output grid
(:class:`~pd_ilc.sim.integrators.Rodas4P2`). Its Jacobian is exact, from Pinocchio's analytic
ABA derivatives plus the PD gains, so high gains (stiff closed loops) cost no stability:
where classical RK4 at 1 ms blows up from Kp = Kd = 1260 on, Rodas4P2 does not. The forcing
between grid points comes from cubic Hermite interpolation of the trajectory terms and
linear interpolation of the feedforward, the grid states from cubic Hermite interpolation
between step ends, and the part of the forcing a long step does not see is bounded and
charged to its error estimate (a rough feedforward keeps the steps on the grid).

RODAS3 (Sandu et al. 1997; order 3, :class:`~pd_ilc.sim.integrators.Rodas3`) is the method
with a NumPy reference, and what runs without the kernel. Its steps are aligned with the
output grid (RODAS3 evaluates only at the ends of a step, where the feedforward is
sampled); a grid interval whose error estimate exceeds the tolerance is halved,
recursively. With ``Rodas3(max_stride=m)``, m > 1, a step may also span up to m grid
intervals (C++ only).

Two backends step prepared trials (:func:`~pd_ilc.sim.backend.run_prepared`): the C++ kernel
(``pd_ilc.sim._kernel`` on Pinocchio's C++ API, built at install time, see
:mod:`pd_ilc.sim.kernel`; it alone does Rodas4P2, Dopri5 and ``max_stride > 1``) and the
NumPy reference of RODAS3 (:mod:`pd_ilc.sim.stepper`, batched). ``Rodas3(backend=...)``
chooses; both agree to rounding (far below the tolerance), and ``describe()`` says which
ran. Dopri5 is an explicit Dormand-Prince 5(4) for non-stiff loops (low gains).
"""

from __future__ import annotations

from typing import Any

from numpy.typing import ArrayLike

from .._arguments import check_arguments
from .._validation import FloatArray
from ..errors import DivergenceError
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory
from .integrators import Integrator, as_integrator
from .plant import plant_schedule
from .prepare import prepare_trial
from .result import TrialResult, check_grid
from .settings import TrialSettings


def simulate_trial(
    robot: RobotModel,
    trajectory: Trajectory,
    *,
    t: FloatArray,
    kp: ArrayLike,
    kd: ArrayLike,
    feedforward: ArrayLike | None = None,
    integrator: Integrator | None = None,
    settings: TrialSettings | None = None,
    **conditions: Any,
) -> TrialResult:
    """Simulate one trial of the PD-feedback + feedforward closed loop.

    Args:
        robot: the plant (its Pinocchio model gives the dynamics).
        trajectory: the desired motion qd(t).
        t: (n_steps,) output grid [s], increasing, starting anywhere.
        kp: (nv, nv) position gain [N m/rad] (scalars and vectors are accepted too);
            symmetric positive semi-definite (zero switches the feedback off).
        kd: (nv, nv) velocity gain [N m s/rad], likewise.
        feedforward: (n_steps, nv) torque Tff on the grid [N m]; default zeros.
        integrator: settings; default
            :func:`~pd_ilc.sim.integrators.default_integrator` () (Rodas4P2 in C++).
        settings: the trial's conditions (:class:`~pd_ilc.sim.settings.TrialSettings`:
            disturbance, initial state, torque limit, measurement noise, plant); default
            none of them.
        **conditions: the same conditions as keywords (they win over ``settings``), e.g.
            ``torque_limit=robot.effort_limit`` or ``measurement_noise=(q_noise,
            dq_noise)``, each (n_steps, nv) [rad, rad/s], added to what the controller
            measures (linearly interpolated between samples; the recorded errors ``e``,
            ``de`` stay the true ones).

    Returns:
        The recorded trial.

    Raises:
        ShapeError, NonFiniteError, ConfigError: bad input (the message names it).
        DivergenceError: the state left the sane range (``cause="control"``) or the
            integrator could not meet its tolerance (``cause="integrator"``).
    """
    check_arguments(robot=robot, trajectory=trajectory)
    grid = check_grid(t)
    chosen = TrialSettings.build(settings, **conditions)
    plant = plant_schedule(robot, chosen.plant)(0)
    prepared = prepare_trial(
        plant.robot, trajectory, grid, kp=kp, kd=kd, feedforward=feedforward, settings=chosen
    )
    outcome = plant.run(grid, [prepared], as_integrator(integrator), 1)[0]
    if isinstance(outcome, DivergenceError):
        raise outcome
    return outcome


__all__ = ["simulate_trial"]
