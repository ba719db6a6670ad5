"""The shared input checks of pd_ilc._validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pd_ilc._validation import positive_int
from pd_ilc.errors import ConfigError


@pytest.mark.parametrize("value", [1, 3, 3.0, np.int64(4), np.float64(5.0)])
def test_positive_int_accepts_whole_numbers(value):
    out = positive_int(value, "n_trials")
    assert out == value and type(out) is int


@pytest.mark.parametrize("value", [0, -2, 2.5, True, "3", None, math.nan, math.inf, [3]])
def test_positive_int_rejects_the_rest_by_name(value):
    with pytest.raises(ConfigError, match=r"n_trials must be a positive integer, got") as info:
        positive_int(value, "n_trials")
    assert info.value.name == "n_trials"
