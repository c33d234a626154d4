"""A frame's scan and every target's clouds as one .npz of plain arrays.

Keys: "scan/points_world", "scan/points_sensor" (r, 3), "scan/label" (r,) str, "scan/ring",
"scan/range" (r,), "scan/origin" (3,); "targets" (t,) str; and for each target id T:
"T/partial" (n, 3), "T/complete" (m, 3), "T/visible" (m,) bool, "T/missing" (k, 3),
"T/occlusion" () float, "T/sensor" (3,), "T/top_elevation" () float and "T/context" (c, 3)
(lidar.targets: the sensor's position, its highest beam in radians and the other returns
around the target); "skipped" (s,) str and "skipped_reason"
(s,) str: the cars that could not be scanned and why. Clouds are in each target's vehicle
frame, metres. Everything loads with numpy.load(path, allow_pickle=False).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lidar.casters import open_world
from lidar.scan import scan
from lidar.sensors import sensor as preset
from lidar.targets import Unscannable, target_clouds
from scene.model import Scenario
from storage.atomic import written_whole


def _scan_arrays(s) -> dict[str, np.ndarray]:
    return {
        "scan/points_world": s.points_world,
        "scan/points_sensor": s.points_sensor,
        "scan/label": s.label.astype(str),
        "scan/ring": s.ring,
        "scan/range": s.range,
        "scan/origin": s.origin,
    }


def _target_arrays(vid: str, t) -> dict[str, np.ndarray]:
    return {
        f"{vid}/partial": t.partial,
        f"{vid}/complete": t.complete,
        f"{vid}/visible": t.visible,
        f"{vid}/missing": t.missing,
        f"{vid}/occlusion": np.float64(t.occlusion),
        f"{vid}/sensor": t.sensor,
        f"{vid}/top_elevation": np.float64(t.top_elevation),
        f"{vid}/context": t.context,
    }


def _check_frame(scenario: Scenario, frame_index: int, targets: Sequence[str] | None) -> None:
    if not -len(scenario.frames) <= frame_index < len(scenario.frames):
        raise ValueError(
            f"frame {frame_index} is out of range: the scenario has {len(scenario.frames)} frames"
        )
    known = [a.id for a in scenario.frames[frame_index].others]
    unknown = sorted(set(targets or ()) - set(known))
    if unknown:
        raise ValueError(f"no car {unknown} in frame {frame_index}; its cars are {known}")


def scan_frame(
    scenario: Scenario,
    frame_index: int,
    sensor_name: str,
    density: int,
    *,
    seed: int = 0,
    caster: str = "pybullet",
    targets: Sequence[str] | None = None,
    max_distance: float | None = None,
) -> dict:
    """The arrays of the module docstring for frame `frame_index` of `scenario`, cast on
    `caster` ("pybullet" or "embree", lidar.casters.open_world). Every other car is a target
    (or only `targets`, by id); a car farther than `max_distance` metres from the ego, or one
    the sensor cannot hit `density` times, is skipped with its reason, unless it was asked for
    by name: then, or when no car is left, ValueError says why."""
    _check_frame(scenario, frame_index, targets)
    spec = preset(sensor_name)
    frame = scenario.frames[frame_index]
    scanned, skipped, reasons = [], [], []
    with open_world(caster) as world:
        arrays = _scan_arrays(scan(world, frame, spec, seed=seed))
        for i, actor in enumerate(frame.others):
            vid = actor.id
            if targets is not None and vid not in targets:
                continue
            distance = math.hypot(actor.x - frame.ego.x, actor.y - frame.ego.y)
            if targets is None and max_distance is not None and distance > max_distance:
                skipped.append(vid)
                reasons.append(f"{distance:.0f} m away, beyond --max-distance {max_distance:g} m")
                continue
            try:
                t = target_clouds(world, frame, spec, vid, density, seed=seed + 1 + i)
            except Unscannable as error:
                if targets is not None:
                    raise
                skipped.append(vid)
                reasons.append(f"{distance:.0f} m away: {error}")
                continue
            scanned.append(vid)
            arrays.update(_target_arrays(vid, t))
    if not scanned:
        why = (
            "; ".join(f"{v}: {r}" for v, r in zip(skipped, reasons, strict=True))
            or "the frame has no other car"
        )
        raise ValueError(f"no car of frame {frame_index} could be scanned at {density} points ({why})")
    arrays["targets"] = np.array(scanned, dtype=str)
    arrays["skipped"] = np.array(skipped, dtype=str)
    arrays["skipped_reason"] = np.array(reasons, dtype=str)
    return arrays


def save_arrays(arrays: dict, path: str | Path) -> Path:
    """Writes the arrays as .npz; the file appears whole or not at all."""
    with written_whole(path, ".npz") as tmp:
        np.savez(tmp, **arrays)
    return Path(path)
