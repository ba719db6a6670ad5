"""A declared key of a file (config.keys): its validation and its default."""

from __future__ import annotations

import pytest

from pd_ilc.config.keys import Key, lookup
from pd_ilc.errors import ConfigError


def test_a_key_needs_toml_types_one_line_and_one_kind_of_default():
    with pytest.raises(ConfigError, match=r"a key's types must be some of .*got \(<class 'set'>"):
        Key((set,), "a set", default_text="none")
    with pytest.raises(ConfigError, match="a key's types must be some of"):
        Key((), "no type", default_text="none")
    with pytest.raises(ConfigError, match="a key's description is one line, got 'a\\\\nb'"):
        Key((int,), "a\nb", default=1)
    with pytest.raises(ConfigError, match="one of the two; got default=None, default_text=''"):
        Key((int,), "neither")
    with pytest.raises(ConfigError, match="one of the two; got default=1, default_text='one'"):
        Key((int,), "both", default=1, default_text="one")
    key = Key([int, float], "a number", "s", default=2.0)  # type: ignore[arg-type]
    assert key.types == (int, float)


def test_lookup_gives_the_value_else_the_declared_default():
    keys = {"duration": Key((float,), "length", "s", default=5.0)}
    assert lookup({"duration": 2.0}, keys, "duration") == 2.0
    assert lookup({}, keys, "duration") == 5.0
    with pytest.raises(KeyError):
        lookup({}, keys, "dt")
