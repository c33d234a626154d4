"""What training does to a dataset's partials so that the model learns on what inference gives
it: stray returns added, then the completion's own rules for strays and the road applied.

A dataset's partials are the car's own returns, where a real scan also holds mixed pixels
(a beam grazing the car's edge reported a range between the car and what lay behind it) and
dust or spray; and at inference the completion leaves out lone returns and the road's layer
(completion.strays, completion.ground) before the model sees the cloud, the car's own lone
returns among them. A model trained on the dataset's partials as they are never saw either.
`training_strays` adds a few strays of both kinds, some in twos (which the stray rule keeps,
so the model must learn to leave them); `as_inferred` applies the rules.

The strays are drawn more widely than the benchmark's (`occbench bench completion
--real-strays`, which pushes partial points 0.3-1.5 m along their rays): mixed pixels 0.2-2.0
m on, spray 0.3-1.0 m off the surface in any direction above the road, a third with a
companion within 0.1-0.25 m; so that the model does not learn one stray model's look.
"""

from __future__ import annotations

import numpy as np

from completion.api import car_returns
from completion.consistency import ScanContext
from completion.strays import stray_returns

MAX_STRAYS = 10  # per partial: a handful, as in a real car's scan (0.1-0.5% of 2048 points)
MIXED_REACH = (0.2, 2.0)  # m past the grazed return, along its ray
SPRAY_REACH = (0.3, 1.0)  # m off a return, in a random direction
COMPANION_SHARE = 1 / 3  # of the strays: given a second stray close by, which the rule keeps
COMPANION_REACH = (0.1, 0.25)  # m from its stray
MIXED_SHARE = 0.7  # of the strays: mixed pixels; the rest spray


def training_strays(partial: np.ndarray, sensor: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(k, 3) stray returns for one partial (n, 3) seen from `sensor` (3,), 1 <= k <= 2 *
    MAX_STRAYS (module docstring); metres, the partial's frame (the road at z = 0). A sensor
    that is not finite (a dataset without it) gives spray only."""
    partial = np.asarray(partial, dtype=np.float64)
    count = int(rng.integers(1, MAX_STRAYS + 1))
    at = partial[rng.integers(len(partial), size=count)]
    known = np.isfinite(sensor).all()
    mixed = (rng.random(count) < MIXED_SHARE) & known
    out = at.copy()
    if mixed.any():
        rays = at[mixed] - sensor
        rays /= np.maximum(np.linalg.norm(rays, axis=1, keepdims=True), 1e-9)
        reach = rng.uniform(*MIXED_REACH, int(mixed.sum()))
        # a ray going down meets the road: its mixed pixel lies between the car and the road
        down = rays[:, 2] < 0
        reach[down] = np.minimum(reach[down], at[mixed][down, 2] / -rays[down, 2])
        out[mixed] += rays * reach[:, None]
    spray = ~mixed
    if spray.any():
        out[spray] += _directions(rng, int(spray.sum())) * rng.uniform(*SPRAY_REACH, (int(spray.sum()), 1))
    companions = rng.random(count) < COMPANION_SHARE
    near = out[companions] + _directions(rng, int(companions.sum())) * rng.uniform(
        *COMPANION_REACH, (int(companions.sum()), 1)
    )
    strays = np.concatenate([out, near])
    strays[:, 2] = np.abs(strays[:, 2])  # nothing returns from below the road: spray above it
    return strays


def _directions(rng: np.random.Generator, count: int) -> np.ndarray:
    v = rng.normal(size=(count, 3))
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-9)


def as_inferred(partial: np.ndarray, sensor: np.ndarray) -> np.ndarray:
    """The points (m, 3) of a partial (n, 3) that the completion keeps for the model, by the
    completion's own cut (completion.api.car_returns): stray returns (completion.strays), then
    the road's layer told the ground z = 0 (completion.ground), left out; only the strays where
    the road's rule would leave too few (there `complete` refuses the cloud). Metres, vehicle
    frame; `sensor` (3,) may be NaN (not recorded)."""
    partial = np.asarray(partial, dtype=np.float64)
    known = sensor if np.isfinite(sensor).all() else None
    try:
        car, _, _, _ = car_returns(partial, ScanContext.of(known, 0.0))
    except ValueError:  # fewer than the completion needs above the road: it would refuse
        return partial[~stray_returns(partial)]
    return car
