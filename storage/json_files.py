"""Reading a JSON file that a user may have handed in: any failure is a ValueError that says
what is wrong with the file (unreadable, not UTF-8, not JSON, nested too deeply), for the
caller to put its name and role in front."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def read_json(path: str | Path) -> Any:
    """The parsed content of the JSON file at path. ValueError with the reason (not the path)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as error:
        raise ValueError(f"cannot read it ({error.strerror or error})") from None
    except UnicodeDecodeError as error:
        raise ValueError(
            f"not UTF-8 text (byte {error.object[error.start]:#04x} at offset {error.start})"
        ) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"not valid JSON ({error.msg} at line {error.lineno})") from None
    except RecursionError:
        raise ValueError("its JSON is nested too deeply to read") from None
