"""Timing of the playback, its options and the colours of the trials."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc.viewer.playback import PlaybackOptions, sample_playback, trial_colour


def test_playback_is_real_time_by_default_and_speed_scales_it(paper_history):
    h = paper_history
    duration = float(h.t[-1] - h.t[0])
    real = sample_playback(h, PlaybackOptions(fps=30.0))
    per_trial = round(duration * 30) + 1
    assert real.n_frames == h.n_trials * per_trial
    np.testing.assert_array_equal(real.trial, np.repeat(np.arange(h.n_trials), per_trial))
    # frame k of a trial shows history time k / fps: one second of history per second
    np.testing.assert_allclose(real.history_time[:per_trial], np.arange(per_trial) / 30.0)
    np.testing.assert_allclose(np.diff(real.frame_time), 1 / 30.0)
    assert real.duration == pytest.approx(h.n_trials * per_trial / 30.0 - 1 / 30.0)
    # the frames hold the recorded motion of that trial, and the desired motion
    k = per_trial + 15  # trial 1, history time 0.5 s: on the 1 ms grid
    i = round(float(real.history_time[k]) / float(h.t[1] - h.t[0]))
    np.testing.assert_allclose(real.theta[k], h.trials[1].result.q[i], atol=1e-12)
    np.testing.assert_allclose(real.theta_desired[k], h.qd[i], atol=1e-12)

    fast = sample_playback(h, PlaybackOptions(trial=2, speed=2.0, fps=30.0))
    # 22.5 frame intervals: 23 intervals, the last one clamped to the final sample
    assert fast.n_frames == int(np.ceil(duration * 30 / 2)) + 1
    assert set(fast.trial) == {2}
    np.testing.assert_allclose(np.diff(fast.history_time)[:-1], 2.0 / 30.0)
    assert fast.history_time[-1] == pytest.approx(duration)
    np.testing.assert_allclose(fast.theta[-1], h.trials[2].result.q[-1], atol=1e-12)


def test_trial_colours_follow_the_plots_viridis_scale():
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("viridis")
    for j, x in ((0, 0.0), (2, 0.45), (4, 0.9)):
        np.testing.assert_allclose(trial_colour(j, 5), cmap(x)[:3], atol=0.02)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"speed": 0.0}, "speed must be a finite positive number"),
        ({"fps": -1.0}, "fps must be a finite positive number"),
        ({"trial": -1}, "trial must be a trial index >= 0"),
        ({"ghost_opacity": 1.5}, r"ghost_opacity must be in \[0, 1\]"),
        ({"path_points": 1}, "path_points must be at least 2"),
    ],
)
def test_playback_options_reject_bad_values(kwargs, match):
    with pytest.raises(pd_ilc.ConfigError, match=match):
        PlaybackOptions(**kwargs)
