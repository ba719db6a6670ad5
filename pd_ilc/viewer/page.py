"""The learning page: the meshcat scene beside the errors, one self-contained HTML file.

The page shows the arm following one trial (its translucent ghost on the desired motion,
the end-effector paths coloured by trial) beside two plots: max |e| per trial (log scale)
and the shown trial's |e_i|(t) per joint with a cursor at the animation's time. A trial
picker, play/pause, speed and "next trial at the end" are inside the page; a heads-up line
shows trial, beta, max |e| and time. It plays from ``file://`` with no network and no
server: the page holds meshcat's viewer bundle, the scene as meshcat commands, and the
sampled poses; its own script (:mod:`._page_assets`) drives the arm. The page exposes its
state as ``window.pdIlc`` (``trial``, ``time``, ``playing``, ``speed``, ...).

Lean: meshes travel once, as binary triangles (:func:`.robot.compact_geometry`); the ghost
is built in the page from the arm's own geometry objects (shared, not copied).
"""

from __future__ import annotations

import base64
import html
import itertools
import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import FloatArray
from ..ilc.history import History
from ._meshcat import import_meshcat, pack_command, viewer_javascript
from ._page_assets import page_asset
from .playback import PlaybackOptions, trial_colour
from .robot import VisualRobot, compact_geometry, geometry_corners, robot_for_history
from .scene import (
    _DESIRED_COLOUR,
    _GHOST_COLOUR,
    _hex,
    _js_quaternion,
    _material,
    check_robot,
    view_direction,
)

#: meshcat's default camera: vertical field of view [deg].
_FOV_DEG = 75.0
#: at most this many points per error curve in the page.
_ERROR_POINTS = 600


class _RecordingWindow:
    """A meshcat window that keeps the commands instead of sending them to a server."""

    def __init__(self) -> None:
        self.commands: list[bytes] = []

    def send(self, command: Any) -> None:
        self.commands.append(pack_command(command))


@dataclass(frozen=True)
class PageInfo:
    """What :func:`learning_page` put in the page.

    Attributes:
        nodes: meshcat paths of the arm's geometry nodes (the ghost's are ``.../ghost/...``).
        skipped: names of visual geometries that could not be drawn.
        centre: world point [m] the camera looks at (the workspace's centre).
        camera_offset: camera position relative to ``centre`` [m] (world frame).
        n_frames: pose samples per trial.
    """

    nodes: tuple[str, ...]
    skipped: tuple[str, ...]
    centre: FloatArray
    camera_offset: FloatArray
    n_frames: int


def _b64(array: np.ndarray, dtype: str = "<f4") -> str:
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")


def _pose_rows(poses: list[FloatArray]) -> FloatArray:
    """(n_nodes, 7) positions and three.js quaternions (x, y, z, w) of (4, 4) poses."""
    return np.array([[*pose[:3, 3], *_js_quaternion(pose[:3, :3])] for pose in poses])


def _peak_envelope(t: FloatArray, values: FloatArray, n_max: int) -> tuple[FloatArray, FloatArray]:
    """At most n_max points of a curve, each the max over its bin (peaks are kept)."""
    n = len(t)
    if n <= n_max:
        return t, values
    edges = np.linspace(0, n, n_max + 1).astype(int)
    tt = np.array([t[a:b].mean() for a, b in itertools.pairwise(edges)])
    vv = np.stack([values[a:b].max(axis=0) for a, b in itertools.pairwise(edges)])
    return tt, vv


def learning_page(
    history: History,
    robot: VisualRobot | None = None,
    options: PlaybackOptions | None = None,
) -> tuple[str, PageInfo]:
    """The learning page of a history (HTML text) and what it holds.

    Args:
        history: the run; its ``metadata["robot"]`` names the robot unless ``robot`` is given.
        robot: the robot to draw; default :func:`~.robot.robot_for_history`.
        options: ``trial`` is the trial shown first (``None``: trial 0, then each trial in
            turn), ``speed`` the initial speed, ``fps`` the pose samples per second of
            history time [1/s], ``ghost_opacity``, ``paths``, ``path_points``; ``loop``
            False stops at the end.

    Raises:
        ConfigError: the robot does not match the history's joints, or bad options.
    """
    mg = import_meshcat().geometry
    meshcat = import_meshcat()

    opts = options if options is not None else PlaybackOptions()
    first = opts.trials(history.n_trials)[0]
    if robot is None:
        robot = robot_for_history(history)
    check_robot(robot, history)
    t = history.t
    duration = float(t[-1] - t[0])
    n_frames = max(int(np.ceil(duration * opts.fps - 1e-9)), 1) + 1
    sample_t = np.linspace(t[0], t[-1], n_frames)

    window = _RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    scene = vis["pd_ilc"]
    nodes: list[tuple[str, int, list[float]]] = []
    skipped: list[str] = []
    corners: list[FloatArray] = []
    for g, gobj in enumerate(robot.visual_model.geometryObjects):
        made = compact_geometry(gobj)
        if made is None:
            skipped.append(str(gobj.name))
            continue
        geometry, intrinsic = made
        name = f"{g:02d}_{gobj.name}"
        scene["arm"][name]["shape"].set_object(geometry, _material(list(gobj.meshColor)))
        scene["arm"][name]["shape"].set_transform(intrinsic)
        nodes.append((name, g, [float(x) for x in intrinsic.T.reshape(-1)]))
        corners.append(geometry_corners(gobj))

    seen: list[FloatArray] = []  # world points of the geometries' boxes, for the camera

    def poses_of(q: FloatArray) -> FloatArray:
        """(n_frames, n_nodes, 7) poses of the nodes along a motion q (n_steps, nv)."""
        rows = []
        for row in np.stack([np.interp(sample_t, t, q[:, i]) for i in range(history.nv)], 1):
            poses = [robot.placements(row)[0][g] for _, g, _ in nodes]
            rows.append(_pose_rows(poses))
            seen.extend(c @ m[:3, :3].T + m[:3, 3] for c, m in zip(corners, poses, strict=True))
        return np.stack(rows)

    desired = poses_of(history.qd)
    trials = [poses_of(tr.result.q) for tr in history.trials]
    for (name, _, _), row in zip(nodes, trials[first][0], strict=True):
        scene["arm"][name].set_transform(_pose_matrix(row))

    # paths: desired and one per trial (the page highlights the shown trial's)
    ee_points = [robot.end_effector_path(history.qd)]
    if opts.paths:
        stride = max(1, int(np.ceil(len(t) / opts.path_points)))
        line = robot.end_effector_path(history.qd[::stride])
        scene["paths"]["desired"].set_object(
            mg.Line(
                mg.PointsGeometry(line.T),
                mg.LineBasicMaterial(color=_hex(_DESIRED_COLOUR), linewidth=3),
            )
        )
        for j, tr in enumerate(history.trials):
            path = robot.end_effector_path(tr.result.q[::stride])
            ee_points.append(path)
            scene["paths"][f"trial_{j:02d}"].set_object(
                mg.Line(
                    mg.PointsGeometry(path.T),
                    mg.LineBasicMaterial(
                        color=_hex(trial_colour(j, history.n_trials)), transparent=True
                    ),
                )
            )

    # camera: the workspace (every geometry over the desired motion and the trials) in view
    points = np.concatenate([*seen, *ee_points])
    centre, offset = frame_points(points, view_direction(np.concatenate(ee_points)))
    shift = np.eye(4)
    shift[:3, 3] = -centre  # the camera orbits the origin: bring the workspace's centre there
    for root in ("/meshcat", "/Grid", "/Axes"):
        vis[root].set_transform(shift)
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(offset[0]), float(offset[2]), float(-offset[1])]
    )

    data = _page_data(history, opts, first, n_frames, nodes, desired, trials, window.commands)
    text = _render(history, data)
    info = PageInfo(
        nodes=tuple(f"/meshcat/pd_ilc/arm/{n}" for n, _, _ in nodes),
        skipped=tuple(skipped),
        centre=centre,
        camera_offset=offset,
        n_frames=n_frames,
    )
    return text, info


def frame_points(points: FloatArray, direction: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Where a camera looking along ``-direction`` sees every point, with a margin.

    Args:
        points: (n, 3) world points [m] to keep in view.
        direction: (3,) unit vector from the points towards the camera.

    Returns:
        The point looked at (the centre of the points' box) and the camera's position
        relative to it [m], for meshcat's default camera (75 deg, any aspect >= 0.8).
    """
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    rel = points - centre
    up = np.array([0.0, 0.0, 1.0]) - direction * direction[2]
    up = up / np.linalg.norm(up) if np.linalg.norm(up) > 1e-9 else np.array([0.0, 1.0, 0.0])
    right = np.cross(direction, up)
    half = np.tan(np.radians(_FOV_DEG) / 2) * 0.8 * 0.9  # aspect >= 0.8, 10 % margin
    along = rel @ direction
    across = np.maximum(np.abs(rel @ right), np.abs(rel @ up))
    distance = max(float(np.max(along + across / half)), 0.3)
    return centre, distance * direction


def _pose_matrix(row: FloatArray) -> FloatArray:
    """(4, 4) pose of a (7,) position + (x, y, z, w) quaternion row."""
    import pinocchio as pin

    pose = np.eye(4)
    pose[:3, :3] = pin.Quaternion(row[6], row[3], row[4], row[5]).toRotationMatrix()
    pose[:3, 3] = row[:3]
    return pose


def _page_data(
    history: History,
    opts: PlaybackOptions,
    first: int,
    n_frames: int,
    nodes: list[tuple[str, int, list[float]]],
    desired: FloatArray,
    trials: list[FloatArray],
    commands: list[bytes],
) -> dict[str, Any]:
    """The JSON the page's script reads."""
    t = history.t
    err_t, _ = _peak_envelope(t, np.abs(history.trials[0].result.e), _ERROR_POINTS)
    errors = [
        _b64(_peak_envelope(t, np.abs(tr.result.e), _ERROR_POINTS)[1]) for tr in history.trials
    ]
    max_err = history.metric("max_abs_error")
    return {
        "name": history.name,
        "joints": list(history.joint_names),
        "nTrials": history.n_trials,
        "first": first,
        "advance": opts.trial is None,
        "loop": bool(opts.loop),
        "speed": float(opts.speed),
        "t0": float(t[0]),
        "duration": float(t[-1] - t[0]),
        "nFrames": n_frames,
        "beta": [float(b) for b in history.beta],
        "maxErr": [float(x) for x in max_err.max(axis=1)],
        "trialColours": [
            f"#{_hex(trial_colour(j, history.n_trials)):06x}" for j in range(history.n_trials)
        ],
        "errT": _b64(err_t - t[0]),
        "errors": errors,
        "nodes": [{"name": n, "intrinsic": m} for n, _, m in nodes],
        "ghost": {"opacity": float(opts.ghost_opacity), "colour": _hex(_GHOST_COLOUR)},
        "desired": _b64(desired),
        "poses": [_b64(p) for p in trials],
        "commands": [base64.b64encode(c).decode("ascii") for c in commands],
    }


def _render(history: History, data: dict[str, Any]) -> str:
    """The page's HTML around its data."""
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    title = html.escape(f"pd-ilc: {history.name}")
    return (
        '<!DOCTYPE html>\n<html>\n<head>\n<meta charset="utf-8">\n'
        f"<title>{title}</title>\n<style>\n{page_asset('page.css')}</style>\n</head>\n<body>\n"
        '<div id="pd-ilc-app">\n<div id="meshcat-pane"></div>\n<div id="pd-ilc-panel">\n'
        f'<div id="pd-ilc-title">{html.escape(history.name)}</div>\n'
        '<div id="pd-ilc-hud"></div>\n<div id="pd-ilc-controls">\n'
        '<label>trial <select id="pd-ilc-trial"></select></label>\n'
        '<button id="pd-ilc-play" type="button">pause</button>\n'
        '<label>speed <select id="pd-ilc-speed"></select></label>\n'
        '<label><input id="pd-ilc-advance" type="checkbox"> next trial at the end</label>\n'
        "</div>\n"
        '<svg id="pd-ilc-trials" viewBox="0 0 400 190"></svg>\n'
        '<svg id="pd-ilc-error" viewBox="0 0 400 210"></svg>\n<div id="pd-ilc-legend"></div>\n'
        "</div>\n</div>\n"
        f"<script>{viewer_javascript()}</script>\n"
        f'<script id="pd-ilc-data" type="application/json">{payload}</script>\n'
        f"<script>\n{page_asset('page.js')}</script>\n</body>\n</html>\n"
    )
