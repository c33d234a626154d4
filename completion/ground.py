"""The road's returns in a partial cloud, which completion leaves out.

A car cut out of a real scan by its box (a detector's, an annotator's: its bottom on the road)
holds the road beside and under the car as well: on the real-car views of `occbench bench
completion` the scan's returns inside the true box widened by 0.2 m add a median 1% to the
car's own points, one view in ten 23% or more (`--real-crop`). PF-Net never saw them in
training, and with them the default completion put 4-7% of its points more than 10 cm outside
the car and made 115 of 151 extents that the car's own returns span more than 5 cm worse
(README, "The road in a box crop"). So they go before the completion starts, where a layer at
the bottom of the cloud holds them:

- With the ground's height known (`ground`, the same that holds predictions above the road):
  every point less than ROAD_LAYER above it (or below it). That takes a tyre's last
  centimetres too. Until session 32 the layer went only where it held twice the points a
  centimetre of the BODY_SLAB above it and 12 points more, to keep those; but a
  crop whose road is a few rings (a median view's 1%) holds no dense layer, and its road then
  stayed: on the real-car views with `--real-crop 0.2`, 62 of 151 spanned extents made more
  than 5 cm worse, against 32 with every low point taken, the same as on the car's own returns,
  whose errors it also lowered (README, "Every return near a known ground is the road's").
- Without it: a layer BLIND_LAYER thick at the cloud's very bottom that holds ROAD_RATIO times
  the points a centimetre of the slab above it and ROAD_SHARE of the cloud (ROAD_MIN points)
  more, in a cloud reaching CAR_ABOVE above it (a roof seen alone over another car is as
  flat); then every point less than ROAD_LAYER above the layer's median height. A car's own
  bottom (tyres, sills) is never that flat and dense: on 576 real-car and procedural views
  without the road this test took none of the car's points, and on 3072 of the training
  sets' partials none. A layer that is not dense stays whole, road and all: without the
  ground, a tyre's last centimetres and a car's low parts seen under an occluder look the same
  from a few points as the road's.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from completion.consistency import ScanContext
from completion.inputs import MIN_POINTS

ROAD_LAYER = 0.05  # m above the ground: returns this low are the road's (roughness, range noise)
BLIND_LAYER = 0.06  # m: the bottom slab searched for the road without the ground's height
BODY_SLAB = 0.12  # m: the slab above it, whose density a road layer must exceed
ROAD_RATIO = 3.0  # times the slab's points a centimetre that make a layer the road's
ROAD_SHARE = 0.02  # of the cloud: the road's excess over the slab, at least ROAD_MIN points
ROAD_MIN = 24
LOW_QUANTILE = 0.005  # the cloud's bottom, past a stray return below it
CAR_ABOVE = 1.0  # m: how far above a road found without the ground the cloud must reach


def road_returns(points: np.ndarray, ground: float | None = None) -> np.ndarray:
    """(n,) bool: the points of a checked partial (n, 3) (metres, z up; completion.inputs.
    check_cloud) that are the road's returns, not the car's (module docstring): with `ground`
    (z, metres), every point less than ROAD_LAYER above it; without, a layer at the cloud's
    bottom dense like a road, where there is one; else none."""
    z = points[:, 2]
    if ground is None:
        low = int(LOW_QUANTILE * (len(z) - 1))
        bottom = float(np.partition(z, low)[low])  # np.quantile interpolates, at 7x the time
        layer = z <= bottom + BLIND_LAYER
        # a car seen over another may show its roof alone, as flat and dense as a road
        if z.max() - bottom < CAR_ABOVE or not _dense(z, layer, bottom + BLIND_LAYER, BLIND_LAYER):
            return np.zeros(len(points), dtype=bool)
        return z < float(np.median(z[layer])) + ROAD_LAYER
    return z < ground + ROAD_LAYER


def _dense(z: np.ndarray, layer: np.ndarray, top: float, thickness: float) -> bool:
    """Whether `layer` (a slab `thickness` metres thick under z = top) holds ROAD_RATIO times the
    points a centimetre of the BODY_SLAB above it, and ROAD_SHARE of the cloud (ROAD_MIN points
    at least) more than that slab would put there."""
    body = ((z >= top) & (z < top + BODY_SLAB)).sum() * thickness / BODY_SLAB
    count = int(layer.sum())
    return count - body >= max(ROAD_MIN, ROAD_SHARE * len(z)) and count >= ROAD_RATIO * body


def off_road(
    cloud: np.ndarray, context: ScanContext | None
) -> tuple[np.ndarray, np.ndarray, ScanContext | None]:
    """The car's points of a checked cloud (n, 3), which of the n are the road's
    (completion.ground.road_returns, told the context's ground) and the context with those
    among its scan's other returns, where it has a scan (they are rays the scan saw through
    the space above the road). ValueError where fewer than MIN_POINTS lie above the road."""
    road = road_returns(cloud, None if context is None else context.ground)
    if not road.any():
        return cloud, road, context
    car = cloud[~road]
    if len(car) < MIN_POINTS:
        where = (
            f"less than {ROAD_LAYER} m above the ground z = {context.ground:g}"
            if context is not None and context.ground is not None
            else "in a flat layer at its bottom"
        )
        raise ValueError(
            f"{int(road.sum())} of the cloud's {len(cloud)} points lie {where} (the road's returns), "
            f"which leaves {len(car)}; completion needs at least {MIN_POINTS} of the car's"
        )
    if context is not None and context.scan is not None:
        context = replace(context, scan=np.concatenate([context.scan, cloud[road]]))
    return car, road, context
