"""The files a run or a sweep writes its results to: rows as Parquet, settings as JSON,
each whole or not at all."""

from __future__ import annotations

import json
from pathlib import Path

from storage.atomic import written_whole


def write_table(rows: list[dict], path: Path) -> Path:
    """rows (one dict per row, the same keys) as a Parquet table."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    with written_whole(path) as tmp:
        pq.write_table(pa.Table.from_pylist(rows), tmp)
    return path


def write_json(data: dict, path: Path) -> Path:
    """data as indented JSON with sorted keys (anything else as its str)."""
    with written_whole(path) as tmp:
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True, default=str) + "\n")
    return path
