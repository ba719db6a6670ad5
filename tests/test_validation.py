"""The shared input checks of pd_ilc._validation."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from pd_ilc._validation import check_one_of, check_seed, positive_int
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


def test_check_one_of_accepts_a_choice():
    check_one_of("trial", ("desired", "trial"), "linearize")


@pytest.mark.parametrize("value", ["Trial", None, ["trial"], 1])
def test_check_one_of_lists_the_choices_and_names_the_value(value):
    with pytest.raises(
        ConfigError,
        match=rf"^linearize must be one of \['desired', 'trial'\], got {re.escape(repr(value))}$",
    ) as info:
        check_one_of(value, ("desired", "trial"), "linearize")
    assert info.value.name == "linearize" and info.value.value == value


@pytest.mark.parametrize("value", [0, 7, 3.0, np.int64(2)])
def test_check_seed_accepts_whole_numbers_from_zero(value):
    out = check_seed(value, "seed")
    assert out == value and type(out) is int


@pytest.mark.parametrize("value", [-1, 2.5, math.inf])
def test_check_seed_refuses_other_numbers_by_name(value):
    with pytest.raises(
        ConfigError,
        match=rf"^trial must be an integer >= 0 \(NumPy's SeedSequence\), got {value!r}$",
    ) as info:
        check_seed(value, "trial")
    assert info.value.name == "trial" and info.value.value is value


@pytest.mark.parametrize("value", [True, False, "3", None])
def test_check_seed_refuses_what_is_no_number_as_a_type_error(value):
    from pd_ilc.errors import ArgumentTypeError

    with pytest.raises(
        ArgumentTypeError,
        match=r"^trial must be an integer >= 0 \(NumPy's SeedSequence\), got .* \(\w+\)$",
    ) as info:
        check_seed(value, "trial")
    assert info.value.name == "trial" and info.value.value is value


# -- types at the public entry points -------------------------------------------------------
@pytest.mark.parametrize("value", [None, "1", True, [1.0], {}])
def test_numbers_of_the_wrong_type_are_type_errors(value):
    from pd_ilc._validation import positive_float, whole_number
    from pd_ilc.errors import ArgumentTypeError

    with pytest.raises(ArgumentTypeError, match=r"^duration must be a number, got"):
        positive_float(value, "duration")
    with pytest.raises(ArgumentTypeError, match=r"^trial must be an integer >= 0, got"):
        whole_number(value, "trial")
