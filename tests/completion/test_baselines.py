"""completion.baselines: the footprint fit a planner takes from a cloud."""

from pathlib import Path

import numpy as np

import completion.baselines as baselines

# A wagon 1.89 m wide, 51 m ahead and 90% hidden, seen from behind (its roof and rear as rings
# across y) and completed (random traffic, seed 5, weights fine-tuned at a fixed unit in
# session 18): every tenth point of partial + prediction, vehicle frame, metres, true heading 0.
WAGON = Path(__file__).parent / "data" / "wagon_seen_from_behind_completed.npy"


def _heading_and_size(points):
    _, axes, size, _, _ = baselines.fitted_box(points)
    degrees = float(np.degrees(np.arctan2(axes[0][1], axes[0][0]))) % 180.0
    return min(degrees, 180.0 - degrees), size


def test_a_heading_whose_rectangle_is_far_too_large_is_not_the_cars(monkeypatch):
    cloud = np.load(WAGON).astype(np.float64)
    off, size = _heading_and_size(cloud)
    assert off < 6.0 and size[1] < 2.1  # a footprint along the car, about its width
    # by the closeness alone, the rings and the prediction's scatter line up 26 degrees off,
    # in a rectangle 1.6 times the smallest one's area: 3.3 m wide
    monkeypatch.setattr(baselines, "FIT_AREA_SLACK", np.inf)
    off, size = _heading_and_size(cloud)
    assert off > 20.0 and size[1] > 3.0
