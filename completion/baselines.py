"""Simple completions to beat: the partial itself, its mirror image, and a fitted box.

Each takes the partial cloud (n, 3), metres, vehicle axes (x forward, y left, z up), origin
anywhere, and returns the predicted missing region (m, 3) in the same frame, at most `count`
points (exact IFPS of a larger set).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from completion.inputs import diagonal
from completion.nearest import NearestTree
from completion.sampling import ifps

COUNT = 512  # points of a prediction, as PF-Net's detail level
WIDTHS = (1.4, 2.6)  # m: the widths a car's mirror plane may imply
# mirror_plane scores its coarse grid on every COARSE_STRIDE-th of the points it scores the
# fine grid on, in about half the time: on the 144 real-car views of real_car_rows(..., 3),
# with PF-Net's prediction, 92% of the planes the same as scoring both on all, 7% more than
# 2 cm apart, and the errors against the true plane as before (mean 4.5-15 cm by group)
COARSE_STRIDE = 4
BOUND_FACTOR = 3.0  # mirror_plane's searches stop at this times the best plane's score so far
MIRROR_SLACK = 0.05  # m a mirror image may reach past the y extent the scan shows (noise, side mirrors)
# mirror_plane rules out the planes whose image the scan contradicts in a share this much
# above the least contradicted plane's (docs/history/completion.md: on the real and procedural
# views the image of a plane within 5 cm of the true one is contradicted in at most 4% of its
# points in nine views of ten, that of the planes 15-68 cm off it rules out in 27-77%)
CONTRADICTED_SLACK = 0.1
# fitted_box: headings whose rectangle has more than this times the smallest rectangle's area
# are not tried (the closeness alone chose one 26 degrees off on a completed wagon seen from
# behind, its footprint 1.57 m too wide)
FIT_AREA_SLACK = 1.2


def _at_most(points: np.ndarray, count: int) -> np.ndarray:
    return points[ifps(points, count)] if len(points) > count else points


def reflected(points: np.ndarray, plane: float) -> np.ndarray:
    """The points (m, 3) reflected through the plane y = plane (m): the car's other side, by
    its left-right symmetry. Same frame and units."""
    return points * (1, -1, 1) + (0, 2 * plane, 0)


def farther_than(points: np.ndarray, reference: np.ndarray | NearestTree, gap: float) -> np.ndarray:
    """(m,) bool: whether each of points (m, 3) lies farther than gap from every point of
    reference (r, 3), or of a NearestTree's points when a caller tests against one set more
    than once. The tree search stops at gap: a mirror image lies mostly far from the
    scan, and a search for its exact nearest distances took 50 ms for 10,000 points."""
    tree = reference if isinstance(reference, NearestTree) else NearestTree(reference)
    return tree.distances(points, float(np.nextafter(gap, np.inf))) > gap


def new_points(candidates: np.ndarray, partial: np.ndarray, tree: NearestTree | None = None) -> np.ndarray:
    """The candidates not already covered by the partial (farther than 1.5% of its diagonal);
    `tree`, the partial's NearestTree where the caller has it."""
    gap = 0.015 * diagonal(partial)
    new = candidates[farther_than(candidates, partial if tree is None else tree, gap)]
    return new if len(new) else candidates


def none(points: np.ndarray, count: int = COUNT) -> np.ndarray:
    """No completion: the partial itself stands for the missing region."""
    return _at_most(points, count)


def mirror_plane(
    points: np.ndarray,
    reference: np.ndarray | None = None,
    within: tuple[float, float] | None = None,
    reach: float | None = None,
    contradicted: Callable[[np.ndarray], np.ndarray] | None = None,
    between: tuple[float, float] | None = None,
) -> float:
    """y of the longitudinal symmetry plane (y = c), estimated from the points: the c whose
    mirror image best overlaps the cloud (trimmed mean distance of the mirrored points to
    their nearest originals), among the planes that give the car a width within WIDTHS. A
    wall seen alone is symmetric about itself; the width bound is what rules that plane out.
    With `reference` (r, 3), the mirror image is scored against it instead (the partial with
    a prediction of the hidden side, which tells the width a lone wall cannot). With
    `within` (y_lo, y_hi; -inf / inf for none), only planes whose mirror image of the points
    stays inside that y extent (the scan's, completion.consistency) by MIRROR_SLACK: the
    image of a side seen flat cannot lie past the other side the scan shows (unless no plane
    within WIDTHS can keep it inside; then the widths alone decide). With `reach` (a y
    below or above the points), the plane whose image just reaches that far, or the nearest
    to it within WIDTHS, `within` and `between`, unscored: for a caller that knows the car
    extends at least so far and nothing of how much farther (ignored where no plane within
    those bounds reaches it). With `contradicted` ((k, 3) points -> (k,) bool: those a scan shows
    cannot be surface, completion.consistency), only planes whose image it contradicts in a
    share at most CONTRADICTED_SLACK above the least contradicted plane's: an image where
    the scan saw through is no car's, though its overlap with a blurred reference (PF-Net's
    guess beside the partial) may be the best. With `between` (c_lo, c_hi; -inf / inf for
    none), only planes inside it (ignored where no plane within the other bounds is)."""
    y_lo, y_hi = float(points[:, 1].min()), float(points[:, 1].max())
    half_lo, half_hi = WIDTHS[0] / 2, WIDTHS[1] / 2
    # the width c implies is 2 * max(y_hi - c, c - y_lo)
    lo, hi = y_hi - half_hi, y_lo + half_hi
    if lo > hi:  # wider than any car: no plane fits the bound, keep the middle
        return (y_lo + y_hi) / 2
    if within is not None:
        # the image spans 2c - y_hi .. 2c - y_lo
        inside_lo, inside_hi = (within[0] + y_hi - MIRROR_SLACK) / 2, (within[1] + y_lo + MIRROR_SLACK) / 2
        if max(lo, inside_lo) <= min(hi, inside_hi):
            lo, hi = max(lo, inside_lo), min(hi, inside_hi)
    if between is not None and max(lo, between[0]) <= min(hi, between[1]):
        lo, hi = max(lo, between[0]), min(hi, between[1])
    if reach is not None:
        # the plane whose image just reaches it (the nearest to it within the other bounds):
        # past it the overlap cannot tell one plane from another, the part it would fold
        # onto itself being ruled out (a real rear 1.0 m across, cut off by an occluder, came
        # out 2.6 m wide against PF-Net's blur, docs/history/completion.md)
        if reach < y_lo:  # the image's low end, 2c - y_hi, at or below it
            edge = (reach + y_hi) / 2
            if edge >= lo:
                return min(edge, hi)
        else:  # its high end, 2c - y_lo, at or above it
            edge = (reach + y_lo) / 2
            if edge <= hi:
                return max(edge, lo)
    tree = NearestTree(points if reference is None else reference)
    subset = points[:: max(1, len(points) // 512)]

    def scorer(sample: np.ndarray):
        keep = max(1, len(sample) // 2)
        scores: dict[float, float] = {}

        def score(c: float) -> float:
            if c in scores:
                return scores[c]
            if y_hi - half_lo < c < y_lo + half_lo:  # implies a car narrower than WIDTHS
                return np.inf
            scores[c] = _trimmed_distance(
                tree, reflected(sample, c), keep, min(scores.values(), default=np.inf)
            )
            return scores[c]

        return score

    # the coarse grid on a quarter of the points (COARSE_STRIDE), then a finer grid around its
    # best plane on all of them
    coarse_score, fine_score = scorer(subset[::COARSE_STRIDE]), scorer(subset)
    coarse = np.linspace(lo, hi, 25)
    # first the plane through the middle of what is scored against: likely near the best, it
    # makes the bound of the other searches tight from the start
    middle = (np.min(tree.data[:, 1]) + np.max(tree.data[:, 1])) / 2
    coarse_score(float(coarse[np.argmin(np.abs(coarse - middle))]))
    best = best_plane(coarse, coarse_score, subset[::COARSE_STRIDE], contradicted)
    step = (hi - lo) / 24
    # the fine grid kept inside the bounds: past them lie planes they rule out
    return float(min(np.linspace(max(lo, best - step), min(hi, best + step), 11), key=fine_score))


def best_plane(
    planes: np.ndarray,
    score: Callable[[float], float],
    points: np.ndarray,
    contradicted: Callable[[np.ndarray], np.ndarray] | None,
) -> float:
    """The plane y = c of `planes` (p,) with the lowest score, among those whose mirror image of
    the points (k, 3) `contradicted` rejects in a share at most CONTRADICTED_SLACK above the
    least contradicted plane's (all of them without `contradicted`). The shares of the others
    are found only where the best plane's own exceeds the slack: below it, that plane is one
    of them whatever the least share is."""
    best = float(min(planes, key=score))
    if (
        contradicted is None
        or _contradicted_shares(points, np.array([best]), contradicted)[0] <= CONTRADICTED_SLACK
    ):
        return best
    shares = _contradicted_shares(points, planes, contradicted)
    return float(min(planes[shares <= shares.min() + CONTRADICTED_SLACK], key=score))


def _contradicted_shares(
    points: np.ndarray, planes: np.ndarray, contradicted: Callable[[np.ndarray], np.ndarray]
) -> np.ndarray:
    """(p,): the share of the mirror image of the points (k, 3) about each plane y = c of
    `planes` (p,) that `contradicted` rejects."""
    images = np.concatenate([reflected(points, c) for c in planes])
    return contradicted(images).reshape(len(planes), len(points)).mean(axis=1)


def _trimmed_distance(tree: NearestTree, points: np.ndarray, keep: int, best: float) -> float:
    """The mean of the `keep` smallest distances from points (m, 3) to their nearest in the
    tree, or inf where that is sure to exceed `best` (the best plane's so far). The search
    stops at a few times `best`: past it a mirror image is far off, and a bounded search
    answers faster; the points past the bound are searched again unbounded only where the
    bound alone does not rule the plane out and the smallest distances reach past it."""
    if not np.isfinite(best):
        distance = tree.distances(points)
        return float(np.partition(distance, keep - 1)[:keep].mean())
    bound = BOUND_FACTOR * best
    distance = tree.distances(points, bound)
    far = ~np.isfinite(distance)
    near = len(distance) - int(far.sum())
    if near < keep:
        if (distance[~far].sum() + (keep - near) * bound) / keep > best:
            return np.inf
        distance[far] = tree.distances(points[far])
    return float(np.partition(distance, keep - 1)[:keep].mean())


def mirror(points: np.ndarray, count: int = COUNT) -> np.ndarray:
    """The partial reflected through its estimated symmetry plane (mirror_plane), the parts it
    already covers left out."""
    c = mirror_plane(points)
    return _at_most(new_points(reflected(points, c), points), count)


def fitted_box(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """The oriented box of the points: the ground-footprint rectangle by L-shape fitting with
    the closeness criterion (Zhang et al., 2017: a LiDAR sees one or two sides of a car, so
    the best heading puts the most points close to a rectangle edge; a minimum-area rectangle
    would tilt to fit the hull of an L), tried every degree among those whose rectangle is
    within FIT_AREA_SLACK of the smallest one's area, refined to 0.05 degree by the smallest
    rectangle near the best, and the points' height range.
    Returns (centre (2,) xy, axes (2, 2) whose rows are the unit length and width directions,
    size (2,) length and width, z_lo, z_hi), in the points' frame and units."""
    xy = points[:: max(1, len(points) // 1024), :2]
    floor = 0.01 * float(np.linalg.norm(np.ptp(xy, axis=0)))  # ignore closeness finer than this

    def projections(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n, a) coordinates of the points along each heading and across it."""
        c, s = np.cos(angles), np.sin(angles)
        return xy @ np.stack([c, s]), xy @ np.stack([-s, c])

    def closeness(angles: np.ndarray) -> np.ndarray:
        along, across = projections(angles)
        d = np.minimum(
            np.minimum(along - along.min(axis=0), along.max(axis=0) - along),
            np.minimum(across - across.min(axis=0), across.max(axis=0) - across),
        )
        return (1.0 / np.maximum(d, floor)).sum(axis=0)

    def area(angles: np.ndarray) -> np.ndarray:
        along, across = projections(angles)
        return np.ptp(along, axis=0) * np.ptp(across, axis=0)

    coarse = np.radians(np.arange(0.0, 90.0, 1.0))
    # many points near the edges of a rectangle far larger than the cloud's smallest is a
    # scatter that happens to line up, not a car's sides
    areas = area(coarse)
    score = np.where(areas <= FIT_AREA_SLACK * areas.min(), closeness(coarse), -np.inf)
    # near the right heading the closeness is flat to within its floor, but the rectangle's
    # area is smallest exactly there: refine on the area
    near = coarse[int(np.argmax(score))] + np.radians(np.arange(-1.0, 1.0, 0.05))
    angle = float(near[int(np.argmin(area(near)))])
    direction = np.array([np.cos(angle), np.sin(angle)])
    axes = np.array([direction, [-direction[1], direction[0]]])
    local = points[:, :2] @ axes.T
    lo, hi = local.min(axis=0), local.max(axis=0)
    size = hi - lo
    if size[1] > size[0]:  # first axis along the length
        axes, lo, hi, size = axes[::-1], lo[::-1], hi[::-1], size[::-1]
    centre = ((lo + hi) / 2) @ axes
    return centre, axes, size, float(points[:, 2].min()), float(points[:, 2].max())


def box(points: np.ndarray, count: int = COUNT, seed: int = 0) -> np.ndarray:
    """Area-uniform samples of the fitted box's surface (fitted_box), the parts the partial
    already covers left out."""
    centre, axes, (length, width), z_lo, z_hi = fitted_box(points)
    height = max(z_hi - z_lo, 1e-6)
    rng = np.random.default_rng(seed)
    faces = np.array(
        [width * height, width * height, length * height, length * height, length * width, length * width]
    )
    which = rng.choice(6, size=8 * count, p=faces / faces.sum())
    u, v = rng.random(len(which)), rng.random(len(which))
    local = np.empty((len(which), 3))
    a, b, c = (u - 0.5) * length, (v - 0.5) * width, z_lo + v * height
    for face, sign in ((0, 1), (1, -1)):  # front and back
        m = which == face
        local[m] = np.stack([np.full(m.sum(), sign * length / 2), (u[m] - 0.5) * width, c[m]], 1)
    for face, sign in ((2, 1), (3, -1)):  # left and right
        m = which == face
        local[m] = np.stack([a[m], np.full(m.sum(), sign * width / 2), c[m]], 1)
    for face, z in ((4, z_hi), (5, z_lo)):  # roof and floor
        m = which == face
        local[m] = np.stack([a[m], b[m], np.full(m.sum(), z)], 1)
    world = np.column_stack([local[:, :2] @ axes + centre, local[:, 2]])
    return _at_most(new_points(world, points), count)


BASELINES = {"none": none, "mirror": mirror, "box": box}
