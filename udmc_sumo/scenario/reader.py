"""Typed, checked access to a scenario's TOML tree; reading the file and its network's header.

Each check names the file and the dotted field in a one-line ``ScenarioError``.
"""

from __future__ import annotations

import math
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from udmc_sumo.scenario.model import (
    ID_FORBIDDEN,
    MAX_COORDINATE,
    MAX_FILE_BYTES,
    MAX_NESTING,
    NETWORK_ROOTS,
    NETWORK_SUFFIXES,
    RESERVED_ID,
    RESERVED_PREFIX,
    SEED_MAX,
    Point,
    ScenarioError,
)

_SHOW_CHARS = 60


def show(value: Any) -> str:
    """A value for an error line: its repr, cut short."""
    text = repr(value)
    return text if len(text) <= _SHOW_CHARS else text[:_SHOW_CHARS - 3] + "..."


def is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


class Reader:
    """Typed access to a TOML table with errors that name the file and the dotted field."""

    def __init__(self, source: Path, table: dict[str, Any], prefix: str = "") -> None:
        self.source, self.table, self.prefix = source, table, prefix
        self.used: set[str] = set()

    def fail(self, key: str, problem: str) -> ScenarioError:
        return ScenarioError(f"{self.source.name}: {self.prefix}{key}: {problem}")

    def _get(self, key: str, required: bool) -> Any:
        self.used.add(key)
        if key not in self.table:
            if required:
                raise self.fail(key, "missing required field")
            return None
        return self.table[key]

    def number(self, key: str, default: float | None = None, *, low: float, high: float,
               open_low: bool = False) -> float:
        """A finite number in [low, high] (``(low, high]`` with ``open_low``)."""
        value = self._get(key, default is None)
        if value is None:
            return float(default)  # type: ignore[arg-type]
        if not is_number(value):
            raise self.fail(key, f"expected a number, got {show(value)}")
        if not math.isfinite(value):
            raise self.fail(key, f"expected a finite number, got {show(value)}")
        if open_low and low == 0 and value <= 0:
            raise self.fail(key, f"must be positive, got {show(value)}")
        if value < low or (open_low and value == low) or value > high:
            bounds = f"{'(' if open_low else '['}{low:g}, {high:g}]"
            raise self.fail(key, f"must be in {bounds}, got {show(value)}")
        return float(value)

    def integer(self, key: str, default: int | None = None, *, low: int = 0,
                high: int = SEED_MAX) -> int:
        value = self._get(key, default is None)
        if value is None:
            return int(default)  # type: ignore[arg-type]
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"expected an integer, got {show(value)}")
        if not low <= value <= high:
            raise self.fail(key, f"must be in [{low}, {high}], got {show(value)}")
        return value

    def string(self, key: str, default: str | None = None) -> str:
        value = self._get(key, default is None)
        if value is None:
            return str(default)
        if not isinstance(value, str) or not value.strip():
            raise self.fail(key, f"expected a non-blank string, got {show(value)}")
        return value

    def ident(self, key: str) -> str:
        """A SUMO id: non-blank, no character SUMO refuses in ids, not one the episode uses."""
        value = self.string(key)
        bad = sorted({c for c in value if c in ID_FORBIDDEN or not c.isprintable()})
        if bad:
            raise self.fail(key, f"{show(value)} contains {show(''.join(bad))}, not allowed "
                                 "in ids")
        if value == RESERVED_ID or value.startswith(RESERVED_PREFIX):
            raise self.fail(key, f"{show(value)} is reserved (the ego is {RESERVED_ID!r}, "
                                 f"random traffic {RESERVED_PREFIX}N)")
        return value

    def boolean(self, key: str, default: bool) -> bool:
        value = self._get(key, False)
        if value is None:
            return default
        if not isinstance(value, bool):
            raise self.fail(key, f"expected true or false, got {show(value)}")
        return value

    def point(self, key: str) -> Point:
        value = self._get(key, True)
        if not isinstance(value, list) or len(value) != 2 or not all(map(is_number, value)):
            raise self.fail(key, f"expected [x, y] numbers, got {show(value)}")
        if not all(math.isfinite(v) for v in value):
            raise self.fail(key, f"expected finite [x, y] numbers, got {show(value)}")
        if max(abs(v) for v in value) > MAX_COORDINATE:
            raise self.fail(key, f"coordinates beyond {MAX_COORDINATE:g} m, got {show(value)}")
        return Point(float(value[0]), float(value[1]))

    def table_(self, key: str) -> Reader | None:
        value = self._get(key, False)
        if value is None:
            return None
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a table, got {show(value)}")
        return Reader(self.source, value, f"{self.prefix}{key}.")

    def tables(self, key: str) -> list[Reader]:
        value = self._get(key, False)
        if value is None:
            return []
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.fail(key, "expected an array of tables ([[" + key + "]])")
        return [Reader(self.source, v, f"{self.prefix}{key}[{i}].") for i, v in enumerate(value)]

    def done(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            key = show(unknown[0]).strip("'\"")  # a key may be any string: cut short, unquoted
            raise self.fail(key, "unknown field (misspelt?)")


def read_toml(source: Path) -> dict[str, Any]:
    """The file's TOML tree: UTF-8, at most ``MAX_FILE_BYTES``, nesting at most ``MAX_NESTING``."""
    try:
        data = source.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{source.name}: cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"{source.name}: {len(data)} bytes, more than a scenario needs "
                            f"(at most {MAX_FILE_BYTES})")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{source.name}: not UTF-8 text (byte {data[exc.start]:#04x} at "
                            f"offset {exc.start}); save the file as UTF-8") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source.name}: not valid TOML: {exc}") from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise ScenarioError(f"{source.name}: nested more than {MAX_NESTING} deep") from None
    _check_nesting(source, raw, "", 0)
    return raw


def _check_nesting(source: Path, value: Any, where: str, depth: int) -> None:
    if depth > MAX_NESTING:
        raise ScenarioError(f"{source.name}: {where.lstrip('.')}: nested more than "
                            f"{MAX_NESTING} deep")
    items = (value.items() if isinstance(value, dict)
             else enumerate(value) if isinstance(value, list) else ())
    for key, item in items:
        sub = f"{where}[{key}]" if isinstance(value, list) else f"{where}.{show(key)[1:-1]}"
        _check_nesting(source, item, sub, depth + 1)


def check_network_file(path: Path) -> str:
    """Why ``path`` is not a network file of its kind, or "" (reads its first element only)."""
    suffix = ".net.xml" if path.name.endswith(".net.xml") else path.suffix
    root = NETWORK_ROOTS.get(suffix)
    if root is None:
        return f"expected a {' or '.join(NETWORK_SUFFIXES)} file"
    try:
        with path.open("rb") as stream:
            for _event, element in ET.iterparse(stream, events=("start",)):
                if element.tag != root:
                    return f"not a {root} file (its root element is <{show(element.tag)[1:-1]}>)"
                return ""
    except ET.ParseError as exc:
        return f"not an XML file ({exc})"
    except OSError as exc:
        return f"cannot read ({exc.strerror or exc})"
    return "no XML element"
