"""One revolution of a LiDAR on the ego, cast into the world of a scenario frame."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lidar.casters import GROUND, Caster
from lidar.sensors import SensorSpec
from lidar.windows import angular_window, rays_in_windows
from scene.model import Frame
from scene.pose import yaw_matrix

MISS = "miss"
DROPPED = "dropped"


@dataclass(frozen=True, eq=False)
class Scan:
    """Every ray of one revolution.

    label: (r,) str: the actor id hit, "ground", "miss" (nothing within range) or "dropped"
        (a return lost to the sensor's dropout); ring: (r,) int ring index (elevation order);
    range: (r,) metres from the sensor, NaN where nothing returned;
    points_world, points_sensor: (r, 3) metres, NaN where nothing returned; the sensor frame
        is x forward along the ego, z up, at the sensor's centre.
    origin: (3,) the sensor's position, world frame; yaw: the ego's yaw;
    ray: (r,) int index of each ray in the whole revolution (ring-major, SensorSpec.directions).
    """

    label: np.ndarray
    ring: np.ndarray
    range: np.ndarray
    points_world: np.ndarray
    points_sensor: np.ndarray
    origin: np.ndarray
    yaw: float
    ray: np.ndarray

    def of(self, actor_id: str) -> np.ndarray:
        """Points (k, 3) of one actor, world frame."""
        return self.points_world[self.label == actor_id]


def sensor_origin(frame: Frame, sensor: SensorSpec) -> np.ndarray:
    ego = frame.ego
    return ego.to_world(np.array([[sensor.mount_x, 0.0, sensor.mount_height]]))[0]


def scan(
    world: Caster, frame: Frame, sensor: SensorSpec, *, seed: int = 0, targets: Sequence[str] | None = None
) -> Scan:
    """Casts one revolution of `sensor` from the ego of `frame` (placed in `world` first).

    The ego's own body is left out of the world, as a real pipeline removes its returns.
    Range noise and dropout are drawn from `seed` for every ray of the revolution, so a ray
    gets the same noise whichever rays are cast. With `targets` (actor ids), only the rays
    pointing into those actors' angular windows are cast: the same returns on the targets as
    the whole revolution, for a fraction of the rays.
    """
    world.set_frame(frame, exclude=(frame.ego.id,))
    origin = sensor_origin(frame, sensor)
    rotation = yaw_matrix(frame.ego.yaw)
    total = len(sensor.elevations) * sensor.columns
    if targets is None:
        rays = np.arange(total)
    else:
        actors = {a.id: a for a in frame.others}
        unknown = sorted(set(targets) - set(actors))
        if unknown:
            raise ValueError(f"no targets {unknown} in the frame; its other actors are {sorted(actors)}")
        windows = [angular_window(origin, actors[t], sensor) for t in targets]
        rays = rays_in_windows(sensor, frame.ego.yaw, windows)
    directions = sensor.directions(rays) @ rotation.T
    body, fraction = world.cast(
        np.broadcast_to(origin, directions.shape), origin + directions * sensor.max_range
    )
    hit = body >= 0
    ranges = np.where(hit, fraction * sensor.max_range, np.nan)
    rng = np.random.default_rng(seed)
    ranges = ranges + sensor.range_errors(total, rng)[rays]
    names = np.full(max(world.labels) + 2, MISS, dtype=object)  # slot 0 for body -1
    for body_id, name in world.labels.items():
        names[body_id + 1] = name
    labels = names[body + 1]
    if sensor.dropout > 0:
        lost = hit & (rng.random(total)[rays] < sensor.dropout)
        labels[lost] = DROPPED
        ranges[lost] = np.nan
    points_world = origin + directions * ranges[:, None]
    points_sensor = (points_world - origin) @ rotation
    rings = rays // sensor.columns
    return Scan(labels.astype(str), rings, ranges, points_world, points_sensor, origin, frame.ego.yaw, rays)


__all__ = ["DROPPED", "GROUND", "MISS", "Scan", "scan", "sensor_origin"]
