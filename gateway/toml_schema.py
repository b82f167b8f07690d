"""One schema layer for Morca's TOML files: the service configuration and the scenarios.

A ``Table`` reads one TOML table through typed accessors (``number``, ``integer``,
``string``, ``numbers``, ``table``, ``tables``, …) that check type, range and choices and
name every problem by its full key path (``rocks[1].size_m``, ``cycle.rate_hz``; a key
that is not a bare TOML key is quoted, so a problem stays one line). ``finish()`` reports
every key nobody asked for, with the closest known one (``did you mean 'bitrate'?``).

Problems are collected, not raised one by one: an accessor records its problem in the
``Problems`` it shares with every table of the file and raises ``Invalid``, which the
reader catches around each independent part (``problems.guard()``) and goes on, so one
run lists every problem of the file. ``docs/configuration.md`` says why this is ours and
not a validation library.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from contextlib import suppress
from typing import Any, NoReturn

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
REQUIRED: Any = object()
"""The default of a key that must be given."""


class SchemaError(ValueError):
    """A file that cannot be used; ``problems`` holds one line per problem."""

    def __init__(self, problems: Sequence[str]) -> None:
        super().__init__("\n".join(problems))
        self.problems = list(problems)


class Invalid(Exception):  # noqa: N818 (a signal inside the reader, never seen outside)
    """A key could not be read; its problem is recorded. Caught by ``Problems.guard``."""


class Problems:
    """Every problem found in one file, each ``PREFIX KEY: message`` on one line."""

    def __init__(self, prefix: str = "") -> None:
        self.prefix = prefix
        self.lines: list[str] = []

    def __bool__(self) -> bool:
        return bool(self.lines)

    def add(self, where: str, message: str) -> None:
        self.lines.append(f"{self.prefix}{where}: {message}")

    def guard(self) -> suppress:
        """Go on after a problem in the block (it is recorded already)."""
        return suppress(Invalid)


def key_text(key: str) -> str:
    """``key`` as it appears in a problem: bare when TOML allows it, else quoted."""
    return key if _BARE_KEY.fullmatch(key) else repr(key)


def describe(value: object) -> str:
    """A value as a problem names it (``string 'x'``, ``integer 3``, ``a table``)."""
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, int):
        return f"integer {value}"
    if isinstance(value, float):
        return f"number {value!r}"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return f"{type(value).__name__} {value!r}"


def parse_toml(text: str, *, where: str) -> dict[str, Any]:
    """TOML ``text``; ``SchemaError`` with one problem naming ``where`` if unreadable."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SchemaError([f"{where}: not valid TOML: {exc}"]) from exc
    except RecursionError as exc:  # tomllib recurses once per level of nesting
        raise SchemaError([f"{where}: values are nested too deeply"]) from exc
    except ValueError as exc:  # e.g. an integer of more than 4,300 digits
        raise SchemaError([f"{where}: a value cannot be read: {exc}"]) from exc


def _fits_float(value: float) -> bool:
    """Whether ``value`` converts to a float (an integer beyond ~1.8e308 does not)."""
    try:
        float(value)
    except OverflowError:
        return False
    return True


class Table:
    """A TOML table being read (see the module docstring); ``path`` is its key path."""

    def __init__(self, data: Mapping[str, object], *, path: str, problems: Problems) -> None:
        self._data = data
        self.path = path
        self.problems = problems
        self._seen: set[str] = set()

    def key_path(self, key: str) -> str:
        """The full path of ``key`` (as the reader names it: ``size_m[1]`` stays as it is)."""
        return f"{self.path}.{key}" if self.path else key

    def fail(self, key: str, message: str) -> NoReturn:
        self.problems.add(self.key_path(key), message)
        raise Invalid

    def fail_table(self, message: str) -> NoReturn:
        self.problems.add(self.path or "top level", message)
        raise Invalid

    def give_up(self) -> NoReturn:
        """Stop reading this table without a problem of its own (another one, recorded
        already, makes it unreadable)."""
        raise Invalid

    def has(self, key: str) -> bool:
        return key in self._data

    def _get(self, key: str, default: object) -> object:
        self._seen.add(key)
        if key in self._data:
            return self._data[key]
        if default is REQUIRED:
            self.fail(key, "missing (required)")
        return default

    # -- scalars -----------------------------------------------------------------------

    def number(
        self,
        key: str,
        default: float | None = REQUIRED,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
        positive: bool = False,
    ) -> float:
        """A finite number (an integer is read as a float)."""
        value = self._get(key, default)
        return self._check_number(key, value, minimum=minimum, maximum=maximum, positive=positive)

    def optional_number(
        self,
        key: str,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
        positive: bool = False,
    ) -> float | None:
        value = self._get(key, None)
        if value is None:
            return None
        return self._check_number(key, value, minimum=minimum, maximum=maximum, positive=positive)

    def _check_number(
        self,
        key: str,
        value: object,
        *,
        minimum: float | None,
        maximum: float | None,
        positive: bool,
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, f"expected a number, got {describe(value)}")
        if not _fits_float(value):
            self.fail(key, "expected a finite number, got an integer too large for a float")
        number = float(value)
        if not math.isfinite(number):
            self.fail(key, f"expected a finite number, got {number}")
        if positive and number <= 0.0:
            self.fail(key, f"must be > 0, got {number:g}")
        self._check_range(key, number, minimum, maximum)
        return number

    def _check_range(
        self, key: str, value: float, minimum: float | None, maximum: float | None
    ) -> None:
        shown = str(value) if isinstance(value, int) else f"{value:g}"
        if minimum is not None and value < minimum:
            self.fail(key, f"must be >= {minimum:g}, got {shown}")
        if maximum is not None and value > maximum:
            self.fail(key, f"must be <= {maximum:g}, got {shown}")

    def integer(
        self,
        key: str,
        default: int = REQUIRED,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
    ) -> int:
        value = self._get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f"expected an integer, got {describe(value)}")
        self._check_range(key, value, minimum, maximum)
        return value

    def boolean(self, key: str, default: bool = REQUIRED) -> bool:
        value = self._get(key, default)
        if not isinstance(value, bool):
            self.fail(key, f"expected true or false, got {describe(value)}")
        return value

    def string(self, key: str, default: str = REQUIRED, *, choices: Sequence[str] = ()) -> str:
        value = self._get(key, default)
        if not isinstance(value, str):
            self.fail(key, f"expected a string, got {describe(value)}")
        if choices and value not in choices:
            self.fail(key, f"must be one of {', '.join(choices)}; got {value!r}")
        return value

    # -- arrays and tables -------------------------------------------------------------

    def numbers(
        self, key: str, count: int, default: object = REQUIRED, *, positive: bool = False
    ) -> tuple[float, ...]:
        """An array of ``count`` finite numbers (``()`` when the default None applies)."""
        value = self._get(key, default)
        if value is None:
            return ()
        if not isinstance(value, list):
            self.fail(key, f"expected an array of {count} numbers, got {describe(value)}")
        if len(value) != count:
            self.fail(key, f"expected {count} numbers, got {len(value)}")
        out: list[float] = []
        for i, item in enumerate(value):
            number = self._check_number(
                f"{key}[{i}]", item, minimum=None, maximum=None, positive=positive
            )
            out.append(number)
        return tuple(out)

    def strings(self, key: str, default: Sequence[str] = REQUIRED) -> tuple[str, ...]:
        value = self._get(key, default if default is REQUIRED else list(default))
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            self.fail(key, f"expected an array of strings, got {describe(value)}")
        return tuple(str(v) for v in value)

    def mapping(self, key: str, default: Mapping[str, Any] = REQUIRED) -> dict[str, Any]:
        """A table taken as it is (its keys are the caller's to check)."""
        value = self._get(key, default)
        if not isinstance(value, dict | Mapping):
            self.fail(key, f"expected a table, got {describe(value)}")
        return dict(value)

    def table(self, key: str) -> Table | None:
        """The sub-table ``[path.key]``, None when absent."""
        value = self._get(key, None)
        if value is None:
            return None
        if not isinstance(value, dict):
            self.fail(key, f"expected a table ([{self.key_path(key)}]), got {describe(value)}")
        return Table(value, path=self.key_path(key), problems=self.problems)

    def tables(self, key: str) -> Iterator[Table]:
        """The entries of the array of tables ``[[path.key]]`` (none when absent)."""
        value = self._get(key, [])
        if isinstance(value, dict):
            self.fail(key, f"expected an array of tables ([[{self.key_path(key)}]]), got a table")
        if not isinstance(value, list):
            self.fail(key, f"expected an array of tables, got {describe(value)}")
        for i, item in enumerate(value):
            if not isinstance(item, dict):
                where = f"{self.key_path(key)}[{i}]"
                self.problems.add(where, f"expected a table, got {describe(item)}")
                continue
            yield Table(item, path=f"{self.key_path(key)}[{i}]", problems=self.problems)

    def finish(self) -> None:
        """Every key nobody asked for is a problem (``Invalid`` if there is one)."""
        unknown = sorted(set(self._data) - self._seen)
        for key in unknown:
            self.problems.add(self.key_path(key_text(key)), unknown_key(key, sorted(self._seen)))
        if unknown:
            raise Invalid


def unknown_key(key: str, known: Sequence[str]) -> str:
    """The problem of an unknown ``key`` where ``known`` keys are allowed."""
    close = difflib.get_close_matches(key, known, n=1)
    if close:
        return f"unknown key (did you mean {close[0]!r}?)"
    return f"unknown key (known here: {', '.join(known) or 'none'})"


__all__ = [
    "REQUIRED",
    "Invalid",
    "Problems",
    "SchemaError",
    "Table",
    "describe",
    "key_text",
    "parse_toml",
    "unknown_key",
]
