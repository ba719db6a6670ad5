"""The arm's own joint controller, as the robot runs it: :class:`JointController`.

A real arm runs its PD loop as a sampled controller: at each tick (every ``1 / frequency``
seconds) it reads the encoders, computes ``tau = Kp (qd - q) + Kd (qd' - q') + Tff`` and
holds that torque until the next tick, often acting ``delay`` ticks after the reading. One
description of it is used by the simulator (:mod:`pd_ilc.sim.sampled`) and the experiment
files (a ``[controller]`` table); no controller, or ``hold = "continuous"``, is the
continuous PD that pd-ilc simulates by default.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from ..errors import ConfigError

#: The holds a controller may have: a zero-order hold of each tick's torque, or none.
HOLDS: tuple[str, ...] = ("zoh", "continuous")

#: How far a controller period may be from a whole multiple of the grid step, relative.
_GRID_TOLERANCE = 1e-9


@dataclass(frozen=True)
class JointController:
    """The joint PD loop of the robot: its rate, its hold and its delay.

    Attributes:
        frequency: the controller's rate 1/h [Hz] (1000 on a Franka or a KUKA with FRI, 500
            on a UR with RTDE); None with ``hold = "continuous"``.
        hold: ``"zoh"``: each tick's torque is held constant until the next tick (the
            feedforward sample of the tick too); ``"continuous"``: the continuous PD.
        delay: whole ticks between the reading and the torque acting (0: it acts at the
            tick it was read).
    """

    frequency: float | None = None
    hold: str = "zoh"
    delay: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.hold, str) or self.hold not in HOLDS:
            raise ConfigError(
                f"controller hold = {self.hold!r} is not a hold; use one of "
                f"{', '.join(repr(h) for h in HOLDS)}",
                name="hold",
                value=self.hold,
            )
        frequency = self.frequency
        if frequency is None:
            if self.hold == "zoh":
                raise ConfigError(
                    'controller frequency is missing: a hold = "zoh" controller needs its '
                    "rate [Hz], e.g. frequency = 1000.0",
                    name="frequency",
                    value=None,
                )
        else:
            if isinstance(frequency, bool) or not isinstance(frequency, (int, float)):
                raise ConfigError(
                    f"controller frequency = {frequency!r} is not a number; give the "
                    "controller's rate in Hz, e.g. frequency = 1000.0",
                    name="frequency",
                    value=frequency,
                )
            if not math.isfinite(frequency) or frequency <= 0:
                raise ConfigError(
                    f"controller frequency = {frequency!r} Hz must be positive and finite; "
                    "give the controller's rate in Hz, e.g. frequency = 1000.0",
                    name="frequency",
                    value=frequency,
                )
            object.__setattr__(self, "frequency", float(frequency))
        delay = self.delay
        if isinstance(delay, bool) or not isinstance(delay, numbers.Integral) or delay < 0:
            raise ConfigError(
                f"controller delay = {delay!r} must be a whole number of ticks >= 0 "
                "(0: the torque acts at the tick it was read), e.g. delay = 1",
                name="delay",
                value=delay,
            )
        object.__setattr__(self, "delay", int(delay))

    @property
    def sampled(self) -> bool:
        """Whether the loop is sampled (a zero-order hold), not the continuous PD."""
        return self.hold == "zoh"

    @property
    def period(self) -> float:
        """The tick h = 1 / frequency [s]."""
        if self.frequency is None:
            raise ConfigError(
                "a continuous controller has no period", name="frequency", value=None
            )
        return 1.0 / self.frequency

    def check_grid(self, dt: float) -> int:
        """The grid steps per tick, checked: the period must be a whole multiple of ``dt``.

        Args:
            dt: the output grid step [s].

        Returns:
            m >= 1 with period = m dt (ticks fall on grid points).

        Raises:
            ConfigError: the period is not a whole multiple of ``dt`` (the message says
                which ``dt`` would do).
        """
        period = self.period
        ratio = period / dt
        m = round(ratio)
        if m < 1 or abs(m - ratio) > _GRID_TOLERANCE * max(1.0, ratio):
            raise ConfigError(
                f"controller frequency = {self.frequency:g} Hz has a period of {period:g} s, "
                f"not a whole multiple of the grid step dt = {dt:g} s; choose dt = "
                f"{period:g} s or a whole fraction of it (e.g. {period / 2:g} s), so that "
                "every tick falls on a grid point",
                name="frequency",
                value=self.frequency,
            )
        return int(m)

    def describe(self) -> dict[str, float | int | str | None]:
        """The controller as JSON-able values (for histories and result folders)."""
        return {"frequency": self.frequency, "hold": self.hold, "delay": self.delay}


__all__ = ["HOLDS", "JointController"]
