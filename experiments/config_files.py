"""TOML config files read into frozen dataclasses (design.md: an unknown key is an error that
names the key and the file)."""

from __future__ import annotations

import tomllib
import types
import typing
from dataclasses import fields
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


def read_table(path: str | Path, table: str, kind: type[T]) -> T:
    """The `[table]` of the TOML file `path` as a `kind` dataclass; ValueError naming the file
    for an unreadable file, another table, an unknown key or a value the dataclass refuses."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise ValueError(f"{path}: not a readable TOML file ({error})") from None
    unknown_tables = sorted(set(data) - {table})
    if unknown_tables:
        raise ValueError(f"{path}: unknown table(s) {unknown_tables}; this config has [{table}]")
    values = data.get(table, {})
    known = {f.name for f in fields(kind)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown} in [{table}]; known: {sorted(known)}")
    hints = typing.get_type_hints(kind)
    for key, value in values.items():
        if not _fits(value, hints[key]):
            raise ValueError(f"{path}: [{table}] {key} = {value!r} is not {_describe(hints[key])}")
    try:
        return kind(**values)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path}: {error}") from None


def _fits(value: Any, hint: Any) -> bool:
    """Whether a TOML value has the type a field declares (an integer serves for a float,
    a boolean for neither; a list for a tuple)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_fits(value, a) for a in args)
    if hint is type(None):
        return value is None
    if origin is tuple:
        item = args[0] if args else Any
        return isinstance(value, (list, tuple)) and all(_fits(v, item) for v in value)
    if hint is bool:
        return isinstance(value, bool)
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is Any:
        return True
    return isinstance(value, hint)


def _describe(hint: Any) -> str:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in args if a is not type(None)) + " (or left out)"
    if origin is tuple:
        plural = {bool: "true or false values", float: "numbers", int: "integers", str: "strings"}
        return f"a list of {plural.get(args[0], 'values')}" if args else "a list"
    return {bool: "true or false", float: "a number", int: "an integer", str: "a string"}.get(
        hint, getattr(hint, "__name__", str(hint))
    )
