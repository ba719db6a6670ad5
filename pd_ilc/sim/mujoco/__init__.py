"""A second, independent engine: the robot's URDF compiled into MuJoCo (:class:`MujocoPlant`).

The URDF file behind a :class:`~pd_ilc.model.robot.RobotModel` is compiled into MuJoCo
(the optional extra ``pd-ilc[mujoco]``, the official ``mujoco`` package) as the same rigid
bodies pd-ilc's simulator steps, checked against Pinocchio at compile time, and stepped by
MuJoCo's integrator under pd-ilc's closed loop:

- :mod:`~pd_ilc.sim.mujoco.urdf`: :func:`mujoco_urdf`, the URDF as MuJoCo compiles it
  (no visuals, collisions, ``<dynamics>`` or ``<mimic>``; locked joints made fixed).
- :mod:`~pd_ilc.sim.mujoco.model`: :func:`compile_robot`, the compiled model
  (:class:`CompiledRobot`, contacts, limits and constraints off, Pinocchio's gravity), its
  joints mapped by name, its inverse dynamics checked against Pinocchio's RNEA.
- :mod:`~pd_ilc.sim.mujoco.plant`: :class:`MujocoPlant`, prepared trials stepped in MuJoCo
  (a :class:`~pd_ilc.sim.plant.Plant`).

``import pd_ilc`` does not import mujoco: it is imported when a plant is compiled or run.
"""

from .model import CompiledRobot, compile_robot, import_mujoco
from .plant import DEFAULT_SUBSTEPS, INTEGRATORS, MujocoPlant
from .urdf import mujoco_urdf

__all__ = [
    "DEFAULT_SUBSTEPS",
    "INTEGRATORS",
    "CompiledRobot",
    "MujocoPlant",
    "compile_robot",
    "import_mujoco",
    "mujoco_urdf",
]
