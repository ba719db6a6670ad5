"""Reading TOML files (experiments, sweeps): keys and types checked, errors name the line.

:func:`read_toml_document` reads a UTF-8 file; the :class:`TomlReader` it returns checks a
table's keys and value types against the table's declared keys
(:class:`~pd_ilc.config.keys.Key`, :meth:`TomlReader.check`) and turns a problem into a
:class:`~pd_ilc.errors.ConfigError` whose message names the file, the line and the dotted
key (:meth:`TomlReader.error`). Nothing in a file is evaluated.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from .keys import Key

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

#: Allowed types of a numeric key, of an array key.
NUMBER: tuple[type, ...] = (int, float)
ARRAY: tuple[type, ...] = (list,)


class TomlReader:
    """Checks keys and types of a parsed TOML document, reporting lines of the source."""

    def __init__(self, text: str, path: Path) -> None:
        self.text = text
        self.lines = text.splitlines()
        self.path = path

    def line_of(self, where: tuple[str, ...], key: str) -> int | None:
        """Line (1-based) of ``key`` in table ``where`` (approximate for inline tables)."""
        table: tuple[str, ...] = ()
        header = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
        assign = re.compile(r"^\s*\"?([A-Za-z0-9_\-]+)\"?\s*=")
        fallback = None
        for number, line in enumerate(self.lines, start=1):
            match = header.match(line)
            if match:
                table = tuple(p.strip() for p in match.group(1).split("."))
                if table == (*where, key):
                    return number
                continue
            match = assign.match(line)
            if match and match.group(1) == key and table == where:
                return number
            if (
                match
                and where
                and table == where[:-1]
                and match.group(1) == where[-1]
                and re.search(rf"\b{re.escape(key)}\s*=", line)
            ):
                fallback = number  # a key inside an inline table
        return fallback

    def error(
        self, where: tuple[str, ...], key: str, message: str, value: Any = None
    ) -> ConfigError:
        """A ConfigError naming the file, the line of ``key`` and its dotted name."""
        line = self.line_of(where, key)
        dotted = ".".join((*where, key))
        at = f"line {line}" if line is not None else "(line unknown)"
        return ConfigError(f"{self.path}, {at}: {dotted!r}: {message}", name=dotted, value=value)

    def check(
        self,
        table: Mapping[str, Any],
        allowed: Mapping[str, Key],
        where: tuple[str, ...],
    ) -> None:
        """Unknown keys and wrong types (not a type of the key's) are errors naming the line."""
        for key, value in table.items():
            if key not in allowed:
                raise self.error(
                    where,
                    key,
                    f"unknown key; allowed here: {sorted(allowed)}",
                    value,
                )
            types = allowed[key].types
            ok = isinstance(value, types) and not (isinstance(value, bool) and bool not in types)
            if not ok:
                names = " or ".join(type_name(t) for t in types)
                raise self.error(
                    where,
                    key,
                    f"expected {names}, got {type_name(type(value))} {value!r}",
                    value,
                )

    def local_path(self, where: tuple[str, ...], key: str, text: str) -> Path:
        """A path in the file, relative to its folder, that must stay inside it."""
        base = self.path.parent.resolve()
        try:
            candidate = (base / text).resolve()
        except (OSError, ValueError) as exc:  # a NUL byte, a name the OS refuses
            raise self.error(
                where, key, f"{text!r} is not a valid file name: {exc}", text
            ) from exc
        if not candidate.is_relative_to(base):
            raise self.error(
                where,
                key,
                f"path {text!r} leaves the experiment's folder {base}; keep the files it "
                "uses beside it or below it",
                text,
            )
        return candidate


def type_name(t: type) -> str:
    """How messages name a TOML type (``"an integer"``, ``"a table"``)."""
    return {
        int: "an integer",
        float: "a number",
        str: "a string",
        bool: "a boolean",
        list: "an array",
        dict: "a table",
    }.get(t, t.__name__)


def read_toml_document(path: str | Path, kind: str) -> tuple[Path, dict[str, Any], TomlReader]:
    """Read a UTF-8 TOML file; return its path, its document and a line-aware key checker.

    Args:
        path: the file.
        kind: what it is, for messages (``"experiment"``, ``"sweep"``).

    Raises:
        ConfigError: the file cannot be read, is not UTF-8, or is not valid TOML.
    """
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(
            f"cannot read {kind} file {file}: {exc.strerror}", name="path", value=str(file)
        ) from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{kind} file {file} is not UTF-8 text (byte {exc.start}); save it as UTF-8",
            name="path",
            value=str(file),
        ) from exc
    if text.startswith("\ufeff"):
        raise ConfigError(
            f"{kind} file {file} starts with a UTF-8 byte-order mark (BOM, bytes EF BB BF), "
            "which TOML does not allow; save it as UTF-8 without BOM (most editors: 'UTF-8' "
            "rather than 'UTF-8 with BOM')",
            name="path",
            value=str(file),
        )
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(
            f"{file} is not valid TOML: {exc}", name="path", value=str(file)
        ) from exc
    return file, doc, TomlReader(text, file)


def read_vector(
    reader: TomlReader, where: tuple[str, ...], key: str, raw: Any, n: int
) -> np.ndarray:
    """``raw`` as (n,) finite floats, or the error naming ``where.key`` and its line."""
    try:
        array = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise reader.error(
            where, key, f"expected an array of {n} numbers, got {raw!r}", raw
        ) from None
    if array.shape != (n,) or not np.all(np.isfinite(array)):
        raise reader.error(
            where, key, f"expected {n} finite numbers (one per joint), got {raw!r}", raw
        )
    return array


def is_number(value: Any) -> bool:
    """An int or float, not a bool (TOML's true/false are not numbers)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


__all__ = [
    "ARRAY",
    "NUMBER",
    "TomlReader",
    "is_number",
    "read_toml_document",
    "read_vector",
    "type_name",
]
