"""laws/schedules.py: the gain schedules beta(j), their names, and what a law stores."""

from __future__ import annotations

import numpy as np
import pytest

from pd_ilc.errors import ConfigError
from pd_ilc.ilc.laws.schedules import (
    SCHEDULES,
    check_positive_beta,
    describe_schedule,
    doubling_schedule,
    paper_schedule,
    resolve_schedule,
    schedule_values,
)


def test_paper_schedule_is_2j_with_beta0_1():
    assert [paper_schedule(j) for j in range(6)] == [1.0, 2.0, 4.0, 6.0, 8.0, 10.0]
    assert [doubling_schedule(j) for j in range(6)] == [1.0, 2.0, 4.0, 8.0, 16.0, 32.0]


def test_resolve_schedule():
    assert dict(SCHEDULES) == {"paper": paper_schedule, "doubling": doubling_schedule}
    assert resolve_schedule("paper") is paper_schedule
    assert resolve_schedule([1, 2.5]) == (1.0, 2.5)
    assert resolve_schedule(list(np.array([1, 2]))) == (1.0, 2.0)
    assert resolve_schedule(np.array([1.0, 3.0])) == (1.0, 3.0)  # type: ignore[arg-type]
    assert resolve_schedule(doubling_schedule) is doubling_schedule
    with pytest.raises(ConfigError, match=r"unknown schedule 'linear'; choose from \['paper'"):
        resolve_schedule("linear")
    with pytest.raises(ConfigError, match=r"expected a list of numbers beta\(0\)"):
        resolve_schedule([1.0, "2"])  # type: ignore[list-item]
    with pytest.raises(ConfigError, match=r"expected a list of numbers"):
        resolve_schedule([1.0, True])
    with pytest.raises(ConfigError, match=r"schedule must be one of \['paper', 'doubling'\]"):
        resolve_schedule(3.0)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"schedule must be one of .* got array"):
        resolve_schedule(np.ones((2, 2)))  # type: ignore[arg-type]


def test_values_of_a_function_or_a_sequence():
    assert schedule_values(paper_schedule, 3) == [1.0, 2.0, 4.0]
    assert schedule_values((1.0, 5.0), 2) == [1.0, 5.0]
    with pytest.raises(ConfigError, match=r"the gain schedule has 2 entries but 3 trials"):
        schedule_values((1.0, 5.0), 3)
    with pytest.raises(ConfigError, match=r"the gain schedule gave a non-number for trial 0"):
        schedule_values(lambda j: "x", 1)  # type: ignore[arg-type, return-value]
    with pytest.raises(ConfigError, match=r"beta\(2\) = -1.0 must be finite and positive"):
        check_positive_beta(2, -1.0)
    check_positive_beta(0, 1.0)


def test_describe_names_a_function_and_lists_values():
    assert describe_schedule(paper_schedule) == "paper_schedule"
    assert describe_schedule((1.0, 2.0)) == [1.0, 2.0]
