"""Reading the configuration: the TOML file, the environment's defaults and the ``--set``
overrides through ``gateway.toml_schema`` into ``ServiceConfig``, every problem listed;
and ``describe``, every key for the docs and ``--help``."""

from __future__ import annotations

import dataclasses
import tomllib
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from gateway.config.checks import check_consistency, check_named_files
from gateway.config.environment import environment_defaults
from gateway.config.rover import check_geometry
from gateway.config.service import ServiceConfig
from gateway.toml_schema import Problems, SchemaError, Table, key_text, parse_toml


class ConfigError(SchemaError):
    """The configuration is invalid; ``problems`` holds one line per problem."""


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is tuple:
        return "array of numbers" if typing.get_args(tp)[0] is float else "array of strings"
    if origin in (dict, Mapping):
        return "table"
    return {str: "string", int: "integer", float: "number", bool: "boolean"}.get(tp, str(tp))


def _read_key(table: Table, name: str, tp: Any, meta: Mapping[str, Any], default: Any) -> Any:
    """The value of key ``name`` of declared type ``tp`` (its default when absent)."""
    origin = typing.get_origin(tp)
    if origin is tuple and typing.get_args(tp)[0] is float:
        values = table.numbers(name, len(default), list(default))
        for i, value in enumerate(values):
            if not meta["min"] <= value <= meta["max"]:
                table.fail(f"{name}[{i}]", f"must be in {meta['min']}..{meta['max']}, got {value}")
        return values
    if origin is tuple:
        return table.strings(name, default)
    if origin in (dict, Mapping):
        return types.MappingProxyType(table.mapping(name, default))
    if tp is float:
        return table.number(name, default, minimum=meta["min"], maximum=meta["max"])
    if tp is int:
        return table.integer(name, default, minimum=meta["min"], maximum=meta["max"])
    if tp is bool:
        return table.boolean(name, default)
    return table.string(name, default, choices=meta["choices"])


def _read_section(cls: type[Any], table: Table) -> Any:
    """The dataclass ``cls`` from ``table``: every key read, every problem recorded."""
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        with table.problems.guard():
            if dataclasses.is_dataclass(tp):
                section = table.table(f.name)
                if section is not None:
                    values[f.name] = _read_section(typing.cast(type[Any], tp), section)
                continue
            default = f.default if f.default_factory is dataclasses.MISSING else f.default_factory()
            values[f.name] = _read_key(table, f.name, tp, f.metadata, default)
    with table.problems.guard():
        table.finish()
    return cls(**values)


def _dotted(key: str) -> str:
    """An override's dotted key as it appears in a problem (each part as ``key_text``)."""
    return ".".join(key_text(part) for part in key.strip().split("."))


def _apply_override(data: dict[str, Any], override: str, problems: list[str]) -> None:
    key, sep, raw = override.partition("=")
    if not sep or not key.strip():
        problems.append(f"--set {override!r}: expected KEY=VALUE, e.g. can.channel=vcan0")
        return
    try:
        value: Any = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    except RecursionError:  # tomllib recurses once per level of nesting
        problems.append(f"--set {_dotted(key)}: the value is nested too deeply")
        return
    except ValueError as exc:  # e.g. an integer of more than 4,300 digits
        problems.append(f"--set {_dotted(key)}: the value cannot be read: {exc}")
        return
    *parents, leaf = key.strip().split(".")
    node = data
    for part in parents:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            problems.append(f"--set {_dotted(key)}: {key_text(part)} is not a table")
            return
        node = child
    node[leaf] = value


def load_config(
    path: Path | None,
    *,
    overrides: Sequence[str] = (),
    check_files: bool = True,
    environ: Mapping[str, str] | None = None,
) -> ServiceConfig:
    """Read, override and validate; raise ``ConfigError`` listing every problem.

    ``environ`` (``morca pilot`` passes ``os.environ``) supplies the defaults of
    ``environment_defaults`` for the keys the file does not set."""
    problems = Problems()
    data: dict[str, Any] = {}
    if path is not None:
        try:
            data = parse_toml(path.read_text(), where=str(path))
        except OSError as exc:
            raise ConfigError([f"{path}: cannot read: {exc.strerror}"]) from exc
        except UnicodeDecodeError as exc:
            raise ConfigError([f"{path}: not UTF-8 text ({exc.reason})"]) from exc
        except SchemaError as exc:
            raise ConfigError(exc.problems) from exc
    for section, keys in environment_defaults(environ or {}).items():
        table = data.setdefault(section, {})
        if isinstance(table, dict):  # otherwise reading reports the section's type
            for key, value in keys.items():
                table.setdefault(key, value)
    for override in overrides:
        _apply_override(data, override, problems.lines)
    config = _read_section(ServiceConfig, Table(data, path="", problems=problems))
    if not problems:
        check_geometry(config.rover.geometry, problems.lines)
    if not problems and check_files:
        check_consistency(config, problems.lines)
        check_named_files(config, problems.lines)
    if problems:
        raise ConfigError(problems.lines)
    return typing.cast(ServiceConfig, config)


def describe() -> list[tuple[str, str, str, str]]:
    """(key, type, default, description) of every key, for the docs and ``--help``."""
    rows: list[tuple[str, str, str, str]] = []

    def walk(cls: type[Any], prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            tp = hints[f.name]
            if dataclasses.is_dataclass(tp):
                walk(typing.cast(type[Any], tp), f"{prefix}{f.name}.")
                continue
            default = f.default if f.default_factory is dataclasses.MISSING else f.default_factory()
            if isinstance(default, types.MappingProxyType):
                default = dict(default)
            rows.append((f"{prefix}{f.name}", _type_name(tp), repr(default), f.metadata["doc"]))

    walk(ServiceConfig, "")
    return rows
