"""Angular windows: the directions, seen from the sensor, in which a target can be hit."""

from __future__ import annotations

import math

import numpy as np

from lidar.sensors import SensorSpec
from scene.model import Actor

MARGIN = 0.002  # rad added on every side, so that rays grazing the box are kept


def angular_window(origin: np.ndarray, actor: Actor, sensor: SensorSpec) -> tuple[float, float, float, float]:
    """(az_lo, az_hi, el_lo, el_hi), radians, world frame: the bounds of the actor's box seen
    from `origin` ((3,) metres), elevations clipped to the sensor's field of view. The azimuths
    are unwrapped around the direction of the actor's centre, so az_lo < az_hi always."""
    corners = np.array(
        [
            [sx * actor.length / 2, sy * actor.width / 2, z]
            for sx in (-1, 1)
            for sy in (-1, 1)
            for z in (0.0, actor.height)
        ]
    )
    rel = actor.to_world(corners) - origin
    az = np.arctan2(rel[:, 1], rel[:, 0])
    centre = math.atan2(actor.y - origin[1], actor.x - origin[0])
    az = centre + (az - centre + math.pi) % (2 * math.pi) - math.pi
    el = np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1]))
    el_lo = max(float(el.min()), min(sensor.elevations))
    el_hi = min(float(el.max()), sensor.top_elevation)
    return float(az.min()) - MARGIN, float(az.max()) + MARGIN, el_lo - MARGIN, el_hi + MARGIN


def rays_in_windows(
    sensor: SensorSpec, yaw: float, windows: list[tuple[float, float, float, float]]
) -> np.ndarray:
    """Indices (ring-major, as SensorSpec.directions) of the sensor's rays, for an ego of
    heading `yaw`, that point into at least one of `windows`."""
    az = yaw + np.arange(sensor.columns) * sensor.azimuth_step
    el = np.asarray(sensor.elevations)
    chosen = np.zeros((len(el), sensor.columns), dtype=bool)
    for az_lo, az_hi, el_lo, el_hi in windows:
        in_az = (az - az_lo) % (2 * math.pi) <= az_hi - az_lo
        in_el = (el >= el_lo) & (el <= el_hi)
        chosen |= in_el[:, None] & in_az[None, :]
    return np.flatnonzero(chosen.ravel())
