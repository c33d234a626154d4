"""Files that appear whole or not at all: written to a temporary beside them, then renamed."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def written_whole(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """A temporary path beside `path` (ending in `suffix`, for writers that go by it) to write
    to. When the block ends without an error it replaces `path` (mode 0644: mkstemp's private
    mode is not a results file's); otherwise it is removed and `path` stays as it was."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def check_writable(path: str | Path, what: str) -> Path:
    """ValueError, before any work, unless a file can be written at `path`: it is no folder
    and its folder exists and is writable. `what` names the file in the message."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"cannot write {what} to {path}: it is a folder; name a file")
    if not path.parent.is_dir() or not os.access(path.parent, os.W_OK):
        raise ValueError(f"cannot write {what} to {path}: {path.parent} is not a writable folder")
    return path
