"""Stray returns in a partial cloud, which completion leaves out.

A real LiDAR scan of a car holds returns that are not the car's surface: mixed pixels, where a
beam grazing the car's edge also hit what lies behind it and the sensor reported a range in
between, and dust, spray or rain. They lie alone, a few decimetres to metres off the car,
where the car's own returns lie on surfaces among dozens. PF-Net never saw them in training
and reads every point: ten strays in a 2048-point real-car view (`occbench bench completion
--real-strays 10`) doubled or tripled both errors and put 11-19% of the predicted points more
than 10 cm outside the car (docs/history/completion.md, "Stray returns"). So a return with no other within
STRAY_RADIUS is left out before the completion starts, and not added to the scan's returns
either: the ray to a mixed pixel did not see through the car.

Strays in twos and threes stay: taking every return with fewer than 3 others that near also
takes the lone pairs a real car shows through a window of its far side, which tell its width
(the blind self-occluded GT->Pred at 2048 points 341 -> 422 cm^2 on the benchmark's clean
views), while the strays that lone returns leave behind cost little (docs/history/completion.md).

A lone return is sometimes the car's own (a sparse ring across its far side, a corner seen past
an occluder), and the points alone do not tell it from a stray: both are a beam grazing an
edge. Leaving those out costs the heaviest occlusion bin of `occbench regress` 12-37%
(docs/history/completion.md, "Stray returns"), the price of a completion that real scans' mixed
pixels do not derail.

Where more than MAX_STRAY_SHARE of the cloud lies alone, none is taken: that is a sparse
scan (a far car, a coarse sensor), not a few strays, and its lone points are the car's. Nor
where taking them would leave fewer points than completion needs (MIN_POINTS).
"""

from __future__ import annotations

import numpy as np

from completion.inputs import MIN_POINTS
from completion.nearest import neighbour_counts

STRAY_RADIUS = 0.3  # m: a return with no other nearer than this is a stray
MAX_STRAY_SHARE = 0.05  # of the cloud: more lone returns than this are a sparse scan, all kept


def stray_returns(points: np.ndarray) -> np.ndarray:
    """(n,) bool: the points of a checked partial (n, 3) (metres; completion.inputs.check_cloud)
    that are stray returns (module docstring): no other point nearer than STRAY_RADIUS, where
    such points are at most MAX_STRAY_SHARE of the cloud and leave MIN_POINTS; else none."""
    alone = neighbour_counts(points, STRAY_RADIUS, 1) == 0
    count = int(alone.sum())
    if count > MAX_STRAY_SHARE * len(points) or len(points) - count < MIN_POINTS:
        return np.zeros(len(points), dtype=bool)
    return alone
