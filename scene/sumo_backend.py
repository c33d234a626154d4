"""SUMO backend: the straight two-way road built by eclipse-sumo's netconvert, run in-process
with libsumo, recorded into the scenario model.

SUMO reports a vehicle's FRONT BUMPER centre and a navigation angle in degrees (north 0, east
90); `centre_pose` turns them into our footprint centre and yaw (design.md). The network is
built with `--opposites.guess`, so vehicles may overtake through the oncoming lane. All
intermediate files live in a temporary folder that is removed afterwards. libsumo allows one
simulation per process: run scenarios in parallel in separate processes.
"""

from __future__ import annotations

import math
import os
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scene.model import Actor, Frame, RoadParams, Scenario, check_duration
from scene.pose import to_world
from scene.road import straight_two_way_road


@dataclass(frozen=True)
class VehicleSpec:
    """A vehicle to insert at the start.

    lane: "east_i" or "west_i" (scene.road); position: metres from the lane's start to the
    footprint centre, along the direction of travel; speed: m/s at insertion; max_speed: m/s,
    None for the road's limit; length, width, height: metres (they should match the mesh).
    """

    id: str
    lane: str
    position: float
    speed: float
    max_speed: float | None = None
    length: float = 4.5
    width: float = 1.8
    height: float = 1.5
    kind: str = "car"
    mesh_id: str = ""


def centre_pose(
    front_x: float, front_y: float, angle_deg: float, length: float
) -> tuple[float, float, float]:
    """SUMO's front-bumper position and navigation angle to (x, y, yaw) of the footprint centre.

    yaw = radians(90 - angle), wrapped to [-pi, pi); centre = front - length/2 (cos yaw, sin yaw).
    """
    yaw = math.radians(90.0 - angle_deg)
    yaw = (yaw + math.pi) % (2 * math.pi) - math.pi
    x, y, _ = to_world(np.array([[-0.5 * length, 0.0, 0.0]]), front_x, front_y, yaw)[0]
    return float(x), float(y), yaw


def netconvert_path() -> Path:
    """netconvert of the installed eclipse-sumo package (never a system SUMO)."""
    try:
        import sumo
    except ImportError:
        raise RuntimeError("the eclipse-sumo package is not installed (pip install eclipse-sumo)") from None
    path = Path(sumo.SUMO_HOME) / "bin" / "netconvert"
    if not path.is_file():
        raise RuntimeError(f"netconvert is missing from the eclipse-sumo package: {path} does not exist")
    return path


def build_network(params: RoadParams, folder: Path) -> Path:
    """Writes the road as plain-XML nodes and edges into `folder` and converts it; returns the .net.xml."""
    (folder / "road.nod.xml").write_text(
        f'<nodes>\n  <node id="w" x="0" y="0"/>\n  <node id="e" x="{params.length!r}" y="0"/>\n</nodes>\n'
    )
    p = params
    lanes = f'numLanes="{p.lanes_per_direction}" speed="{p.speed_limit!r}" width="{p.lane_width!r}"'
    edges = [f'  <edge id="east" from="w" to="e" {lanes}/>', f'  <edge id="west" from="e" to="w" {lanes}/>']
    (folder / "road.edg.xml").write_text("<edges>\n" + "\n".join(edges) + "\n</edges>\n")
    net = folder / "road.net.xml"
    import sumo  # netconvert looks for its data under SUMO_HOME

    command = [
        str(netconvert_path()),
        "--node-files",
        str(folder / "road.nod.xml"),
        "--edge-files",
        str(folder / "road.edg.xml"),
        "--output-file",
        str(net),
        "--no-turnarounds",
        "true",
        "--opposites.guess",
        "true",
    ]
    done = subprocess.run(
        command, capture_output=True, text=True, env={**os.environ, "SUMO_HOME": sumo.SUMO_HOME}
    )
    if done.returncode != 0 or not net.is_file():
        raise RuntimeError(f"netconvert failed ({done.returncode}): {done.stderr.strip()[-2000:]}")
    return net


def _check(
    params: RoadParams, vehicles: Sequence[VehicleSpec], ego: str, duration: float, step: float
) -> None:
    check_duration(duration)
    if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
        raise ValueError(f"step must be a positive number of seconds, got {step!r}")
    ids = [v.id for v in vehicles]
    if len(set(ids)) != len(ids):
        raise ValueError(f"vehicle ids must be unique, got {ids}")
    if ego not in ids:
        raise ValueError(f"the ego {ego!r} is not among the vehicles {ids}")
    lanes = {f"{d}_{i}" for d in ("east", "west") for i in range(params.lanes_per_direction)}
    for v in vehicles:
        if v.lane not in lanes:
            raise ValueError(f"vehicle {v.id!r}: unknown lane {v.lane!r}; this road has {sorted(lanes)}")
        front = v.position + v.length / 2
        if not (v.length / 2 <= v.position and front <= params.length):
            raise ValueError(
                f"vehicle {v.id!r}: position {v.position} m puts it off its {params.length} m lane "
                f"(its centre must lie in [{v.length / 2}, {params.length - v.length / 2}])"
            )
        for name in ("length", "width", "height"):
            if not getattr(v, name) > 0:
                raise ValueError(f"vehicle {v.id!r}: {name} must be positive, got {getattr(v, name)}")


def _start(libsumo, net: Path, step: float, seed: int) -> None:
    libsumo.start(
        [
            "sumo",
            "-n",
            str(net),
            "--step-length",
            repr(float(step)),
            "--seed",
            str(int(seed)),
            "--no-step-log",
            "true",
            "--no-warnings",
            "true",
            "--collision.action",
            "warn",
        ]
    )


def _insert(libsumo, vehicles: Sequence[VehicleSpec]) -> None:
    """Adds each vehicle with its own type (its size and top speed) at its lane position."""
    for direction in ("east", "west"):
        libsumo.route.add(f"route_{direction}", [direction])
    # leaders first: SUMO checks a new vehicle's gap to the ones already inserted
    for v in sorted(vehicles, key=lambda v: (v.lane, -v.position)):
        libsumo.vehicletype.copy("DEFAULT_VEHTYPE", f"type_{v.id}")
        libsumo.vehicletype.setLength(f"type_{v.id}", v.length)
        libsumo.vehicletype.setWidth(f"type_{v.id}", v.width)
        libsumo.vehicletype.setHeight(f"type_{v.id}", v.height)
        if v.max_speed is not None:
            libsumo.vehicletype.setMaxSpeed(f"type_{v.id}", v.max_speed)
        edge, index = v.lane.split("_")
        libsumo.vehicle.add(
            v.id,
            f"route_{edge}",
            typeID=f"type_{v.id}",
            depart="now",
            departLane=index,
            departPos=repr(v.position + v.length / 2),
            departSpeed=repr(float(v.speed)),
        )


def _frame(libsumo, present: set[str], specs: dict[str, VehicleSpec], ego: str, time: float) -> Frame:
    """The vehicles SUMO has now, as actors posed at their footprint centres."""
    actors = {}
    for vid in sorted(present):
        spec = specs[vid]
        fx, fy = libsumo.vehicle.getPosition(vid)
        x, y, yaw = centre_pose(fx, fy, libsumo.vehicle.getAngle(vid), spec.length)
        actors[vid] = Actor(
            id=vid,
            kind="ego" if vid == ego else spec.kind,
            x=x,
            y=y,
            yaw=yaw,
            length=spec.length,
            width=spec.width,
            height=spec.height,
            speed=libsumo.vehicle.getSpeed(vid),
            mesh_id=spec.mesh_id,
        )
    others = tuple(a for vid, a in actors.items() if vid != ego)
    return Frame(time=time, ego=actors[ego], others=others)


def run_sumo(
    params: RoadParams,
    vehicles: Sequence[VehicleSpec],
    *,
    duration: float,
    step: float = 0.1,
    seed: int = 0,
    ego: str = "ego",
    provenance: dict[str, str] | None = None,
) -> Scenario:
    """Simulates `vehicles` on the road for `duration` seconds and records every step.

    Frames are at t = 0, step, 2 step, ... up to duration; the first shows every vehicle at
    its insertion place. A vehicle that drives off the road's end leaves the later frames;
    the recording stops when the ego does. Raises ValueError for bad arguments and for a
    vehicle SUMO refuses to insert (too close to another), RuntimeError when SUMO fails.
    """
    _check(params, vehicles, ego, duration, step)
    import libsumo

    specs = {v.id: v for v in vehicles}
    frames: list[Frame] = []
    with tempfile.TemporaryDirectory(prefix="occbench-sumo-") as tmp:
        _start(libsumo, build_network(params, Path(tmp)), step, seed)
        try:
            _insert(libsumo, vehicles)
            for i in range(math.floor(duration / step + 1e-9) + 1):
                libsumo.simulationStep()
                present = set(libsumo.vehicle.getIDList())
                if i == 0 and present != set(specs):
                    missing = sorted(set(specs) - present)
                    raise ValueError(
                        f"SUMO could not insert {missing} where asked (too close to another vehicle?)"
                    )
                if ego not in present:
                    break
                frames.append(_frame(libsumo, present, specs, ego, round(i * step, 9)))
        finally:
            libsumo.close()
    info = {"sumo_version": _sumo_version(), "step": repr(float(step)), **(provenance or {})}
    return Scenario(
        straight_two_way_road(params), tuple(frames), seed=int(seed), backend="sumo", provenance=info
    )


def _sumo_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("eclipse-sumo")
    except PackageNotFoundError:
        return "unknown"
