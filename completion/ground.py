"""The road's returns in a partial cloud, which completion leaves out.

A car cut out of a real scan by its box (a detector's, an annotator's: its bottom on the road)
holds the road beside and under the car as well: on the real-car views of `occbench bench
completion` the scan's returns inside the true box widened by 0.2 m add a median 1% to the
car's own points, one view in ten 23% or more (`--real-crop`). PF-Net never saw them in
training, and with them the default completion put 4-7% of its points more than 10 cm outside
the car and made 115 of 151 extents that the car's own returns span more than 5 cm worse
(docs/history/completion.md, "The road in a box crop"). So they go before the completion
starts, where a layer at the bottom of the cloud holds them:

- With the ground's height known (`ground`, the same that holds predictions above the road):
  every point less than ROAD_LAYER above it (or below it). That takes a tyre's last
  centimetres too. Until session 32 the layer went only where it held twice the points a
  centimetre of the BODY_SLAB above it and 12 points more, to keep those; but a
  crop whose road is a few rings (a median view's 1%) holds no dense layer, and its road then
  stayed: on the real-car views with `--real-crop 0.2`, 62 of 151 spanned extents made more
  than 5 cm worse, against 32 with every low point taken, the same as on the car's own returns,
  whose errors it also lowered (docs/history/completion.md, "Every return near a known ground is the road's").
- Without it: a layer BLIND_LAYER thick at the cloud's very bottom that holds ROAD_RATIO times
  the points a centimetre of the slab above it and ROAD_SHARE of the cloud (ROAD_MIN points)
  more, in a cloud reaching CAR_ABOVE above it (a roof seen alone over another car is as
  flat); then every point less than ROAD_LAYER above the layer's median height. A car's own
  bottom (tyres, sills) is never that flat and dense: on 576 real-car and procedural views
  without the road this test took none of the car's points, and on 3072 of the training
  sets' partials none. A layer that is not dense stays whole, road and all: without the
  ground, a tyre's last centimetres and a car's low parts seen under an occluder look the same
  from a few points as the road's.

Given the scan's other returns but not the ground (a raw scan's caller rarely knows the
road's height in the car's frame), the completion takes the height of the road those returns
show (`ground_from_scan`) and goes on as if told it: the lowest flat slab of returns around
the car, below its bottom, with nothing standing on it (on the real-car views 2 of 72 behind
occluders, their road returns taken away, would otherwise have taken an occluder's ring at
0.45 and 0.83 m for the road; with the check, none). Where the returns show no road, the
ground stays unknown. Like a told ground it is one height in the car's frame; on a sloped road
it is the road's lowest around the car, which errs low: less of a crop's road is taken, and
none of the car. On the real-car views told the sensor and the other returns but not
the ground, the road's height was found in 97% of the self-occluded views and 90% of those
behind occluders, within 1.3 mm with the sensor's range noise on those returns (the road is
seen a few degrees down, so a range error moves its height by a tenth of itself; the slab's
median takes the rest), and a box crop 0.2 m wide completed as the car's own returns
(docs/history/completion.md, "The ground the scan shows (session 33)").
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from completion.consistency import ScanContext
from completion.inputs import MIN_POINTS
from completion.nearest import NearestTree

ROAD_LAYER = 0.05  # m above the ground: returns this low are the road's (roughness, range noise)
BLIND_LAYER = 0.06  # m: the bottom slab searched for the road without the ground's height
BODY_SLAB = 0.12  # m: the slab above it, whose density a road layer must exceed
ROAD_RATIO = 3.0  # times the slab's points a centimetre that make a layer the road's
ROAD_SHARE = 0.02  # of the cloud: the road's excess over the slab, at least ROAD_MIN points
ROAD_MIN = 24
LOW_QUANTILE = 0.005  # the cloud's bottom, past a stray return below it
CAR_ABOVE = 1.0  # m: how far above a road found without the ground the cloud must reach
# The ground estimated from the scan's other returns (`ground_from_scan`): those within NEAR
# of the cloud's footprint, no higher than ABOVE_BOTTOM over the cloud's bottom; the lowest
# slab GROUND_SLAB thick among them holding GROUND_MIN returns, at most ON_SHARE of them with
# another return OVER_GAP to OVER_GAP + OVER_REACH right above
NEAR = 8.0  # m horizontally from the cloud's bounding box
ABOVE_BOTTOM = 0.1  # m: the road may lie this far above the cloud's bottom (range noise, a tyre's rubber)
GROUND_SLAB = 0.1  # m
GROUND_MIN = 10
OVER_GAP = 0.05  # m
OVER_REACH = 0.5  # m
ON_SHARE = 0.2


def road_returns(points: np.ndarray, ground: float | None = None) -> np.ndarray:
    """(n,) bool: the points of a checked partial (n, 3) (metres, z up; completion.inputs.
    check_cloud) that are the road's returns, not the car's (module docstring): with `ground`
    (z, metres), every point less than ROAD_LAYER above it; without, a layer at the cloud's
    bottom dense like a road, where there is one; else none."""
    z = points[:, 2]
    if ground is None:
        bottom = _bottom(z)
        layer = z <= bottom + BLIND_LAYER
        # a car seen over another may show its roof alone, as flat and dense as a road
        if z.max() - bottom < CAR_ABOVE or not _dense(z, layer, bottom + BLIND_LAYER, BLIND_LAYER):
            return np.zeros(len(points), dtype=bool)
        return z < float(np.median(z[layer])) + ROAD_LAYER
    return z < ground + ROAD_LAYER


def ground_from_scan(cloud: np.ndarray, scan: np.ndarray) -> float | None:
    """The ground's height (z, metres) under a car's checked cloud (n, 3) that the scan's
    other returns (m, 3; same frame, z up) show, or None where they show no road: the median
    height of the lowest slab GROUND_SLAB thick among the returns within NEAR of the cloud's
    footprint box, no higher than ABOVE_BOTTOM over the cloud's bottom (a car stands on the
    road), that holds GROUND_MIN returns with nothing standing on them: at most ON_SHARE of
    them with another return up to OVER_REACH right above (a beam's ring across an occluder's
    side is as flat a line as one across the road, but the next beams hit the same side above
    it; what stands on the road hides the road under it)."""
    lo, hi = cloud[:, :2].min(axis=0), cloud[:, :2].max(axis=0)
    off = np.maximum(np.maximum(lo - scan[:, :2], scan[:, :2] - hi), 0.0)
    around = scan[np.einsum("ij,ij->i", off, off) <= NEAR * NEAR]
    if len(around) < GROUND_MIN:
        return None
    low_down = around[around[:, 2] <= _bottom(cloud[:, 2]) + ABOVE_BOTTOM]
    low_down = low_down[np.argsort(low_down[:, 2], kind="stable")]
    z = low_down[:, 2]
    tree = NearestTree(around)
    # for each return, the returns in the slab that starts at it
    ends = np.searchsorted(z, z + GROUND_SLAB, side="right")
    tried_to = 0
    for start in np.flatnonzero(ends - np.arange(len(z)) >= GROUND_MIN):
        if start < tried_to:
            continue  # within a slab already found to stand under something
        slab = low_down[start : ends[start]]
        # a return within OVER_REACH / 2 of the point OVER_GAP + OVER_REACH / 2 above each one: one
        # standing on it, OVER_GAP to OVER_GAP + OVER_REACH up (a ball OVER_REACH across, not a column)
        probe = slab + np.array([0.0, 0.0, OVER_REACH / 2 + OVER_GAP])
        _, d = tree.k_nearest(probe, 1, upper_bound=OVER_REACH / 2)
        if np.isfinite(d[:, 0]).mean() <= ON_SHARE:
            return float(np.median(slab[:, 2]))
        tried_to = ends[start]
    return None


def _bottom(z: np.ndarray) -> float:
    """The cloud's bottom (m): its heights' (n,) LOW_QUANTILE, past a stray return below it."""
    low = int(LOW_QUANTILE * (len(z) - 1))
    return float(np.partition(z, low)[low])  # np.quantile interpolates, at 7x the time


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
