"""The backend-neutral scenario model: road, actors, frames, scenario.

Units and frames follow design.md: metres, seconds, radians; world frame right-handed with z
up and yaw counter-clockwise from +x. An actor's pose is the centre of its footprint on the
ground. Every class is a frozen dataclass that checks its values when built (and stores
numbers as floats), so a scenario read from a file is as valid as one made by a simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import pairwise

from scene import pose


def _text(name: str, value: str) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a string, got {type(value).__name__} {value!r}")
    return value


def _finite(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return float(value)


def _positive(name: str, value: float) -> float:
    value = _finite(name, value)
    if value <= 0:
        raise ValueError(f"{name} must be positive, got {value}")
    return value


def check_duration(duration: float) -> float:
    """A simulation length in seconds: a finite number >= 0, else ValueError."""
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration >= 0):
        raise ValueError(f"duration must be a finite number of seconds >= 0, got {duration!r}")
    return float(duration)


@dataclass(frozen=True)
class RoadParams:
    """A straight two-way road; defaults are SUMO's lane width and a 50 km/h limit.

    800 m, as highway-env's two-way road: SUMO overtakes through the oncoming lane only where
    the road ahead leaves room to finish (a 300 m road was too short in our runs).
    """

    length: float = 800.0  # m
    lanes_per_direction: int = 1
    lane_width: float = 3.2  # m
    speed_limit: float = 50 / 3.6  # m/s

    def __post_init__(self) -> None:
        object.__setattr__(self, "length", _positive("road length", self.length))
        object.__setattr__(self, "lane_width", _positive("lane width", self.lane_width))
        object.__setattr__(self, "speed_limit", _positive("speed limit", self.speed_limit))
        if isinstance(self.lanes_per_direction, bool) or not isinstance(self.lanes_per_direction, int):
            raise TypeError(f"lanes per direction must be an integer, got {self.lanes_per_direction!r}")
        if self.lanes_per_direction < 1:
            raise ValueError(f"lanes per direction must be at least 1, got {self.lanes_per_direction}")


@dataclass(frozen=True)
class Lane:
    """One lane: its centre line as a polyline in the direction of travel.

    centre: ((x, y), ...) metres, world frame, at least two points, ordered the way traffic
        drives.
    """

    id: str
    centre: tuple[tuple[float, float], ...]
    width: float  # m

    def __post_init__(self) -> None:
        _text("a lane id", self.id)
        if len(self.centre) < 2:
            raise ValueError(
                f"lane {self.id!r}: a centre line needs at least 2 points, got {len(self.centre)}"
            )
        object.__setattr__(
            self,
            "centre",
            tuple(
                (_finite(f"lane {self.id!r} x", x), _finite(f"lane {self.id!r} y", y)) for x, y in self.centre
            ),
        )
        object.__setattr__(self, "width", _positive(f"lane {self.id!r} width", self.width))

    @property
    def heading(self) -> float:
        """Direction of travel of the first segment, radians from +x."""
        (x0, y0), (x1, y1) = self.centre[0], self.centre[1]
        return math.atan2(y1 - y0, x1 - x0)


@dataclass(frozen=True)
class Road:
    params: RoadParams
    lanes: tuple[Lane, ...]

    def __post_init__(self) -> None:
        if not self.lanes:
            raise ValueError("a road needs at least one lane")
        ids = [lane.id for lane in self.lanes]
        if len(set(ids)) != len(ids):
            raise ValueError(f"lane ids must be unique, got {ids}")


@dataclass(frozen=True)
class Actor:
    """A vehicle at one instant.

    x, y: footprint centre, metres, world frame; yaw: heading, radians counter-clockwise from
    +x; length, width, height: metres; speed: m/s along the heading; mesh_id: resolves to the
    vehicle's mesh (scene/vehicles).
    """

    id: str
    kind: str
    x: float
    y: float
    yaw: float
    length: float
    width: float
    height: float
    speed: float
    mesh_id: str

    def __post_init__(self) -> None:
        if not _text("an actor id", self.id):
            raise ValueError("an actor needs a non-empty id")
        for name in ("kind", "mesh_id"):
            _text(f"actor {self.id!r} {name}", getattr(self, name))
        for name in ("x", "y", "yaw", "speed"):
            object.__setattr__(self, name, _finite(f"actor {self.id!r} {name}", getattr(self, name)))
        for name in ("length", "width", "height"):
            object.__setattr__(self, name, _positive(f"actor {self.id!r} {name}", getattr(self, name)))

    def to_world(self, points):
        """points (n, 3) in this actor's vehicle frame -> (n, 3) world frame, metres."""
        return pose.to_world(points, self.x, self.y, self.yaw)

    def to_vehicle(self, points):
        """points (n, 3) world frame -> (n, 3) in this actor's vehicle frame, metres."""
        return pose.to_vehicle(points, self.x, self.y, self.yaw)


@dataclass(frozen=True)
class Frame:
    """Every actor at time `time` (seconds from the scenario's start)."""

    time: float
    ego: Actor
    others: tuple[Actor, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "time", _finite("frame time", self.time))
        ids = [self.ego.id] + [a.id for a in self.others]
        if len(set(ids)) != len(ids):
            raise ValueError(f"frame at t={self.time}: actor ids must be unique, got {ids}")

    @property
    def actors(self) -> tuple[Actor, ...]:
        return (self.ego, *self.others)


@dataclass(frozen=True)
class Scenario:
    """A road and its frames in time order, with how they were made.

    backend: "sumo", "highway" or another producer's name; seed: the seed it was made with;
    provenance: free-form strings (versions, situation name, parameters).
    """

    road: Road
    frames: tuple[Frame, ...]
    seed: int
    backend: str
    provenance: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.frames:
            raise ValueError("a scenario needs at least one frame")
        times = [f.time for f in self.frames]
        if any(b <= a for a, b in pairwise(times)):
            raise ValueError("frame times must increase strictly")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise TypeError(f"seed must be an integer, got {self.seed!r}")
        if not (isinstance(self.backend, str) and self.backend):
            raise TypeError(f"backend must be the name of what made the scenario, got {self.backend!r}")
