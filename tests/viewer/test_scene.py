"""The scene: its animated links rest where the animation ends; bad trials and robots refused."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import pd_ilc
from pd_ilc.viewer._meshcat import import_meshcat
from pd_ilc.viewer.html import export_html
from pd_ilc.viewer.playback import PlaybackOptions, sample_playback
from pd_ilc.viewer.robot import load_visual_robot
from pd_ilc.viewer.scene import show_history


def test_a_missing_trial_and_a_wrong_robot_are_refused(paper_history):
    with pytest.raises(pd_ilc.ConfigError, match=r"trial 7 does not exist; .* trials 0\.\.2"):
        sample_playback(paper_history, PlaybackOptions(trial=7))
    ur5 = load_visual_robot("ur5")
    with pytest.raises(pd_ilc.ConfigError, match="recorded with \\['joint1', 'joint2'\\]"):
        show_history(None, paper_history, ur5)
    with pytest.raises(pd_ilc.ConfigError, match=r"must be written to a \.html file"):
        export_html(paper_history, "out.txt")


class _Recorder:
    """A meshcat window that keeps each command as the dictionary meshcat sends."""

    def __init__(self) -> None:
        self.commands: list[dict] = []

    def send(self, command) -> None:
        self.commands.append(command.lower())


def test_an_animated_link_rests_on_the_last_frame_of_its_animation(paper_history):
    # meshcat replays a stored scene (its static page, a browser that connects late) with
    # the animation first: a link's transform reaching the page after a one-pass animation
    # has ended is where that link stays, so it must be the animation's last frame.
    window = _Recorder()
    vis = import_meshcat().Visualizer(window=window)
    show_history(vis, paper_history, options=PlaybackOptions(loop=False))
    rest = {
        c["path"]: np.reshape(c["matrix"], (4, 4), order="F")
        for c in window.commands
        if c["type"] == "set_transform"
    }
    (animation,) = [c for c in window.commands if c["type"] == "set_animation"]
    assert animation["options"]["repetitions"] == 1
    clips = animation["animations"]
    assert len(clips) >= 2  # both links move
    for clip in clips:
        keys = {t["name"]: t["keys"] for t in clip["clip"]["tracks"]}
        first, last = _key_pose(keys, 0), _key_pose(keys, -1)
        assert np.abs(last - first).max() > 1e-3  # the animation moves the link
        np.testing.assert_allclose(rest[clip["path"]], last, atol=1e-12)


def _key_pose(keys: dict, k: int) -> np.ndarray:
    """The (4, 4) pose of key frame k of a clip's position and (x, y, z, w) quaternion tracks."""
    x, y, z, w = keys[".quaternion"][k]["value"]
    pose = np.eye(4)
    pose[:3, :3] = pin.Quaternion(w, x, y, z).matrix()
    pose[:3, 3] = keys[".position"][k]["value"]
    return pose
