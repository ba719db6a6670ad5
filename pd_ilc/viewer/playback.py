"""What a playback shows: the trials played, at which speed, sampled on animation frames.

Trials are coloured on the viridis scale of the plots (:mod:`pd_ilc.plots`), without
importing matplotlib here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import FloatArray, frozen, positive_float
from ..errors import ConfigError
from ..ilc.history import History

# like the curves of pd_ilc.plots, without importing matplotlib here.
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


@dataclass(frozen=True)
class PlaybackOptions:
    """How a history is played.

    Attributes:
        trial: the trial whose motion the arm follows; ``None`` plays every trial one
            after another. On the learning page (:mod:`.page`): the trial shown first,
            ``None`` shows trial 0 and then each next trial in turn.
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
