"""The 3-D playback of a history in meshcat (imported here and nowhere below).

A live scene (:func:`show_history`, :func:`serve_history`) or one self-contained HTML page
(:func:`export_html`) that plays from ``file://`` with no network.

Modules, in the order a playback is built: :mod:`.robot` (what is drawn: kinematics and
meshes), :mod:`.playback` (which trials, how fast, sampled on frames), :mod:`.scene` (the
meshcat scene and animation), :mod:`.server` (a meshcat server on 127.0.0.1, owned by its
caller), :mod:`.page` (the learning page: scene, error plots, controls), :mod:`.html` (pages
written to files or shown in Jupyter). meshcat is imported by :mod:`._meshcat` only,
inside a function.
"""

from .html import export_html, notebook_html, scene_html
from .page import PageInfo, learning_page
from .playback import Playback, PlaybackOptions, sample_playback, trial_colour
from .robot import VisualRobot, history_robot_source, load_visual_robot, robot_for_history
from .scene import SceneInfo, show_history
from .server import MeshcatServer, serve_history

__all__ = [
    "MeshcatServer",
    "PageInfo",
    "Playback",
    "PlaybackOptions",
    "SceneInfo",
    "VisualRobot",
    "export_html",
    "history_robot_source",
    "learning_page",
    "load_visual_robot",
    "notebook_html",
    "robot_for_history",
    "sample_playback",
    "scene_html",
    "serve_history",
    "show_history",
    "trial_colour",
]
