"""TOML config files read into frozen dataclasses (design.md: an unknown key is an error that
names the key and the file)."""

from __future__ import annotations

import tomllib
from dataclasses import fields
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


def read_table(path: str | Path, table: str, kind: type[T]) -> T:
    """The `[table]` of the TOML file `path` as a `kind` dataclass; ValueError naming the file
    for an unreadable file, another table, an unknown key or a value the dataclass refuses."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise ValueError(f"{path}: not a readable TOML file ({error})") from None
    unknown_tables = sorted(set(data) - {table})
    if unknown_tables:
        raise ValueError(f"{path}: unknown table(s) {unknown_tables}; this config has [{table}]")
    values = data.get(table, {})
    known = {f.name for f in fields(kind)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown} in [{table}]; known: {sorted(known)}")
    try:
        return kind(**values)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path}: {error}") from None
