"""The bounds of the degrees-instead-of-radians rule, shared by the units and divergence checks.

:func:`pd_ilc.session.recorded.check_units` refuses a log in degrees;
:func:`pd_ilc.session.diverged.check_divergence` leaves such a log to it (a log in degrees
is not a diverged trial).
"""

from __future__ import annotations

#: Degrees instead of radians: a joint whose max |q - qd| exceeds this [rad] while
#: max |q pi/180 - qd| is below :data:`DEGREES_RATIO` times it.
DEGREES_MIN_ERROR = 0.5
#: The same for the speeds [rad/s].
DEGREES_MIN_SPEED_ERROR = 5.0
DEGREES_RATIO = 0.2

__all__ = ["DEGREES_MIN_ERROR", "DEGREES_MIN_SPEED_ERROR", "DEGREES_RATIO"]
