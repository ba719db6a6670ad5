"""The type checks of the public entry points, pd_ilc._arguments."""

from __future__ import annotations

import pytest

from pd_ilc.errors import ConfigError


def test_check_argument_names_the_argument_what_came_and_what_is_expected():
    from pd_ilc._arguments import check_argument
    from pd_ilc.errors import ArgumentTypeError

    with pytest.raises(ArgumentTypeError) as info:
        check_argument({"kp": 1}, "robot")
    error = info.value
    assert str(error) == (
        "robot must be a RobotModel, e.g. pd_ilc.load_robot('paper'), got {'kp': 1} (dict)"
    )
    assert (error.name, error.value) == ("robot", {"kp": 1})
    assert error.expected == "a RobotModel, e.g. pd_ilc.load_robot('paper')"
    assert isinstance(error, TypeError) and isinstance(error, ConfigError)


@pytest.mark.parametrize(
    ("kind", "value", "ok"),
    [
        ("plant", None, True),
        ("plant", lambda j: None, True),  # a function of the trial index
        ("plant", "ur5", False),
        ("integrator", "rodas3", True),  # a name: as_integrator checks which
        ("integrator", 3, False),
        ("runs", [], True),
        ("runs", "abc", False),  # a string is no list of runs
        ("runs", {"a": 1}, False),
        ("names", None, True),
        ("names", ["a", "b"], True),
        ("names", ["a", 3], False),
    ],
)
def test_check_argument_accepts_what_each_kind_takes(kind, value, ok):
    from pd_ilc._arguments import check_argument
    from pd_ilc.errors import ArgumentTypeError

    if ok:
        assert check_argument(value, kind) is value
    else:
        with pytest.raises(ArgumentTypeError, match=r"must be "):
            check_argument(value, kind)


def test_a_class_where_an_instance_goes_is_named_so():
    from pd_ilc import SwitchedPDLaw
    from pd_ilc._arguments import check_argument
    from pd_ilc.errors import ArgumentTypeError

    with pytest.raises(
        ArgumentTypeError,
        match=r"got the class SwitchedPDLaw \(an instance is needed: SwitchedPDLaw\(\.\.\.\)\)$",
    ):
        check_argument(SwitchedPDLaw, "law")


@pytest.mark.parametrize("value", [None, b"out", 3.0, ["out"]])
def test_check_paths_refuses_what_is_no_path(value):
    from pd_ilc._arguments import check_paths
    from pd_ilc.errors import ArgumentTypeError

    with pytest.raises(ArgumentTypeError, match=r"^out must be a path \(a str or a pathlib"):
        check_paths(out=value)


def test_check_name_is_a_key_error_with_the_close_name():
    from pd_ilc._arguments import check_name
    from pd_ilc.errors import ArgumentTypeError, UnknownNameError

    assert check_name("rms", ("rms", "max"), "name", what="metric") == "rms"
    with pytest.raises(UnknownNameError, match=r"^unknown metric 'rmss' \(did you mean 'rms'\?\)"):
        check_name("rmss", ("rms", "max"), "name", what="metric")
    with pytest.raises(KeyError):
        check_name("zzz", ("rms", "max"), "name", what="metric")
    with pytest.raises(ArgumentTypeError, match=r"^name must be a metric name, one of"):
        check_name(None, ("rms",), "name", what="metric")
