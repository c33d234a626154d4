"""The straight two-way road of the paper's scenarios, as lanes in the world frame."""

from __future__ import annotations

from scene.model import Lane, Road, RoadParams


def straight_two_way_road(params: RoadParams | None = None) -> Road:
    """A road along +x from x = 0 to x = length, centred on y = 0, right-hand traffic.

    Lanes `east_i` run towards +x on the right (y < 0), lanes `west_i` towards -x on the left
    (y > 0); i counts outwards from the centre line, so `east_0` and `west_0` are the pair an
    overtaking car crosses between. Lane centres lie at y = -/+(i + 1/2) * lane_width.
    """
    params = params or RoadParams()
    w, length = params.lane_width, params.length
    lanes = []
    for i in range(params.lanes_per_direction):
        offset = (i + 0.5) * w
        lanes.append(Lane(f"east_{i}", ((0.0, -offset), (length, -offset)), w))
        lanes.append(Lane(f"west_{i}", ((length, offset), (0.0, offset)), w))
    return Road(params, tuple(lanes))
