"""The scene refuses a trial the history does not have and a robot it was not run on."""

from __future__ import annotations

import pytest

import pd_ilc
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
