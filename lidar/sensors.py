"""LiDAR sensor specifications and the presets of design.md section 5.

Angles in radians, ranges and heights in metres. Elevation 0 is horizontal, positive up;
azimuth runs counter-clockwise from the ego's forward axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorSpec:
    """A spinning LiDAR: one ring per elevation, `columns` azimuths per revolution.

    range_noise: Gaussian standard deviation of each range, metres; dropout: chance that a
    return is lost; mount_height: sensor centre above the ground, metres; mount_x: ahead of
    the ego's footprint centre, metres.
    """

    name: str
    elevations: tuple[float, ...]
    columns: int
    max_range: float
    range_noise: float = 0.0
    dropout: float = 0.0
    mount_height: float = 1.73
    mount_x: float = 0.0

    def __post_init__(self) -> None:
        if not self.elevations or not all(math.isfinite(e) and abs(e) < math.pi / 2 for e in self.elevations):
            raise ValueError(f"sensor {self.name!r}: elevations must be finite angles within (-pi/2, pi/2)")
        if self.columns < 1:
            raise ValueError(f"sensor {self.name!r}: columns must be at least 1, got {self.columns}")
        if not (self.max_range > 0 and math.isfinite(self.max_range)):
            raise ValueError(f"sensor {self.name!r}: max_range must be positive, got {self.max_range}")
        if not self.range_noise >= 0:
            raise ValueError(f"sensor {self.name!r}: range_noise must be >= 0, got {self.range_noise}")
        if not 0 <= self.dropout < 1:
            raise ValueError(f"sensor {self.name!r}: dropout must lie in [0, 1), got {self.dropout}")
        if not self.mount_height > 0:
            raise ValueError(f"sensor {self.name!r}: mount_height must be positive, got {self.mount_height}")

    @property
    def top_elevation(self) -> float:
        """The highest beam's elevation above the horizontal (radians): above it the sensor
        shows nothing."""
        return max(self.elevations)

    @property
    def azimuth_step(self) -> float:
        return 2 * math.pi / self.columns

    def range_errors(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """(count,) float64 metres: one draw of the sensor's Gaussian range error per return.
        A sensor without range noise gives zeros and draws nothing, so that what else is drawn
        from `rng` after it stays what the same seed gives."""
        if self.range_noise > 0:
            return rng.normal(0.0, self.range_noise, count)
        return np.zeros(count)

    def directions(self, rays: np.ndarray | None = None) -> np.ndarray:
        """(r, 3) unit ray directions in the sensor frame, ring-major; all rings * columns of
        them, or those of the ray indices `rays`."""
        if rays is None:
            rays = np.arange(len(self.elevations) * self.columns)
        el = np.asarray(self.elevations)[rays // self.columns]
        az = (rays % self.columns) * self.azimuth_step
        return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)


def _uniform(low_deg: float, high_deg: float, count: int) -> tuple[float, ...]:
    return tuple(float(v) for v in np.radians(np.linspace(low_deg, high_deg, count)))


PRESETS: dict[str, SensorSpec] = {
    "vlp16": SensorSpec("vlp16", _uniform(-15.0, 15.0, 16), 1800, 100.0, 0.03, mount_height=1.9),
    "hdl32": SensorSpec("hdl32", _uniform(-30.67, 10.67, 32), 2250, 100.0, 0.02, mount_height=1.9),
    # KITTI's HDL-64E, 1.73 m above the ground
    "hdl64": SensorSpec("hdl64", _uniform(-24.8, 2.0, 64), 4500, 120.0, 0.02, mount_height=1.73),
    "os1-128": SensorSpec("os1-128", _uniform(-22.5, 22.5, 128), 2048, 120.0, 0.015, mount_height=1.9),
}


def sensor(name: str) -> SensorSpec:
    """A preset by name (vlp16, hdl32, hdl64, os1-128)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown sensor {name!r}; choose from {sorted(PRESETS)}") from None
