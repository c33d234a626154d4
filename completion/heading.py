"""The caller's heading refined by the partial's own footprint: complete(..., align=True).

Completion assumes vehicle axes (x forward, y left, z up): the symmetric completion mirrors
the partial about a plane y = c, and PF-Net learned cars whose length runs along x. A heading
taken from a detector's box is off by a degree or more, and the mirror image of a side turned
by d lies 2d off the true far side, its ends d L across off it for a car L long. On the
real-car views of `real_car_rows(..., 3)` turned by 2 degrees, the default completion's width
error seen self-occluded at 10048 points went from 0.053 to 0.096 m (the raw partial's 0.057),
at 5 degrees to 0.22 m (docs/history/completion.md). Aligned, completion runs in the frame of the partial's
fitted footprint (completion.baselines.fitted_box, the L-shape fit a planner makes), turned
by at most MAX_ALIGN, and the prediction is turned back into the caller's frame. That fit
errs too: on those views by 0.4-0.5 degrees on average for a car seen alone and 1.2-1.5
degrees behind occluders, so for a heading known exactly (a simulator's, the benchmark's)
aligning costs a little, and for one off by 2 degrees or more it wins (docs/history/completion.md). Short
partials are turned too: keeping the caller's heading for a footprint under 3 m helped only
in an exact frame, and 5 degrees off it cost more than it saved (docs/history/completion.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from completion.baselines import fitted_box
from completion.consistency import ScanContext

MAX_ALIGN = math.radians(10.0)  # a larger turn is the fit's misfit (or its 90-degree ambiguity)


@dataclass(frozen=True, eq=False)
class Turn:
    """A turn about the vertical through `centre` (3,), its z ignored: `angle` (radians,
    counter-clockwise seen from above) takes the caller's frame to the aligned one."""

    angle: float
    centre: np.ndarray

    def _turned(self, points: np.ndarray, angle: float) -> np.ndarray:
        c, s = math.cos(angle), math.sin(angle)
        out = np.array(points, dtype=np.float64, copy=True).reshape(-1, 3)
        x, y = out[:, 0] - self.centre[0], out[:, 1] - self.centre[1]
        out[:, 0] = self.centre[0] + c * x - s * y
        out[:, 1] = self.centre[1] + s * x + c * y
        return out

    def forward(self, points: np.ndarray) -> np.ndarray:
        """points (n, 3), the caller's frame -> the aligned frame (a copy)."""
        return self._turned(points, self.angle)

    def back(self, points: np.ndarray) -> np.ndarray:
        """points (n, 3), the aligned frame -> the caller's frame (a copy)."""
        return self._turned(points, -self.angle)

    def context(self, context: ScanContext | None) -> ScanContext | None:
        """The context in the aligned frame: the sensor and the scan turned; the ground's
        height and the beam's elevation do not change under a turn about the vertical."""
        if context is None:
            return None
        return replace(
            context,
            sensor=None if context.sensor is None else self.forward(context.sensor)[0],
            scan=None if context.scan is None else self.forward(context.scan),
        )


def alignment(cloud: np.ndarray) -> Turn:
    """The Turn that takes a checked partial (n, 3) (completion.inputs.check_cloud) to the
    frame of its fitted footprint, about its mean: minus the heading of the footprint's length
    (either way along it), or no turn where that exceeds MAX_ALIGN (a partial whose longer
    extent is its width, a front seen alone, says nothing of the heading)."""
    axes = fitted_box(cloud)[1]
    heading = (math.atan2(axes[0, 1], axes[0, 0]) + math.pi / 2) % math.pi - math.pi / 2
    centre = cloud.mean(axis=0)
    return Turn(-heading if abs(heading) <= MAX_ALIGN else 0.0, centre)
