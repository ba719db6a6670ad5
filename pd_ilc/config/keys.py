"""The keys of experiment and sweep files, declared once: :class:`Key` and :class:`FileTable`.

Each reader declares the keys of the tables it reads as :class:`Key` records, beside the
code that reads them: the TOML types a key takes, one line on what it sets, its unit and
its default. :meth:`~pd_ilc.config.toml.TomlReader.check` checks a table against them, the
readers take the defaults from them (:func:`lookup`), and the documentation's page of the
files' keys is rendered from them (:mod:`pd_ilc.config.layout` lists the tables), so that
the page lists what the readers accept.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError

#: The Python types of TOML values: integer, float, string, boolean, array, table.
TOML_TYPES: tuple[type, ...] = (int, float, str, bool, list, dict)


@dataclass(frozen=True)
class Key:
    """One key of a table of a TOML file.

    Attributes:
        types: the TOML types it takes (of :data:`TOML_TYPES`; ``true`` is no integer).
        description: one line on what the key sets.
        unit: its unit (``"s"``, ``"N m"``, ``"rad"``); ``""`` for none.
        default: the value an absent key takes, as the file would write it (a tuple for
            an array); None: no single value, ``default_text`` says what then.
        default_text: what an absent key means when it is not one value (``"required"``,
            ``"the URDF's"``, ``"none"``); ``""`` when ``default`` gives it.

    Raises:
        ConfigError: no type or a type that is not TOML's, a description that is empty or
            longer than a line, both or neither of ``default`` and ``default_text``.
    """

    types: tuple[type, ...]
    description: str
    unit: str = ""
    default: Any = None
    default_text: str = ""

    def __post_init__(self) -> None:
        types = tuple(self.types)
        if not types or any(t not in TOML_TYPES for t in types):
            raise ConfigError(
                f"a key's types must be some of {[t.__name__ for t in TOML_TYPES]}, got "
                f"{self.types!r}",
                name="types",
                value=self.types,
            )
        object.__setattr__(self, "types", types)
        if not self.description.strip() or "\n" in self.description:
            raise ConfigError(
                f"a key's description is one line, got {self.description!r}",
                name="description",
                value=self.description,
            )
        if (self.default is None) == (not self.default_text):
            raise ConfigError(
                "a key gives its default as a value (default=) or in words (default_text=), "
                f"one of the two; got default={self.default!r}, "
                f"default_text={self.default_text!r} for {self.description!r}",
                name="default",
                value=self.default,
            )


@dataclass(frozen=True)
class FileTable:
    """One table of a file, as the reference of the file's keys shows it.

    Attributes:
        name: the table as the file writes it (``"[run]"``, ``"[[case]]"``,
            ``"[plant] payload = { ... }"``); ``""`` for the file's top level.
        summary: one line on what the table describes.
        keys: its keys, in the order the reference lists them.
    """

    name: str
    summary: str
    keys: Mapping[str, Key]


def lookup(table: Mapping[str, Any], keys: Mapping[str, Key], name: str) -> Any:
    """The value of key ``name`` in ``table``, or its declared default if absent."""
    return table.get(name, keys[name].default)


__all__ = ["TOML_TYPES", "FileTable", "Key", "lookup"]
