"""A dataset folder on disk: shard-00000.npz ... and manifest.json.

The manifest is JSON: {"format": FORMAT, "config": the writer's settings, "shards": the
finished shard numbers}. lidar.dataset writes it (and reads its config back to resume);
completion.data reads the shards it names.
"""

from __future__ import annotations

import json
from pathlib import Path

from storage.json_files import read_json

FORMAT = "occbench-dataset-1"
MANIFEST = "manifest.json"
SHARD_GLOB = "shard-*.npz"


def shard_path(folder: Path, shard: int) -> Path:
    """The file of shard number `shard` in a dataset folder."""
    return Path(folder) / f"shard-{shard:05d}.npz"


def manifest_text(config: dict, shards: list[int]) -> str:
    """The manifest's JSON for a writer's config (JSON-able) and its finished shards."""
    return json.dumps({"format": FORMAT, "config": config, "shards": sorted(shards)}, indent=1) + "\n"


def read_manifest(folder: Path) -> tuple[dict, list[int]]:
    """(config as stored, finished shard numbers) of a dataset folder; ValueError naming the
    manifest and what is wrong with it (missing, not JSON, another format, no shard list)."""
    path = Path(folder) / MANIFEST
    try:
        data = read_json(path)
        if not isinstance(data, dict):
            raise ValueError("not a JSON object")
        if data.get("format") != FORMAT:
            raise ValueError(f"format {data.get('format')!r}, expected {FORMAT!r}")
        return data["config"], [int(s) for s in data["shards"]]
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path}: not a readable dataset manifest ({error})") from None
