"""Fuzzing the configuration loader ``gateway.config.load_config``.

Inputs: TOML documents generated from the declared schema (every section and key, each
value valid or broken on purpose: wrong type, out of range, not a choice, NaN and
infinities, huge integers, odd strings, arrays and tables where scalars belong),
unknown keys and sections, deeply nested values, ``--set`` overrides of any text, and
files of random text or bytes.

Properties: ``load_config`` returns a ``ServiceConfig`` or raises ``ConfigError``, never
anything else; every problem is one line; a document whose values are all valid loads
with exactly those values; a broken value is reported under its dotted key, and every
broken key is reported at once; a loaded configuration satisfies every declared
constraint (type, range, choices, finite numbers). The documents are written as TOML
text by the small writer below and read back by the loader itself, through a file.
Example counts: ``tests/support/fuzz_profiles.py``.
"""

from __future__ import annotations

import dataclasses
import math
import re
import string
import tempfile
import typing
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hypothesis import given
from hypothesis import strategies as st

from gateway.config import ConfigError, ServiceConfig, load_config
from gateway.mavlink.streams import STREAM_IDS
from tests.support.fuzz_profiles import fuzz
from tests.support.toml_text import toml_document, toml_value

# -- the declared schema, read from the dataclasses -------------------------------------


@dataclass(frozen=True)
class Key:
    section: str
    name: str
    tp: Any
    minimum: float | None
    maximum: float | None
    choices: tuple[str, ...]

    @property
    def dotted(self) -> str:
        return f"{self.section}.{self.name}"


def _schema() -> dict[str, dict[str, Key]]:
    """The flat keys of each section; a table inside a section (``[rover.geometry]``,
    checked across its keys: tests/unit/test_rover_geometry.py) is left out."""
    sections: dict[str, dict[str, Key]] = {}
    for section in dataclasses.fields(ServiceConfig):
        cls = typing.get_type_hints(ServiceConfig)[section.name]
        hints = typing.get_type_hints(cls)
        sections[section.name] = {
            f.name: Key(
                section.name,
                f.name,
                hints[f.name],
                f.metadata["min"],
                f.metadata["max"],
                tuple(f.metadata["choices"]),
            )
            for f in dataclasses.fields(cls)
            if not dataclasses.is_dataclass(hints[f.name])
        }
    return sections


SCHEMA = _schema()
TABLES_IN_SECTIONS = {"geometry"}
"""Names of the tables inside sections: never drawn as unknown keys."""
KEYS = [key for section in SCHEMA.values() for key in section.values()]

# -- values ---------------------------------------------------------------------------------

_text = st.text(st.characters(codec="utf-8"), max_size=20)
_scalars = st.one_of(
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    _text,
)
_nested = st.recursive(
    _scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(_text, inner, max_size=3)),
    max_leaves=8,
)


def valid_value(key: Key) -> st.SearchStrategy[Any]:
    """Values the declaration allows for ``key``."""
    origin = typing.get_origin(key.tp)
    if origin is tuple:
        return st.lists(_text, max_size=3)
    if origin in (dict, Mapping):
        if key.dotted == "mavlink.stream_rates_hz":
            return st.dictionaries(st.sampled_from(sorted(STREAM_IDS)), st.floats(0.0, 50.0))
        options = st.one_of(st.booleans(), st.integers(), st.floats(allow_nan=False), _text)
        return st.dictionaries(st.text(string.ascii_letters, min_size=1), options, max_size=3)
    if key.choices:
        return st.sampled_from(key.choices)
    if key.tp is str:
        return _text
    if key.tp is bool:
        return st.booleans()
    low = -(2**63) if key.minimum is None else key.minimum
    high = 2**63 - 1 if key.maximum is None else key.maximum
    if key.tp is int:
        return st.integers(math.ceil(low), math.floor(high))
    assert key.tp is float, key
    choices = [st.floats(low, high), st.sampled_from([low, high])]
    if math.ceil(low) <= math.floor(high):
        choices.append(st.integers(math.ceil(low), math.floor(high)))
    return st.one_of(choices)


def broken_value(key: Key) -> st.SearchStrategy[Any]:
    """Values the declaration forbids for ``key`` (each one must be reported)."""
    origin = typing.get_origin(key.tp)
    if origin is tuple:
        return st.one_of(
            _scalars, st.lists(st.one_of(st.integers(), st.booleans()), min_size=1, max_size=3)
        )
    if origin in (dict, Mapping):
        return st.one_of(_scalars, st.lists(_scalars, max_size=3))
    wrong_type: st.SearchStrategy[Any]
    if key.tp is bool:
        return st.one_of(_text, st.integers(), st.floats(), st.lists(st.booleans(), max_size=2))
    if key.tp is str:
        wrong_type = st.one_of(
            st.booleans(), st.integers(), st.floats(), st.lists(_text, max_size=2)
        )
        if key.choices:
            return st.one_of(wrong_type, _text.filter(lambda t: t not in key.choices))
        return wrong_type
    if key.tp is bool:
        return st.one_of(_text, st.integers(), st.floats(), st.lists(st.integers(), max_size=2))
    wrong_type = st.one_of(_text, st.booleans(), st.lists(st.integers(), max_size=2), st.just({}))
    outside: list[st.SearchStrategy[Any]] = []
    low, high = key.minimum, key.maximum
    if key.tp is int:
        wrong_type = st.one_of(wrong_type, st.floats())
        if low is not None:
            outside.append(st.integers(max_value=math.ceil(low) - 1))
        if high is not None:
            outside.append(st.integers(min_value=math.floor(high) + 1))
        return st.one_of(wrong_type, *outside)
    if low is not None:
        outside.append(st.floats(max_value=low).filter(lambda v: v < low))
        outside.append(st.integers(max_value=math.ceil(low) - 1))
    if high is not None:
        outside.append(st.floats(min_value=high).filter(lambda v: v > high))
        outside.append(st.integers(min_value=math.floor(high) + 1))
    outside.append(st.sampled_from([math.nan, -math.nan, math.inf, -math.inf]))
    return st.one_of(wrong_type, *outside)


# -- documents ------------------------------------------------------------------------------


@dataclass
class Document:
    """A generated configuration: the data, and what a correct loader must say of it."""

    data: dict[str, Any]
    broken: set[str]
    """Dotted names that must each be reported (keys, sections, unknown names)."""
    valid: dict[str, Any]
    """Dotted key -> the valid value given for it."""


def shown(key: str) -> str:
    """How a problem names a key from the file: bare TOML keys as they are, any other
    key quoted as Python writes a string (the loader's documented rule)."""
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else repr(key)


_unknown_names = st.text(st.characters(codec="utf-8"), min_size=1, max_size=12)


@st.composite
def documents(draw: st.DrawFn, *, broken_percent: int = 20) -> Document:
    """Sections and keys, each omitted, valid or (``broken_percent`` of the time) broken."""

    def broken() -> bool:
        return draw(st.integers(0, 99)) < broken_percent

    doc = Document({}, set(), {})
    for section, keys in SCHEMA.items():
        if draw(st.integers(0, 9)) < 3:
            continue
        if broken() and broken():
            doc.data[section] = draw(st.one_of(_scalars, st.lists(_scalars, max_size=2)))
            doc.broken.add(section)
            continue
        table: dict[str, Any] = {}
        for name, key in keys.items():
            if draw(st.integers(0, 9)) < 4:
                continue
            if not broken():
                table[name] = draw(valid_value(key))
                doc.valid[key.dotted] = table[name]
            else:
                table[name] = draw(broken_value(key))
                doc.broken.add(key.dotted)
        if broken() and draw(st.booleans()):
            extra = draw(_unknown_names)
            if extra in keys or extra in TABLES_IN_SECTIONS:
                extra += "_unknown"
            table[extra] = draw(_nested)
            doc.broken.add(f"{section}.{shown(extra)}")
        doc.data[section] = table
    if broken() and draw(st.booleans()):
        extra = draw(_unknown_names)
        if extra in SCHEMA:
            extra += "_unknown"
        doc.data[extra] = draw(_nested)
        doc.broken.add(shown(extra))
    return doc


@contextmanager
def config_file(content: str | bytes) -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="morca-fuzz-") as tmp:
        path = Path(tmp) / "pilot.toml"
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")
        yield path


def load(
    content: str | bytes, *overrides: str, check_files: bool = False
) -> ServiceConfig | ConfigError:
    """``load_config`` on a file holding ``content``: the config, or the ConfigError."""
    with config_file(content) as path:
        try:
            return load_config(path, overrides=overrides, check_files=check_files)
        except ConfigError as error:
            failure = error
    assert failure.problems, "a ConfigError lists its problems"
    for problem in failure.problems:
        assert isinstance(problem, str)
        assert problem.strip(), failure.problems
        assert "\n" not in problem, f"a problem is one line: {problem!r}"
    return failure


def value_of(config: ServiceConfig, key: Key) -> Any:
    return getattr(getattr(config, key.section), key.name)


def satisfies_declaration(config: ServiceConfig) -> None:
    """Every loaded value has its declared type, range and choice, and is finite."""
    for key in KEYS:
        value = value_of(config, key)
        origin = typing.get_origin(key.tp)
        if origin is tuple:
            assert isinstance(value, tuple), key
            assert all(isinstance(v, str) for v in value), key
            continue
        if origin in (dict, Mapping):
            assert isinstance(value, Mapping), key
            continue
        assert type(value) is key.tp, (key, value)
        if key.choices:
            assert value in key.choices, (key, value)
        if key.tp is float:
            assert math.isfinite(value), (key, value)
        if key.minimum is not None:
            assert value >= key.minimum, (key, value)
        if key.maximum is not None:
            assert value <= key.maximum, (key, value)


def named(problems: list[str], name: str) -> bool:
    return any(p.startswith(f"{name}:") for p in problems)


# -- the properties ---------------------------------------------------------------------


@fuzz(200)
@given(documents(broken_percent=0))
def test_a_valid_document_loads_with_exactly_its_values(doc: Document) -> None:
    result = load(toml_document(doc.data))
    assert isinstance(result, ServiceConfig), result
    satisfies_declaration(result)
    for key in KEYS:
        got = value_of(result, key)
        if key.dotted not in doc.valid:
            continue
        given_value = doc.valid[key.dotted]
        if isinstance(given_value, list):
            assert got == tuple(given_value), key
        elif isinstance(given_value, dict):
            assert dict(got) == given_value, key
        else:
            assert got == given_value, key
            assert type(got) is key.tp, key


@fuzz(300)
@given(documents())
def test_every_broken_key_is_reported_under_its_name_and_nothing_else(doc: Document) -> None:
    result = load(toml_document(doc.data))
    if not doc.broken:
        assert isinstance(result, ServiceConfig), result
        satisfies_declaration(result)
        return
    assert isinstance(result, ConfigError), f"accepted although {sorted(doc.broken)} are broken"
    for name in doc.broken:
        assert named(result.problems, name), (name, result.problems)
    for problem in result.problems:
        assert any(problem.startswith(f"{n}:") for n in doc.broken), problem


def _override(key: Key, value: Any) -> str:
    return f"{key.dotted}={toml_value(value)}"


@fuzz(200)
@given(st.data())
def test_overrides_are_validated_like_the_file(data: st.DataObject) -> None:
    """``--set KEY=VALUE`` goes through the same checks as a key in the file."""
    keys = data.draw(st.lists(st.sampled_from(KEYS), min_size=1, max_size=4, unique=True))
    overrides, broken = [], set()
    for key in keys:
        if data.draw(st.booleans(), label=f"{key.dotted} broken"):
            value = data.draw(broken_value(key).filter(lambda v: not isinstance(v, str)))
            broken.add(key.dotted)
        else:
            value = data.draw(valid_value(key))
        overrides.append(_override(key, value))
    result = load("", *overrides)
    if broken:
        assert isinstance(result, ConfigError), overrides
        for name in broken:
            assert named(result.problems, name), (name, result.problems)
    else:
        assert isinstance(result, ServiceConfig), result
        satisfies_declaration(result)


@fuzz(200)
@given(st.lists(st.text(st.characters(codec="utf-8"), max_size=40), max_size=4))
def test_overrides_of_any_text_give_a_config_or_a_config_error(overrides: list[str]) -> None:
    result = load("", *overrides)
    if isinstance(result, ServiceConfig):
        satisfies_declaration(result)


@fuzz(200)
@given(st.one_of(st.binary(max_size=200), st.text(st.characters(codec="utf-8"), max_size=200)))
def test_files_of_random_bytes_or_text_give_a_config_or_a_config_error(
    content: str | bytes,
) -> None:
    result = load(content)
    if isinstance(result, ServiceConfig):
        satisfies_declaration(result)


@fuzz(50)
@given(st.integers(1, 5000), st.sampled_from(["array", "table"]), st.booleans())
def test_deeply_nested_values_are_a_config_error(depth: int, kind: str, in_file: bool) -> None:
    """Nesting is legal TOML at any depth; a loader may refuse it, but only as a
    ConfigError (the options table takes any value, so shallow ones load)."""
    value = (
        "[" * depth + "1" + "]" * depth if kind == "array" else "{x = " * depth + "1" + "}" * depth
    )
    if in_file:
        result = load(f"[can]\noptions = {{deep = {value}}}\n[mavlink]\nsigning = 'off'\n")
    else:
        result = load("", f"can.options.deep={value}", "mavlink.signing='off'")
    assert isinstance(result, ServiceConfig | ConfigError)


_rate_names = st.one_of(st.sampled_from(sorted(STREAM_IDS)), _unknown_names)
_rates = st.one_of(
    st.floats(0.0, 50.0),
    st.integers(0, 50),
    st.floats(),
    st.integers(),
    st.booleans(),
    _text,
)


@fuzz(200)
@given(st.dictionaries(_rate_names, _rates, max_size=6))
def test_stream_rates_are_checked_entry_by_entry(rates: dict[str, Any]) -> None:
    """``mavlink.stream_rates_hz`` names known streams and rates 0..50 Hz (checked with
    the files, so signing is off here and no file is named)."""
    broken = {
        f"mavlink.stream_rates_hz.{shown(name)}"
        for name, rate in rates.items()
        if name not in STREAM_IDS
        or isinstance(rate, bool)
        or not isinstance(rate, int | float)
        or not 0 <= rate <= 50
    }
    text = toml_document({"mavlink": {"signing": "off", "stream_rates_hz": rates}})
    result = load(text, check_files=True)
    if not broken:
        assert isinstance(result, ServiceConfig), result
        assert dict(result.mavlink.stream_rates_hz) == rates
        return
    assert isinstance(result, ConfigError)
    for name in broken:
        assert named(result.problems, name), (name, result.problems)
    assert len(result.problems) == len(broken)


@fuzz(60)
@given(
    st.integers(1, 6000),
    st.sampled_from(["cycle.silent_cycles", "cycle.rate_hz", "can.options.x"]),
    st.booleans(),
)
def test_integer_literals_of_any_length(digits: int, dotted: str, in_file: bool) -> None:
    """TOML integers have no size limit in tomllib, but Python refuses to read more than
    4,300 digits; whatever the length, the answer is a config or a ConfigError."""
    literal = "9" * digits
    section, key = dotted.split(".", 1)
    if in_file:
        line = f"{key} = {literal}" if "." not in key else f"options = {{ x = {literal} }}"
        result = load(f"[mavlink]\nsigning = 'off'\n[{section}]\n{line}\n")
    else:
        result = load("", f"{dotted}={literal}", "mavlink.signing='off'")
    if isinstance(result, ServiceConfig):
        satisfies_declaration(result)
