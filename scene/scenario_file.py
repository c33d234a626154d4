"""Scenarios to and from JSON, so they can be saved, shared and replayed without a simulator.

The file is one JSON object: {"format": "occbench-scenario/1", "backend", "seed",
"provenance", "road": {"params": {...}, "lanes": [{"id", "centre": [[x, y], ...], "width"}]},
"frames": [{"time", "ego": ACTOR, "others": [ACTOR, ...]}]} with ACTOR = {"id", "kind", "x",
"y", "yaw", "length", "width", "height", "speed", "mesh_id"}: metres, radians, seconds, world
frame. Floats are written exactly (shortest repr), so a scenario reads back equal. Reading is
strict: a missing or unknown key is an error that names it and the file.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from scene.model import Actor, Frame, Lane, Road, RoadParams, Scenario
from storage.atomic import written_whole
from storage.json_files import read_json

FORMAT = "occbench-scenario/1"


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    road = scenario.road
    return {
        "format": FORMAT,
        "backend": scenario.backend,
        "seed": scenario.seed,
        "provenance": dict(scenario.provenance),
        "road": {
            "params": asdict(road.params),
            "lanes": [
                {"id": ln.id, "centre": [list(p) for p in ln.centre], "width": ln.width} for ln in road.lanes
            ],
        },
        "frames": [
            {"time": f.time, "ego": asdict(f.ego), "others": [asdict(a) for a in f.others]}
            for f in scenario.frames
        ],
    }


def _keys(obj: Any, expected: set[str], where: str, source: str) -> dict[str, Any]:
    if not isinstance(obj, dict):
        raise ValueError(f"{source}: {where} must be a JSON object, got {type(obj).__name__}")
    unknown = sorted(set(obj) - expected)
    if unknown:
        raise ValueError(f"{source}: unknown key {unknown[0]!r} in {where}")
    missing = sorted(expected - set(obj))
    if missing:
        raise ValueError(f"{source}: missing key {missing[0]!r} in {where}")
    return obj


def _items(obj: Any, where: str, source: str) -> list:
    if not isinstance(obj, list):
        raise ValueError(f"{source}: {where} must be a JSON list, got {type(obj).__name__}")
    return obj


def _point(obj: Any, where: str, source: str) -> tuple[float, float]:
    if not (isinstance(obj, list) and len(obj) == 2):
        raise ValueError(f"{source}: {where} must be a point [x, y], got {obj!r}")
    return tuple(obj)


def _build(cls, obj: Any, where: str, source: str, **overrides: Any):
    names = {f.name for f in fields(cls)}
    values = _keys(obj, names, where, source)
    try:
        return cls(**{**values, **overrides})
    except (TypeError, ValueError) as error:
        raise ValueError(f"{source}: {where}: {error}") from None


def scenario_from_dict(data: Any, source: str = "<scenario>") -> Scenario:
    top = _keys(data, {"format", "backend", "seed", "provenance", "road", "frames"}, "the scenario", source)
    if top["format"] != FORMAT:
        raise ValueError(f"{source}: format {top['format']!r} is not {FORMAT!r}")
    road = _keys(top["road"], {"params", "lanes"}, "road", source)
    params = _build(RoadParams, road["params"], "road.params", source)
    lanes = []
    for i, lane in enumerate(_items(road["lanes"], "road.lanes", source)):
        lane = _keys(lane, {"id", "centre", "width"}, f"road.lanes[{i}]", source)
        where = f"road.lanes[{i}].centre"
        centre = tuple(
            _point(p, f"{where}[{j}]", source) for j, p in enumerate(_items(lane["centre"], where, source))
        )
        lanes.append(_build(Lane, lane, f"road.lanes[{i}]", source, centre=centre))
    frames = []
    for i, frame in enumerate(_items(top["frames"], "frames", source)):
        frame = _keys(frame, {"time", "ego", "others"}, f"frames[{i}]", source)
        ego = _build(Actor, frame["ego"], f"frames[{i}].ego", source)
        others = tuple(
            _build(Actor, a, f"frames[{i}].others[{j}]", source)
            for j, a in enumerate(_items(frame["others"], f"frames[{i}].others", source))
        )
        frames.append(_build(Frame, frame, f"frames[{i}]", source, ego=ego, others=others))
    provenance = top["provenance"]
    if not isinstance(provenance, dict) or not all(isinstance(v, str) for v in provenance.values()):
        raise ValueError(f"{source}: provenance must map names to strings")
    try:
        return Scenario(
            Road(params, tuple(lanes)), tuple(frames), top["seed"], top["backend"], dict(provenance)
        )
    except (TypeError, ValueError) as error:
        raise ValueError(f"{source}: {error}") from None


def save_scenario(scenario: Scenario, path: str | os.PathLike) -> Path:
    """Writes the scenario as JSON; the file appears whole or not at all. Returns the path."""
    path = Path(path)
    text = json.dumps(scenario_to_dict(scenario), indent=1)
    with written_whole(path, suffix=".tmp") as tmp:
        tmp.write_text(text)
    return path


def load_scenario(path: str | os.PathLike) -> Scenario:
    """Reads a scenario written by save_scenario; ValueError names the file and the problem."""
    path = Path(path)
    try:
        data = read_json(path)
    except ValueError as error:
        raise ValueError(f"{path}: not a readable scenario file: {error}") from None
    return scenario_from_dict(data, str(path))
