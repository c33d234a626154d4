"""From a caller's partial cloud to the generator's three input scales, and back.

Frames: the caller gives points (n, 3) in metres with the vehicle's axes (x forward, y left,
z up) and the origin anywhere. The model works in a normalised frame taken from the partial
cloud itself, never from ground truth: centred on the middle of its bounding box and divided
by its largest distance from there, so the partial fits the unit sphere (the paper's way), or
by a fixed length (the model config's `unit`, metres), so the model sees sizes as they are.

Scales (PF-Net's multi-resolution input; the paper's pipeline n -> 1024 -> 512):
- the largest is the partial cloud itself at `scales[0]` points: a seeded uniform subset when
  it has more, every point repeated in turn when it has fewer;
- the second is the sampler's `scales[1]` points of the whole cloud, the third the sampler's
  `scales[2]` points of the second.
A cloud with fewer points than a scale (the paper's method fails below 1024) keeps all of
its points at that scale, repeated in turn to fill it: the encoders max-pool over points, and
batch normalisation is per point at inference, so repeats change nothing they compute.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from completion.sampling import cell_ifps, ifps, ifps_reference

MIN_POINTS = 32  # below this a partial cloud holds too little of a vehicle to complete
MAX_COORDINATE = 1e9  # m: farther than any map frame puts a car (UTM northings are below 1e7)

# Each sampler takes (points, k, first) and returns k indices; `first` marks the n -> 1024
# stage, where PF-Net's own sampler starts from index 0 (RAN=True) rather than 1.
_SAMPLER_FUNCTIONS = {
    "cell_ifps": lambda points, k, first: cell_ifps(points, k),
    "ifps": lambda points, k, first: ifps(points, k, start=0 if first else 1),
    "ifps_reference": lambda points, k, first: ifps_reference(points, k, ran=first),
}
SAMPLERS = tuple(_SAMPLER_FUNCTIONS)


def check_sampler(sampler: str) -> str:
    """The sampler's name if it is one of SAMPLERS, else a ValueError listing them."""
    if sampler not in _SAMPLER_FUNCTIONS:
        raise ValueError(f"unknown sampler {sampler!r}; choose from {SAMPLERS}")
    return sampler


def bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) corners (3,) of the bounding box of (n, 3) points. numpy reduces an (n, 3)
    array along its first axis about ten times slower than a contiguous (3, n) one, and this
    sits on the paper's t1 path."""
    columns = np.ascontiguousarray(points.T)
    return columns.min(axis=1), columns.max(axis=1)


def diagonal(points: np.ndarray) -> float:
    """Length of the bounding box's diagonal of (n, 3) points, in their units (bounds' speed:
    np.ptp along the first axis took about 0.2 ms for a 10048-point car)."""
    lo, hi = bounds(points)
    return float(np.linalg.norm(hi - lo))


def check_points(points, name: str = "points") -> np.ndarray:
    """points as a finite (n, 3) float64 array (n may be 0); ValueError naming the problem
    otherwise (a wrong shape, a non-number, the first NaN or infinite point)."""
    try:
        array = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (n, 3) array of numbers") from None
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got {array.shape}")
    if not np.isfinite(array).all():
        bad = ~np.isfinite(array).all(axis=1)
        raise ValueError(f"{name} has NaN or infinite coordinates (point {int(np.flatnonzero(bad)[0])})")
    return array


def check_cloud(points, name: str = "points") -> np.ndarray:
    """points as a (n, 3) float64 array that completion can take (check_points, at least
    MIN_POINTS, within MAX_COORDINATE, not all one point); ValueError naming the problem."""
    array = check_points(points, name)
    if len(array) < MIN_POINTS:
        points = f"{len(array)} point" + ("" if len(array) == 1 else "s")
        raise ValueError(f"{name} has {points}; completion needs at least {MIN_POINTS}")
    lo, hi = bounds(array)
    if max(abs(lo).max(), abs(hi).max()) > MAX_COORDINATE:
        raise ValueError(
            f"{name} has coordinates up to {max(abs(lo).max(), abs(hi).max()):.3g}: more than "
            f"{MAX_COORDINATE:.0e} m from the origin is not a vehicle in metres"
        )
    if (hi - lo).max() == 0:
        raise ValueError(f"{name}: all {len(array)} points coincide")
    return array


@dataclass(frozen=True)
class Normalisation:
    """caller frame -> model frame: (points - centre) / scale. centre (3,) metres, scale metres."""

    centre: np.ndarray
    scale: float

    @classmethod
    def of(cls, points: np.ndarray, unit: float = 0.0) -> Normalisation:
        """Centred on the points' bounding box; scaled by `unit` metres, or by the points'
        largest distance from the centre when unit is 0 (the paper's way: then a partial that
        is a small piece of a car looks as large as a whole car to the model)."""
        lo, hi = bounds(points)
        centre = (lo + hi) / 2
        if unit > 0:
            return cls(centre, float(unit))
        offset = points - centre
        radius = float(np.sqrt(np.einsum("ij,ij->i", offset, offset).max()))
        if radius == 0:
            raise ValueError(
                f"all {len(points)} points of the partial cloud coincide: there is no size to scale by"
            )
        return cls(centre, radius)

    def to_model(self, points: np.ndarray) -> np.ndarray:
        return ((points - self.centre) / self.scale).astype(np.float32)

    def to_caller(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points, dtype=np.float64) * self.scale + self.centre


def _fill(points: np.ndarray, count: int) -> np.ndarray:
    """All of points, repeated in turn up to count."""
    return points[np.arange(count) % len(points)]


def sample(points: np.ndarray, k: int, sampler: str, *, first: bool) -> np.ndarray:
    """k of the points by `sampler` (SAMPLERS); `first` marks the n -> 1024 stage, where PF-Net's
    own sampler starts from index 0 (RAN=True) rather than 1."""
    # np.take: four times faster than points[indices] on (n, 3) rows, on the paper's t1 path
    return np.take(points, _SAMPLER_FUNCTIONS[check_sampler(sampler)](points, k, first), axis=0)


def input_scales(
    points: np.ndarray, scales: tuple[int, int, int], sampler: str, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three scales (scales[i], 3) of a normalised float32 cloud (module docstring)."""
    check_sampler(sampler)
    n = len(points)
    if n > scales[0]:
        largest = points[np.sort(rng.choice(n, scales[0], replace=False))]
    else:
        largest = _fill(points, scales[0])
    middle = sample(points, scales[1], sampler, first=True) if n > scales[1] else _fill(points, scales[1])
    unique = min(n, scales[1])
    if unique > scales[2]:
        smallest = sample(middle[:unique], scales[2], sampler, first=False)
    else:
        smallest = _fill(middle[:unique], scales[2])
    return largest, middle, smallest
