"""Draw a history in a meshcat visualizer: the arm, its ghost, the paths, the animation.

The scene shows the arm following the actual motion of one trial (or of every trial, one
after another), a translucent "ghost" of the arm on the desired motion, and the
end-effector path of the desired motion and of each trial as lines coloured by trial
(the same viridis scale as :mod:`pd_ilc.plots`). The motion is a meshcat animation, so the
browser plays it in real time (``speed`` scales it) with no Python loop behind it; the
same scene exports as one self-contained HTML page (:mod:`pd_ilc.viewer.html`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from .._validation import FloatArray, frozen
from ..errors import ConfigError
from ..ilc.history import History
from ._meshcat import import_meshcat
from .playback import Playback, PlaybackOptions, sample_playback, trial_colour
from .robot import VisualRobot, meshcat_geometry, robot_for_history

_DESIRED_COLOUR = (0.85, 0.1, 0.1)
_GHOST_COLOUR = (0.2, 0.75, 0.3)


def _hex(rgb: Sequence[float]) -> int:
    r, g, b = (round(255 * float(np.clip(c, 0.0, 1.0))) for c in rgb[:3])
    return int(r * 65536 + g * 256 + b)


# -- the scene --------------------------------------------------------------------------
@dataclass(frozen=True)
class SceneInfo:
    """What :func:`show_history` put in the scene.

    Attributes:
        root: the meshcat path of the scene (``"/pd_ilc"``).
        playback: the sampled motion of the animation.
        geometry_nodes: meshcat paths of the animated geometry nodes of the arm.
        skipped: names of visual geometries that could not be drawn.
        camera_position: world position of the camera [m].
    """

    root: str
    playback: Playback
    geometry_nodes: tuple[str, ...]
    skipped: tuple[str, ...]
    camera_position: FloatArray


def _material(rgba: Sequence[float], opacity: float | None = None) -> Any:
    mg = import_meshcat().geometry

    alpha = float(rgba[3]) if opacity is None else opacity
    return mg.MeshPhongMaterial(
        color=_hex(rgba), transparent=alpha < 1.0, opacity=alpha, reflectivity=0.3
    )


def view_direction(points: FloatArray) -> FloatArray:
    """Unit direction [world] from which to look at a motion of the end-effector points.

    A motion in a vertical plane (the paper's arm) is seen along the plane's normal,
    slightly from above; any other motion obliquely from the front, right and above.
    """
    direction = np.array([1.0, -1.2, 0.8])
    spread = points - points.mean(axis=0)
    _, s, vt = np.linalg.svd(spread, full_matrices=False)
    planar = s[0] > 0 and s[1] > 0.2 * s[0] and s[-1] < 1e-3 * s[0]
    if planar and abs(vt[-1][2]) < 0.3:
        normal = vt[-1] * (-1.0 if vt[-1][1] > 0 else 1.0)
        direction = normal + np.array([0.15, 0.0, 0.25])
    return np.asarray(direction / np.linalg.norm(direction), dtype=np.float64)


def _camera_position(points: FloatArray) -> FloatArray:
    """A camera position [m] that sees the end-effector points, looking at the origin.

    From :func:`view_direction`, at twice the points' largest distance to the origin.
    """
    radius = max(float(np.max(np.linalg.norm(points, axis=1))) if len(points) else 1.0, 0.3)
    return 2.0 * radius * view_direction(points)


def check_robot(robot: VisualRobot, history: History) -> None:
    """Refuse a robot the history was not recorded on.

    Raises:
        ConfigError: the robot's joints differ from the history's.
    """
    if robot.robot.nv != history.nv or robot.joint_names != tuple(history.joint_names):
        raise ConfigError(
            f"robot {robot.source} has joints {list(robot.joint_names)}, but the history was "
            f"recorded with {list(history.joint_names)}; pass the robot the history ran on",
            name="robot",
            value=robot.source,
        )


def show_history(
    vis: Any,
    history: History,
    robot: VisualRobot | None = None,
    options: PlaybackOptions | None = None,
    *,
    root: str = "pd_ilc",
) -> SceneInfo:
    """Draw a history in a meshcat visualizer and start its animation.

    Args:
        vis: a ``meshcat.Visualizer`` (e.g. :meth:`MeshcatServer.visualizer`).
        history: the run; its ``metadata["robot"]["source"]`` names the robot unless
            ``robot`` is given.
        robot: the robot to draw; default :func:`load_visual_robot` of the history's source.
        options: which trials, speed, ghost, paths.
        root: the scene path under which everything is drawn.

    Returns:
        What was drawn, and the sampled motion.

    Raises:
        ConfigError: the robot does not match the history's joints, or bad options.
    """
    ma = import_meshcat().animation
    mg = import_meshcat().geometry

    opts = options if options is not None else PlaybackOptions()
    if robot is None:
        robot = robot_for_history(history)
    check_robot(robot, history)
    playback = sample_playback(history, opts)
    scene = vis[root]
    scene.delete()

    arms: list[tuple[str, FloatArray, float | None]] = [("arm", playback.theta, None)]
    if opts.ghost_opacity > 0:
        arms.append(("ghost", playback.theta_desired, opts.ghost_opacity))
    skipped: list[str] = []
    nodes: list[tuple[str, int]] = []
    for arm, _, opacity in arms:
        for g, gobj in enumerate(robot.visual_model.geometryObjects):
            made = meshcat_geometry(gobj)
            if made is None:
                if arm == "arm":
                    skipped.append(str(gobj.name))
                continue
            geometry, intrinsic = made
            rgba = list(gobj.meshColor) if opacity is None else [*_GHOST_COLOUR, 1.0]
            node = scene[arm][f"{g:02d}_{gobj.name}"]
            node["shape"].set_object(geometry, _material(rgba, opacity))
            node["shape"].set_transform(intrinsic)
            nodes.append((f"{arm}/{g:02d}_{gobj.name}", g))

    # Poses of every frame, then one animation clip per geometry node.
    poses: dict[str, list[list[FloatArray]]] = {"arm": [], "ghost": []}
    for arm, theta, _ in arms:
        for row in theta:
            poses[arm].append(robot.placements(row)[0])
    anim = ma.Animation(default_framerate=playback.fps)
    frames = list(range(playback.n_frames))
    for name, g in nodes:
        arm = name.split("/", 1)[0]
        node_path = scene[name].path
        series = [p[g] for p in poses[arm]]
        if all(np.allclose(s, series[0]) for s in series):
            scene[name].set_transform(series[0])
            continue
        positions = [list(map(float, s[:3, 3])) for s in series]
        quats = [_js_quaternion(s[:3, :3]) for s in series]
        anim.clips[node_path] = ma.AnimationClip(
            tracks={
                "position": ma.AnimationTrack("position", "vector3", list(frames), positions),
                "quaternion": ma.AnimationTrack("quaternion", "quaternion", list(frames), quats),
            },
            fps=playback.fps,
        )
        # At rest the node holds the pose the animation ends on: meshcat replays a stored
        # scene (static page, late browser) animation first, so a transform that arrives
        # after a short animation has ended would otherwise leave the link behind.
        scene[name].set_transform(series[-1])

    all_points = [robot.end_effector_path(history.qd)]
    if opts.paths:
        stride = max(1, int(np.ceil(len(history.t) / opts.path_points)))
        desired = robot.end_effector_path(history.qd[::stride])
        scene["paths"]["desired"].set_object(
            mg.Line(
                mg.PointsGeometry(desired.T),
                mg.LineBasicMaterial(color=_hex(_DESIRED_COLOUR), linewidth=3),
            )
        )
        for j in opts.trials(history.n_trials):
            path = robot.end_effector_path(history.trials[j].result.q[::stride])
            all_points.append(path)
            scene["paths"][f"trial_{j:02d}"].set_object(
                mg.Line(
                    mg.PointsGeometry(path.T),
                    mg.LineBasicMaterial(color=_hex(trial_colour(j, history.n_trials))),
                )
            )
    camera = _camera_position(np.concatenate(all_points))
    # The camera frame is y-up: world (x, y, z) is (x, z, -y) there.
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(camera[0]), float(camera[2]), float(-camera[1])]
    )
    if anim.clips:
        vis.set_animation(anim, play=True, repetitions=1_000_000 if opts.loop else 1)
    return SceneInfo(
        root="/meshcat/" + root,
        playback=playback,
        geometry_nodes=tuple(n for n, _ in nodes),
        skipped=tuple(skipped),
        camera_position=frozen(camera),
    )


def _js_quaternion(rotation: FloatArray) -> list[float]:
    """three.js quaternion order (x, y, z, w) of a rotation matrix."""
    quat = pin.Quaternion(np.asarray(rotation))
    quat.normalize()
    return [float(quat.x), float(quat.y), float(quat.z), float(quat.w)]
