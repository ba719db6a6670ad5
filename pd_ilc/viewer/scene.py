"""Watch the learning in a browser: a history played in meshcat, live or as standalone HTML.

The scene shows the arm following the actual motion of one trial (or of every trial, one
after another), a translucent "ghost" of the arm on the desired motion, and the
end-effector path of the desired motion and of each trial as lines coloured by trial
(the same viridis scale as :mod:`pd_ilc.plots.figures`). The motion is a meshcat animation, so the
browser plays it in real time (``speed`` scales it) with no Python loop behind it, and the
same scene exports as one self-contained HTML page (:func:`export_html`) that plays from
``file://`` with no server and no network.

The meshcat server is owned by :class:`MeshcatServer`, never by ``meshcat.Visualizer()``
itself: that one keeps the server's output in pipes nobody reads (it freezes after about
64 KB of tracebacks), listens on every interface and outlives its parent. Ours writes to a
log file, binds its web and ZeroMQ ports to 127.0.0.1 only, stops when its owner's context
ends, and stops by itself if its parent process dies.

Meshes: Collada (``.dae``) files are loaded with meshcat's own ``DaeMeshGeometry`` (one
geometry per file, placed by Pinocchio), which draws the example-robot-data arms right;
Pinocchio's default Collada loading places the UR5's links apart. STL and OBJ files use
meshcat's ``from_file`` loaders.

meshcat is imported in this module only, and only inside the functions that need it.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .._validation import FloatArray, frozen, positive_float
from ..errors import ConfigError, RobotModelError, ViewerError
from ..ilc.history import History
from ..model.robot import RobotModel, load_robot

#: Loopback address every server port binds to.
LOOPBACK = "127.0.0.1"

# viridis anchors (matplotlib's, sampled at 0, 1/16, ..., 1): trials are coloured
# like the curves of pd_ilc.plots.figures, without importing matplotlib here.
_VIRIDIS = np.array(
    [
        [0.267, 0.005, 0.329],
        [0.282, 0.095, 0.417],
        [0.279, 0.175, 0.483],
        [0.259, 0.252, 0.525],
        [0.230, 0.322, 0.546],
        [0.199, 0.388, 0.555],
        [0.173, 0.449, 0.558],
        [0.149, 0.508, 0.557],
        [0.128, 0.567, 0.551],
        [0.121, 0.626, 0.533],
        [0.158, 0.684, 0.502],
        [0.246, 0.739, 0.452],
        [0.369, 0.789, 0.383],
        [0.516, 0.831, 0.294],
        [0.678, 0.864, 0.190],
        [0.846, 0.887, 0.100],
        [0.993, 0.906, 0.144],
    ]
)
_DESIRED_COLOUR = (0.85, 0.1, 0.1)
_GHOST_COLOUR = (0.2, 0.75, 0.3)
_MESH_LOADERS = {".dae": "DaeMeshGeometry", ".stl": "StlMeshGeometry", ".obj": "ObjMeshGeometry"}
# three.js cylinders run along y; URDF/coal cylinders along z: rotate +90 deg about x.
_Y_TO_Z = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)


def _meshcat() -> Any:
    """Import meshcat (and the submodules used here), silencing pyzmq's DeprecationWarning.

    meshcat 0.3.2 imports ``zmq.eventloop.ioloop``, deprecated since pyzmq 17.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, message=".*zmq.*")
        import meshcat
        import meshcat.animation
        import meshcat.geometry
        import meshcat.servers.zmqserver
    return meshcat


# -- robot geometry ---------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class VisualRobot:
    """A robot's kinematics and visual geometry, as the viewer draws it.

    Attributes:
        robot: the controlled robot (its joint coordinates are what histories record).
        visual_model: Pinocchio visual geometry of the whole URDF (``robot.full_model``
            when joints are locked, else ``robot.model``).
        ee_frame: the frame whose path is drawn; default the last body frame.
    """

    robot: RobotModel
    visual_model: pin.GeometryModel
    ee_frame: str = ""
    model: pin.Model = field(init=False, repr=False)
    data: pin.Data = field(init=False, repr=False)
    visual_data: pin.GeometryData = field(init=False, repr=False)

    def __post_init__(self) -> None:
        model = self.robot.full_model if self.robot.full_model is not None else self.robot.model
        object.__setattr__(self, "model", model)
        if not self.ee_frame:
            bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
            object.__setattr__(self, "ee_frame", bodies[-1] if bodies else model.frames[-1].name)
        if not model.existFrame(self.ee_frame):
            names = [f.name for f in model.frames]
            raise ConfigError(
                f"end-effector frame {self.ee_frame!r} is not in robot {self.source}; "
                f"frames are {names}",
                name="ee_frame",
                value=self.ee_frame,
            )
        object.__setattr__(self, "data", model.createData())
        object.__setattr__(self, "visual_data", pin.GeometryData(self.visual_model))

    @property
    def source(self) -> str:
        """Where the robot came from."""
        return self.robot.source

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the controlled joints, in the order of the joint coordinates."""
        return self.robot.joint_names

    def configuration(self, theta: FloatArray) -> FloatArray:
        """Configuration (nq of the whole URDF,) of joint coordinates theta (nv,)."""
        return self.robot.full_configuration(np.asarray(theta, dtype=np.float64))

    def placements(self, theta: FloatArray) -> tuple[list[FloatArray], FloatArray]:
        """World poses of the visual geometries, and the end-effector position.

        Args:
            theta: (nv,) joint coordinates [rad or m].

        Returns:
            One (4, 4) homogeneous pose per visual geometry object (without mesh scale),
            and the (3,) end-effector position [m].
        """
        q = self.configuration(theta)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        pin.updateGeometryPlacements(self.model, self.data, self.visual_model, self.visual_data)
        poses = [np.array(m.homogeneous) for m in self.visual_data.oMg]
        ee = np.array(self.data.oMf[self.model.getFrameId(self.ee_frame)].translation)
        return poses, ee

    def end_effector_path(self, theta: FloatArray) -> FloatArray:
        """End-effector positions along a motion.

        Args:
            theta: (n_steps, nv) joint coordinates.

        Returns:
            (n_steps, 3) positions [m].
        """
        frame_id = self.model.getFrameId(self.ee_frame)
        out = np.empty((len(theta), 3))
        for k, row in enumerate(np.asarray(theta, dtype=np.float64)):
            pin.framesForwardKinematics(self.model, self.data, self.configuration(row))
            out[k] = self.data.oMf[frame_id].translation
        return out


def load_visual_robot(
    source: str | Path | RobotModel,
    *,
    joints: Sequence[str] | None = None,
    ee_frame: str = "",
) -> VisualRobot:
    """Load a robot's kinematics and visual geometry for the viewer.

    Args:
        source: a :class:`~pd_ilc.model.robot.RobotModel`, or what
            :func:`~pd_ilc.model.robot.load_robot` takes: a bundled name (``"paper"``), a URDF
            path (``package://`` meshes are looked up above it) or an example-robot-data
            name (``"ur5"``, ``"panda"``). A RobotModel built by hand from a Pinocchio model
            (no ``urdf_path``) is drawn from the URDF its ``source`` names.
        joints: the controlled joints (the others are drawn locked at 0); default all.
        ee_frame: the frame whose path is drawn; default the last body frame.

    Raises:
        RobotFileNotFoundError: the source is neither a file nor a known robot name.
        RobotModelError: Pinocchio cannot read the file's geometry.
    """
    robot = source if isinstance(source, RobotModel) else load_robot(source, joints=joints)
    urdf, dirs = robot.urdf_path, robot.package_dirs
    if urdf is None:
        try:
            described = load_robot(robot.source)
        except RobotModelError as exc:
            raise RobotModelError(
                f"robot {robot.name!r} has no URDF to draw (urdf_path is None and its source "
                f"{robot.source!r} names none); load it with pd_ilc.load_robot(...)",
                source=robot.source,
            ) from exc
        urdf, dirs = described.urdf_path, described.package_dirs
    model = robot.full_model if robot.full_model is not None else robot.model
    try:
        visual = pin.buildGeomFromUrdf(
            model, str(urdf), pin.GeometryType.VISUAL, package_dirs=list(dirs)
        )
    except (ValueError, RuntimeError) as exc:
        raise RobotModelError(
            f"Pinocchio cannot build the visual model of {urdf}: {exc}", source=robot.source
        ) from exc
    return VisualRobot(robot=robot, visual_model=visual, ee_frame=ee_frame)


def robot_for_history(history: History, *, ee_frame: str = "") -> VisualRobot:
    """The robot a history was recorded on, from its metadata, ready to draw.

    Raises:
        ConfigError: the history does not record its robot.
    """
    return load_visual_robot(
        history_robot_source(history), joints=list(history.joint_names), ee_frame=ee_frame
    )


# -- playback options -------------------------------------------------------------------
@dataclass(frozen=True)
class PlaybackOptions:
    """How a history is played.

    Attributes:
        trial: the trial whose motion the arm follows; ``None`` plays every trial one
            after another.
        speed: playback speed; 1 is real time, 2 twice as fast.
        fps: animation frames per second of playback [1/s].
        ghost_opacity: opacity of the desired-motion ghost in (0, 1]; 0 hides it.
        paths: draw the end-effector paths.
        loop: repeat the animation (else it plays once and stops on the last frame).
        path_points: at most this many points per path line.
    """

    trial: int | None = None
    speed: float = 1.0
    fps: float = 30.0
    ghost_opacity: float = 0.3
    paths: bool = True
    loop: bool = True
    path_points: int = 1500

    def __post_init__(self) -> None:
        positive_float(self.speed, "speed")
        positive_float(self.fps, "fps")
        if self.trial is not None and (int(self.trial) != self.trial or self.trial < 0):
            raise ConfigError(
                f"trial must be a trial index >= 0 or None (all trials), got {self.trial!r}",
                name="trial",
                value=self.trial,
            )
        if not 0.0 <= float(self.ghost_opacity) <= 1.0:
            raise ConfigError(
                f"ghost_opacity must be in [0, 1] (0 hides the ghost), got {self.ghost_opacity!r}",
                name="ghost_opacity",
                value=self.ghost_opacity,
            )
        if int(self.path_points) < 2:
            raise ConfigError(
                f"path_points must be at least 2, got {self.path_points!r}",
                name="path_points",
                value=self.path_points,
            )

    def trials(self, n_trials: int) -> list[int]:
        """The trials played, in order."""
        if self.trial is None:
            return list(range(n_trials))
        if self.trial >= n_trials:
            raise ConfigError(
                f"trial {self.trial} does not exist; the history has trials 0..{n_trials - 1}",
                name="trial",
                value=self.trial,
            )
        return [int(self.trial)]


@dataclass(frozen=True)
class Playback:
    """The sampled motion of a playback (what the animation shows), all time-major.

    Attributes:
        frame_time: (n_frames,) playback time of each frame [s] (wall clock at speed).
        history_time: (n_frames,) the history time shown by each frame [s].
        trial: (n_frames,) the trial shown by each frame.
        theta: (n_frames, nv) actual joint coordinates shown.
        theta_desired: (n_frames, nv) desired joint coordinates shown (the ghost).
        fps: frames per second [1/s].
    """

    frame_time: FloatArray
    history_time: FloatArray
    trial: np.ndarray
    theta: FloatArray
    theta_desired: FloatArray
    fps: float

    @property
    def n_frames(self) -> int:
        """Number of animation frames."""
        return int(self.frame_time.size)

    @property
    def duration(self) -> float:
        """Playback duration [s]."""
        return float(self.frame_time[-1])


def sample_playback(history: History, options: PlaybackOptions | None = None) -> Playback:
    """Resample a history on the animation's frames (linear interpolation in time).

    Each played trial lasts ``duration / speed`` seconds of playback; frame k of a trial
    shows history time ``min(k * speed / fps, duration)``, so the last frame of a trial is
    its final sample.

    Args:
        history: the run.
        options: which trials and how fast; default :class:`PlaybackOptions` ().

    Returns:
        The sampled motion.
    """
    opts = options if options is not None else PlaybackOptions()
    t = history.t
    duration = float(t[-1] - t[0])
    per_trial = max(int(np.ceil(duration / opts.speed * opts.fps - 1e-9)), 1) + 1
    local = np.minimum(np.arange(per_trial) * opts.speed / opts.fps, duration) + t[0]
    times, trials, theta, theta_d = [], [], [], []
    for j in opts.trials(history.n_trials):
        q = history.trials[j].result.q
        times.append(local)
        trials.append(np.full(per_trial, j))
        theta.append(_interp_rows(local, t, q))
        theta_d.append(_interp_rows(local, t, history.qd))
    n = per_trial * len(trials)
    return Playback(
        frame_time=frozen(np.arange(n) / opts.fps),
        history_time=frozen(np.concatenate(times)),
        trial=np.concatenate(trials),
        theta=frozen(np.concatenate(theta)),
        theta_desired=frozen(np.concatenate(theta_d)),
        fps=float(opts.fps),
    )


def _interp_rows(x: FloatArray, xp: FloatArray, fp: FloatArray) -> FloatArray:
    return np.stack([np.interp(x, xp, fp[:, i]) for i in range(fp.shape[1])], axis=1)


def trial_colour(j: int, n_trials: int) -> tuple[float, float, float]:
    """The colour (r, g, b in [0, 1]) of trial j among n_trials (viridis, as the plots)."""
    x = 0.0 if n_trials <= 1 else 0.9 * j / (n_trials - 1)
    pos = x * (len(_VIRIDIS) - 1)
    i = min(int(pos), len(_VIRIDIS) - 2)
    rgb = _VIRIDIS[i] + (pos - i) * (_VIRIDIS[i + 1] - _VIRIDIS[i])
    return float(rgb[0]), float(rgb[1]), float(rgb[2])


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


def _geometry_object(gobj: pin.GeometryObject) -> tuple[Any, FloatArray] | None:
    """The meshcat geometry of a Pinocchio geometry object, and its intrinsic (4, 4) transform."""
    mg = _meshcat().geometry

    scale = np.diag([*np.asarray(gobj.meshScale, dtype=float), 1.0])
    geom = gobj.geometry
    kind = type(geom).__name__
    path = Path(gobj.meshPath) if gobj.meshPath else None
    if kind == "Box":
        return mg.Box(list(2.0 * np.asarray(geom.halfSide))), scale
    if kind == "Sphere":
        return mg.Sphere(float(geom.radius)), scale
    if kind in ("Cylinder", "Capsule"):
        length = 2.0 * float(geom.halfLength) + (2.0 * geom.radius if kind == "Capsule" else 0.0)
        return mg.Cylinder(length, float(geom.radius)), scale @ _Y_TO_Z
    if path is not None and path.suffix.lower() in _MESH_LOADERS and path.is_file():
        loader = getattr(mg, _MESH_LOADERS[path.suffix.lower()])
        return loader.from_file(str(path)), scale
    return None


def _material(rgba: Sequence[float], opacity: float | None = None) -> Any:
    mg = _meshcat().geometry

    alpha = float(rgba[3]) if opacity is None else opacity
    return mg.MeshPhongMaterial(
        color=_hex(rgba), transparent=alpha < 1.0, opacity=alpha, reflectivity=0.3
    )


def _camera_position(points: FloatArray) -> FloatArray:
    """A camera position [m] that sees the end-effector points, looking at the origin.

    A motion in a vertical plane (the paper's arm) is seen along the plane's normal,
    slightly from above; any other motion obliquely from the front, right and above.
    """
    radius = max(float(np.max(np.linalg.norm(points, axis=1))) if len(points) else 1.0, 0.3)
    direction = np.array([1.0, -1.2, 0.8])
    spread = points - points.mean(axis=0)
    _, s, vt = np.linalg.svd(spread, full_matrices=False)
    planar = s[0] > 0 and s[1] > 0.2 * s[0] and s[-1] < 1e-3 * s[0]
    if planar and abs(vt[-1][2]) < 0.3:
        normal = vt[-1] * (-1.0 if vt[-1][1] > 0 else 1.0)
        direction = normal + np.array([0.15, 0.0, 0.25])
    return 2.0 * radius * direction / np.linalg.norm(direction)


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
    ma = _meshcat().animation
    mg = _meshcat().geometry

    opts = options if options is not None else PlaybackOptions()
    if robot is None:
        robot = robot_for_history(history)
    if robot.model.nv != history.nv or robot.joint_names != tuple(history.joint_names):
        raise ConfigError(
            f"robot {robot.source} has joints {list(robot.joint_names)}, but the history was "
            f"recorded with {list(history.joint_names)}; pass the robot the history ran on",
            name="robot",
            value=robot.source,
        )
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
            made = _geometry_object(gobj)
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
        scene[name].set_transform(series[0])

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


def history_robot_source(history: History) -> str:
    """The robot source recorded in a history's metadata.

    Raises:
        ConfigError: the history does not record its robot.
    """
    try:
        return str(history.metadata["robot"]["source"])
    except (KeyError, TypeError) as exc:
        raise ConfigError(
            f"history {history.name!r} does not record its robot (metadata['robot']"
            "['source']); pass robot=load_visual_robot(...) explicitly",
            name="history",
            value=history.name,
        ) from exc


# -- the server -------------------------------------------------------------------------
class MeshcatServer:
    """A meshcat server process owned by the caller, bound to 127.0.0.1 only.

    Use it as a context manager; the process stops when the block ends (and by itself if
    this process dies). Its output goes to ``log_path``.

    Example:
        >>> with MeshcatServer() as server:  # doctest: +SKIP
        ...     vis = server.visualizer()
        ...     print(server.web_url)
    """

    def __init__(self, log_path: str | Path | None = None, *, startup_timeout: float = 30.0):
        """Prepare (not start) a server.

        Args:
            log_path: file for the server's output; default a temporary file.
            startup_timeout: how long to wait for the server to report its ports [s].
        """
        self.startup_timeout = positive_float(startup_timeout, "startup_timeout")
        self._log_given = log_path is not None
        self.log_path = Path(log_path) if log_path is not None else None
        self.process: subprocess.Popen[bytes] | None = None
        self.zmq_url = ""
        self.web_url = ""
        self._visualizers: list[Any] = []

    # context manager
    def __enter__(self) -> MeshcatServer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def pid(self) -> int:
        """Process id of the server."""
        if self.process is None:
            raise ViewerError("the meshcat server is not running; call start() first")
        return int(self.process.pid)

    def start(self) -> MeshcatServer:
        """Start the server and wait until it reports its URLs.

        Raises:
            ViewerError: the server exited or did not report its URLs in time (the message
                holds the end of its log).
        """
        if self.process is not None:
            raise ViewerError("this meshcat server is already running")
        if self.log_path is None:
            fd, name = tempfile.mkstemp(prefix="pd_ilc_meshcat_", suffix=".log")
            os.close(fd)
            self.log_path = Path(name)
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        cmd = [
            sys.executable,
            "-m",
            "pd_ilc.viewer.scene",
            "--serve",
            "--parent-pid",
            str(os.getpid()),
        ]
        with open(self.log_path, "wb") as log:
            self.process = subprocess.Popen(
                cmd,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,  # Ctrl-C in a terminal reaches us, not the server
            )
        deadline = time.monotonic() + self.startup_timeout
        while time.monotonic() < deadline:
            text = self.log_path.read_text(encoding="utf-8", errors="replace")
            urls = dict(
                line.split("=", 1)
                for line in text.splitlines()
                if line.startswith(("zmq_url=", "web_url="))
            )
            if "zmq_url" in urls and "web_url" in urls:
                self.zmq_url, self.web_url = urls["zmq_url"], urls["web_url"]
                return self
            if self.process.poll() is not None:
                break
            time.sleep(0.05)
        tail = self.log_path.read_text(encoding="utf-8", errors="replace")[-2000:]
        self.stop()
        raise ViewerError(
            f"the meshcat server did not start within {self.startup_timeout:g} s; its log "
            f"{self.log_path} ends with:\n{tail}"
        )

    def visualizer(self) -> Any:
        """A ``meshcat.Visualizer`` connected to this server.

        Its window is built here rather than by ``meshcat.Visualizer(zmq_url=...)``, which
        prints a banner and leaks the first of the two ZeroMQ sockets it opens.
        """
        meshcat = _meshcat()
        if self.process is None or self.process.poll() is not None:
            raise ViewerError("the meshcat server is not running; start it first")
        window = meshcat.visualizer.ViewerWindow.__new__(meshcat.visualizer.ViewerWindow)
        window.server_proc = None
        window.zmq_url = self.zmq_url
        window.web_url = self.web_url
        window.connect_zmq()
        vis = meshcat.Visualizer(window=window)
        self._visualizers.append(vis)
        return vis

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the server (SIGTERM, then SIGKILL after ``timeout`` [s]) and close sockets."""
        for vis in self._visualizers:
            with contextlib.suppress(Exception):
                vis.window.zmq_socket.close(linger=0)
        self._visualizers.clear()
        proc, self.process = self.process, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout)


def _serve(argv: Sequence[str] | None = None) -> int:
    """Run a meshcat server bound to 127.0.0.1 (the child process of MeshcatServer)."""
    import tornado.ioloop

    zmqserver = _meshcat().servers.zmqserver

    parser = argparse.ArgumentParser(prog="python -m pd_ilc.viewer.scene")
    parser.add_argument("--serve", action="store_true", required=True)
    parser.add_argument("--parent-pid", type=int, default=0)
    args = parser.parse_args(argv)

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):  # type: ignore[name-defined]
        """meshcat's bridge, with its web port bound to 127.0.0.1 (meshcat binds all)."""

        def make_app(self) -> Any:
            app = super().make_app()
            listen = app.listen

            def listen_loopback(port: int, **kwargs: Any) -> Any:
                return listen(port, address=LOOPBACK, **kwargs)

            app.listen = listen_loopback
            return app

    bridge = LoopbackBridge(host=LOOPBACK)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    loop = tornado.ioloop.IOLoop.current()

    def stop(*_: object) -> None:
        loop.add_callback_from_signal(loop.stop)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    if args.parent_pid:

        def check_parent() -> None:
            if os.getppid() != args.parent_pid:
                print("parent process gone; stopping", flush=True)
                loop.stop()

        tornado.ioloop.PeriodicCallback(check_parent, 500).start()
    bridge.run()
    print("stopped", flush=True)
    return 0


# -- high level -------------------------------------------------------------------------
@contextlib.contextmanager
def serve_history(
    history: History,
    robot: VisualRobot | None = None,
    options: PlaybackOptions | None = None,
    *,
    log_path: str | Path | None = None,
) -> Iterator[tuple[MeshcatServer, SceneInfo]]:
    """Serve a history live: start a server, draw the history, yield, stop the server.

    Yields:
        The server (``server.web_url`` is the page to open) and what was drawn.
    """
    with MeshcatServer(log_path) as server:
        vis = server.visualizer()
        info = show_history(vis, history, robot, options)
        yield server, info


def scene_html(
    history: History | None,
    robot: VisualRobot | None = None,
    options: PlaybackOptions | None = None,
) -> str:
    """The standalone HTML page of a history (``None``: the same page with an empty scene).

    The page holds meshcat's JavaScript and the whole scene and animation inline; it plays
    from ``file://`` with no server and no network.
    """
    with MeshcatServer() as server:
        vis = server.visualizer()
        if history is not None:
            show_history(vis, history, robot, options)
        return str(vis.static_html())


def export_html(
    history: History,
    out: str | Path,
    robot: VisualRobot | None = None,
    options: PlaybackOptions | None = None,
) -> Path:
    """Write the standalone HTML page of a history (see :func:`scene_html`); return its path."""
    path = Path(out)
    if path.suffix.lower() not in (".html", ".htm"):
        raise ConfigError(
            f"the HTML export must be written to a .html file, got {str(path)!r}",
            name="out",
            value=str(path),
        )
    html = scene_html(history, robot, options)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html, encoding="utf-8")
    return path


if __name__ == "__main__":
    raise SystemExit(_serve())
