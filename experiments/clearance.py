"""The collision-clearance check of the paper's Fig. 1: does a cloud tell the planner the
truth about the room beside a car?

Footprint: the oriented box of a cloud's points on the ground plane (completion.baselines'
L-shape fit), from the points alone, in the world frame.

Paths: the ego drives straight, parallel to the target's heading, its centre line at a
lateral offset from the target's centre (metres, positive to the target's left). Over a long
horizon such a path meets the box exactly when the ego's band [offset - w/2, offset + w/2]
(w: the ego's width) overlaps the footprint's lateral extent, so the clearance is the gap
between the two (negative: the overlap). The study asks it of "keep lane" (the ego's own
offset) and of passes on both sides at gaps of 0.1 to 0.6 m inside and outside the true
vehicle's side, half of which really collide. A cloud is false-safe on a path when it says clear (gap
> 0) and the true footprint collides.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from completion.baselines import fitted_box
from scene.pose import heading_axes

# m, around the true side; no 0: a path that only touches the car is neither case
PASS_GAPS = tuple(float(g) for g in np.round(np.linspace(-0.6, 0.6, 13), 3) if g != 0)
TOUCH = 1e-6  # m: gaps within this of zero are rounding, not contact


@dataclass(frozen=True)
class Footprint:
    """centre (2,) world xy, metres; axes (2, 2) rows = length and width directions; length, width m."""

    centre: np.ndarray
    axes: np.ndarray
    length: float
    width: float

    def corners(self) -> np.ndarray:
        """(4, 2) world xy."""
        half = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * (self.length / 2, self.width / 2)
        return self.centre + half @ self.axes


def footprint(points_world: np.ndarray) -> Footprint:
    """The footprint of a cloud (n, 3), world frame, metres, from its points alone."""
    centre, axes, size, _, _ = fitted_box(points_world)
    return Footprint(centre, axes, float(size[0]), float(size[1]))


def true_footprint(x: float, y: float, yaw: float, length: float, width: float) -> Footprint:
    return Footprint(np.array([x, y]), heading_axes(yaw), length, width)


def lateral_extent(fp: Footprint, origin: np.ndarray, yaw: float) -> tuple[float, float]:
    """The footprint's extent (lo, hi) across the heading `yaw`, measured from `origin` (2,)."""
    left = heading_axes(yaw)[1]
    offsets = (fp.corners() - origin) @ left
    return float(offsets.min()), float(offsets.max())


def clearance(fp: Footprint, origin: np.ndarray, yaw: float, offset: float, ego_width: float) -> float:
    """Gap (m) between the ego's band at `offset` across heading `yaw` from `origin` and the
    footprint; negative when they overlap."""
    lo, hi = lateral_extent(fp, origin, yaw)
    band_lo, band_hi = offset - ego_width / 2, offset + ego_width / 2
    if band_hi <= lo:
        return lo - band_hi
    if band_lo >= hi:
        return band_lo - hi
    return -min(band_hi - lo, hi - band_lo)


@dataclass(frozen=True)
class ClearanceResult:
    length_error: float  # m, estimated footprint length minus the true one
    width_error: float
    keep_lane_error: float  # m, estimated minus true clearance of the ego's own lane
    pass_error: float  # m, mean absolute clearance error over the passing paths
    false_safe: float  # share of truly colliding passing paths the cloud calls clear
    paths_colliding: int


def check(
    points_world: np.ndarray, truth: Footprint, target_yaw: float, ego_offset: float, ego_width: float
) -> ClearanceResult:
    """The clearance check of one cloud against the true footprint (module docstring);
    ego_offset: the ego's centre line across the target's heading, from the target's centre."""
    estimate = footprint(points_world)
    origin = truth.centre
    offsets = [ego_offset]
    for side in (1.0, -1.0):
        edge = truth.width / 2 + ego_width / 2
        offsets += [side * (edge + g) for g in PASS_GAPS]
    true_gap = np.array([clearance(truth, origin, target_yaw, o, ego_width) for o in offsets])
    est_gap = np.array([clearance(estimate, origin, target_yaw, o, ego_width) for o in offsets])
    colliding = true_gap[1:] < -TOUCH
    false_safe = float(((est_gap[1:] > TOUCH) & colliding).sum() / max(1, colliding.sum()))
    return ClearanceResult(
        estimate.length - truth.length,
        estimate.width - truth.width,
        float(est_gap[0] - true_gap[0]),
        float(np.abs(est_gap[1:] - true_gap[1:]).mean()),
        false_safe,
        int(colliding.sum()),
    )
