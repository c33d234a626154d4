"""Nearest-neighbour distances to a fixed cloud, for the completions' repeated searches, and
each point's count of near neighbours, for the stray returns completion leaves out.

The symmetric completion scores each candidate mirror plane by the distances of a mirror
image to the same cloud, about 33 searches of 512 points per vehicle; this k-d tree (C++ in
completion/sampling/native/nearest.hpp, beside the samplers' core) answers them about twice
as fast as scipy's cKDTree, with the same distances, and builds faster. Frames and units are
the caller's: only distances between points are computed.
"""

from __future__ import annotations

import numpy as np

from completion.inputs import check_points
from completion.sampling import _native


def _checked(points, name: str) -> np.ndarray:
    # the native tree takes C-contiguous float64 only, never converting
    return np.ascontiguousarray(check_points(points, name))


def _checked_bound(upper_bound) -> float:
    bound = float(upper_bound)
    if not bound > 0:
        raise ValueError(f"upper_bound must be positive, got {upper_bound!r}")
    return bound


class NearestTree:
    """A k-d tree over points (n, 3), n >= 1, any float or int dtype. `data`: those points as
    float64, a read-only view (the tree holds its own copy, so later edits of the caller's
    array would not reach it)."""

    def __init__(self, points) -> None:
        data = _checked(points, "points")
        if len(data) == 0:
            raise ValueError("points is empty (0 points): there is nothing to be near")
        self._tree = _native.NearestTree(data)
        self.data = data.view()
        self.data.flags.writeable = False  # the view only: the caller's array stays as it was

    def __len__(self) -> int:
        return len(self.data)

    def distances(self, queries, upper_bound: float = np.inf) -> np.ndarray:
        """(m,) float64: for each of queries (m, 3) the distance to its nearest point of the
        tree, +inf where none lies nearer than upper_bound (> 0; a bounded search stops there
        and answers faster), as scipy's cKDTree.query(queries, distance_upper_bound=...)[0]."""
        return self._tree.distances(_checked(queries, "queries"), _checked_bound(upper_bound))

    def k_nearest(self, queries, k: int, upper_bound: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """(indices, distances), both (m, k): for each of queries (m, 3) its k nearest points of
        the tree (1 <= k <= len(self)) nearer than upper_bound (> 0), nearest first, as indices
        into `data` (int64) and distances (float64); where fewer lie that near, the rest are
        index len(self) and distance +inf. As scipy's cKDTree.query(queries, k,
        distance_upper_bound=upper_bound) (among points at the same distance, which come first
        may differ)."""
        q = _checked(queries, "queries")
        if int(k) != k or not 1 <= k <= len(self):
            raise ValueError(f"k must be a whole number from 1 to the tree's {len(self)} points, got {k!r}")
        return self._tree.k_nearest(q, int(k), _checked_bound(upper_bound))


def neighbour_counts(points, radius: float, at_most: int) -> np.ndarray:
    """(n,) int32: for each of points (n, 3) how many other points lie nearer than radius (> 0,
    the points' units), counted up to at_most (>= 1: a point with at least that many gets
    at_most); duplicates are each other's neighbours at distance 0. A grid of cells as wide as
    the radius answers it (completion/sampling/native/neighbours.hpp), in well under a
    millisecond for a 10,000-point vehicle."""
    data = _checked(points, "points")
    r = float(radius)
    if not (r > 0 and np.isfinite(r)):
        raise ValueError(f"radius must be positive and finite, got {radius!r}")
    if int(at_most) != at_most or not 1 <= at_most < 2**31:
        raise ValueError(f"at_most must be a whole number of at least 1, got {at_most!r}")
    return _native.neighbour_counts(data, r, int(at_most))
