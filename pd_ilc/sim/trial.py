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

Two backends step prepared trials (:func:`run_prepared`): the C++ kernel
(``pd_ilc.sim._kernel`` on Pinocchio's C++ API, built at install time, see
:mod:`pd_ilc.sim.kernel`; it alone does Rodas4P2, Dopri5 and ``max_stride > 1``) and the
NumPy reference of RODAS3 (:mod:`pd_ilc.sim.stepper`, batched). ``Rodas3(backend=...)``
chooses; both agree to rounding (far below the tolerance), and ``describe()`` says which
ran. Dopri5 is an explicit Dormand-Prince 5(4) for non-stiff loops (low gains).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, check_arguments
from ..errors import DivergenceError
from ..model.disturbance import Disturbance
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory
from .integrators import Integrator, Rodas3, as_integrator, input_error
from .kernel import run_native
from .prepare import PreparedTrial, prepare_trial
from .result import TrialResult, check_grid
from .stepper import run_reference


def run_prepared(
    robot: RobotModel,
    grid: FloatArray,
    trials: list[PreparedTrial],
    integrator: Integrator | None = None,
    num_threads: int = 1,
) -> list[TrialResult | DivergenceError]:
    """Step B prepared trials of one robot; one result or error per trial.

    Every member is stepped with exactly the arithmetic it gets alone, so a batch
    reproduces the one-by-one results: on the native backend each member runs alone through
    the C++ kernel (``num_threads`` at a time); on the NumPy one all members are stepped
    together (:func:`~pd_ilc.sim.stepper.run_reference`). A member that diverges stops, the
    others go on.

    Args:
        robot: the plant.
        grid: (n_steps,) output grid [s], the one the trials were prepared on.
        trials: the B members (:func:`~pd_ilc.sim.prepare.prepare_trial`).
        integrator: settings; default
            :func:`~pd_ilc.sim.integrators.default_integrator` () (Rodas4P2 in C++).
        num_threads: kernel threads, or threads of Pinocchio's batched ABA.

    Returns:
        One :class:`~pd_ilc.sim.result.TrialResult`, or the
        :class:`~pd_ilc.errors.DivergenceError` that ended it, per member, in order.
    """
    settings = as_integrator(integrator)
    outcomes: list[TrialResult | DivergenceError]
    if settings.resolved_backend() == "native":
        # Each member alone through the kernel (which releases the GIL while it steps).
        threads = min(max(1, int(num_threads)), len(trials))
        if threads == 1:
            outcomes = [run_native(robot, grid, tr, settings) for tr in trials]
        else:
            with ThreadPoolExecutor(max_workers=threads) as pool:
                outcomes = list(pool.map(lambda tr: run_native(robot, grid, tr, settings), trials))
    else:
        assert isinstance(settings, Rodas3)  # the NumPy reference is RODAS3 (Dopri5 is native)
        outcomes = run_reference(robot, grid, trials, settings, num_threads)
    # Which of control, integrator or input failed: an implausible disturbance is the input's.
    effort = np.asarray(robot.model.effortLimit, dtype=np.float64)
    return [
        input_error(o, tr.forcing.ta, grid, effort, robot.joint_names)
        if isinstance(o, DivergenceError)
        else o
        for o, tr in zip(outcomes, trials, strict=True)
    ]


def simulate_trial(
    robot: RobotModel,
    trajectory: Trajectory,
    *,
    t: FloatArray,
    kp: ArrayLike,
    kd: ArrayLike,
    feedforward: ArrayLike | None = None,
    disturbance: Disturbance | None = None,
    initial_state: tuple[ArrayLike, ArrayLike] | None = None,
    integrator: Integrator | None = None,
    torque_limit: ArrayLike | None = None,
    measurement_noise: tuple[ArrayLike, ArrayLike] | None = None,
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
        disturbance: Ta(t); default none.
        initial_state: (q0, dq0), each (nv,); default on the trajectory (qd(0), qd'(0)).
        integrator: settings; default
            :func:`~pd_ilc.sim.integrators.default_integrator` () (Rodas4P2 in C++).
        torque_limit: (nv,) symmetric saturation of the applied torque [N m], e.g. the
            URDF's ``robot.effort_limit``; default none.
        measurement_noise: (q_noise, dq_noise), each (n_steps, nv) [rad, rad/s], added to
            what the controller measures (linearly interpolated between samples); the
            recorded errors ``e``, ``de`` stay the true ones.

    Returns:
        The recorded trial.

    Raises:
        ShapeError, NonFiniteError, ConfigError: bad input (the message names it).
        DivergenceError: the state left the sane range (``cause="control"``) or the
            integrator could not meet its tolerance (``cause="integrator"``).
    """
    check_arguments(robot=robot, trajectory=trajectory)
    grid = check_grid(t)
    prepared = prepare_trial(
        robot,
        trajectory,
        grid,
        kp=kp,
        kd=kd,
        feedforward=feedforward,
        disturbance=disturbance,
        initial_state=initial_state,
        torque_limit=torque_limit,
        measurement_noise=measurement_noise,
    )
    outcome = run_prepared(robot, grid, [prepared], integrator)[0]
    if isinstance(outcome, DivergenceError):
        raise outcome
    return outcome


# -- the machinery shared by single and batched trials (pd_ilc.sim.batch uses it) ----------
