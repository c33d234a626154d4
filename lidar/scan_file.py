"""A frame's scan and every target's clouds as one .npz of plain arrays.

Keys: "scan/points_world", "scan/points_sensor" (r, 3), "scan/label" (r,) str, "scan/ring",
"scan/range" (r,), "scan/origin" (3,); "targets" (t,) str; and for each target id T:
"T/partial" (n, 3), "T/complete" (m, 3), "T/visible" (m,) bool, "T/missing" (k, 3),
"T/occlusion" () float. Clouds are in each target's vehicle frame, metres. Everything loads
with numpy.load(path, allow_pickle=False).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from lidar.scan import scan
from lidar.sensors import sensor as preset
from lidar.targets import target_clouds
from lidar.world import open_world
from scene.model import Scenario


def scan_frame(
    scenario: Scenario, frame_index: int, sensor_name: str, density: int, *, seed: int = 0,
    caster: str = "pybullet",
) -> dict:  # fmt: skip
    """The arrays of the module docstring for frame `frame_index` of `scenario`, cast on
    `caster` ("pybullet" or "embree", lidar.world.open_world)."""
    if not -len(scenario.frames) <= frame_index < len(scenario.frames):
        raise ValueError(
            f"frame {frame_index} is out of range: the scenario has {len(scenario.frames)} frames"
        )
    spec = preset(sensor_name)
    frame = scenario.frames[frame_index]
    arrays: dict[str, np.ndarray] = {}
    with open_world(caster) as world:
        s = scan(world, frame, spec, seed=seed)
        arrays.update({
            "scan/points_world": s.points_world, "scan/points_sensor": s.points_sensor,
            "scan/label": s.label.astype(str), "scan/ring": s.ring, "scan/range": s.range,
            "scan/origin": s.origin,
        })  # fmt: skip
        ids = [a.id for a in frame.others]
        for i, vid in enumerate(ids):
            t = target_clouds(world, frame, spec, vid, density, seed=seed + 1 + i)
            arrays.update({
                f"{vid}/partial": t.partial, f"{vid}/complete": t.complete, f"{vid}/visible": t.visible,
                f"{vid}/missing": t.missing, f"{vid}/occlusion": np.float64(t.occlusion),
            })  # fmt: skip
        arrays["targets"] = np.array(ids, dtype=str)
    return arrays


@contextlib.contextmanager
def written_whole(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """A temporary path beside `path` (ending in `suffix`) to write to; it replaces `path`
    (mode 0644) when the block ends without an error, and is removed otherwise. The twin of
    completion.atomic.written_whole, which lidar may not import (design.md section 1)."""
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


def save_arrays(arrays: dict, path: str | Path) -> Path:
    """Writes the arrays as .npz; the file appears whole or not at all."""
    with written_whole(path, ".npz") as tmp:
        np.savez(tmp, **arrays)
    return Path(path)
