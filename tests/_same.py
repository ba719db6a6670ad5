"""One comparison of two trial results, shared by the batch tests of sim/ and ilc/."""

from __future__ import annotations

import numpy as np
import pytest

SERIES = ("q", "dq", "e", "de", "torque")


def assert_same_result(a, b, tol=1e-12):
    """Equal series to ``tol`` [rad, rad/s, N m], the same steps and error ratio."""
    for s in SERIES:
        np.testing.assert_allclose(getattr(a, s), getattr(b, s), rtol=0, atol=tol, err_msg=s)
    assert a.n_steps_taken == b.n_steps_taken
    assert a.max_error_ratio == pytest.approx(b.max_error_ratio, rel=1e-9, abs=1e-12)
