"""The 3-D playback of a history in meshcat (imported here and nowhere below).

A live scene (:func:`show_history`, :func:`serve_history`) or one self-contained HTML page
(:func:`export_html`) that plays from ``file://`` with no network.
"""

from .scene import (
    MeshcatServer,
    Playback,
    PlaybackOptions,
    SceneInfo,
    VisualRobot,
    export_html,
    history_robot_source,
    load_visual_robot,
    robot_for_history,
    sample_playback,
    scene_html,
    serve_history,
    show_history,
    trial_colour,
)

__all__ = [
    "MeshcatServer",
    "Playback",
    "PlaybackOptions",
    "SceneInfo",
    "VisualRobot",
    "export_html",
    "history_robot_source",
    "load_visual_robot",
    "robot_for_history",
    "sample_playback",
    "scene_html",
    "serve_history",
    "show_history",
    "trial_colour",
]
