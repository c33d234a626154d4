"""The symmetry-aware completion: PF-Net's prediction and the partial's mirror image, fused.

Cars are mirror-symmetric left to right. The partial reflected through its symmetry plane is
real surface wherever it lands, but covers only the mirror of what was seen; PF-Net covers
the whole hidden region, blurred. The fusion keeps the best of each:
- the plane is the one whose mirror image best overlaps the partial together with PF-Net's
  prediction (completion.baselines.mirror_plane): the prediction tells the car's width
  where a lone side seen flat cannot; with a scan context, among the planes whose image stays
  inside the y extent the scan shows (an image past a side the scan bounds is no car's) and
  whose image the scan does not contradict much more than another plane's (behind
  occluders, where the scan bounds neither side, planes 28 and 68 cm off put their image
  where the scan saw through; docs/history/completion.md);
  where the sensor sees an end face whole (a front or a rear, `face_plane`), the middle of
  its y extent instead, a face being symmetric about the car's plane (behind occluders
  the overlap put a plane 15 cm off on a rear seen straight on, docs/history/completion.md); where it shows a
  side facing the sensor, no further from it than halfway to the partial's far extreme, so
  that the car holds what the scan saw (`_seen_side_planes`: a side seen flat with the roof
  across folded onto itself about a plane 53-67 cm off, docs/history/completion.md);
  for a whole car's partial under LONE_SIDE across (a side seen alone, or a front cut off by
  an occluder: a face is symmetric about its own middle, and the best overlap then folds the
  seen part onto itself) whose far side the scan leaves open (of two open sides, the one
  away from the sensor), the plane whose image just reaches a car OPEN_SIDE_WIDTH wide from
  the seen side, not the narrow end of WIDTHS (random traffic's false-safe share 3.7% ->
  1.1%, docs/history/completion.md; until session 26 the best overlap among the planes reaching at least that
  far, which past it meets PF-Net's blur by chance); then, where the partial shows both
  sides, moved to where the image of its sides meets the partial (`refined_plane`);
- the mirrored points (of a subset of at most about MIRRORED of the partial's points: a
  denser mirror image only costs time, as `count` points come out; on the real-car views all
  10048 points against 2512 change the errors by at most 3%), each at the mean y of the
  partial's points around its source (`smoothed_across`: mirrored point by point, the
  sensor's range noise on the seen side put the image's far side as far past the true one as
  the near side's outermost returns, and the footprint fitted to the completed cloud took
  both, docs/history/completion.md), not already covered by the partial, nor, with a scan
  context, on surface the scan saw (`Check.seen`: a face symmetric about its own middle, a
  front or rear seen head-on, mirrors onto itself, and between a sparse sensor's rings those
  points are not covered by the partial; dropping them lowered `occbench regress`'s Pred->GT
  by 8-16% and `occbench run`'s by 31-37% at 2048 and 4048 points,
  docs/history/completion.md; unless the scan saw all of them: a car hidden but for such a
  face got wider footprints from PF-Net's guess alone), stand for the hidden side they land
  on, and PF-Net's points farther than `radius` from them and from the partial fill what the
  mirror cannot reach (the hidden ends of the car, or both sides when only a front or back
  was seen), except those more than WIDTH_MARGIN beyond the width the partial and its mirror
  image span: that width is the car's (with `radius` there, about 10 cm, the completed
  footprint of `occbench run`'s lightly occluded cars was 5.5 cm too wide against 3.1 cm
  now, the real cars' about the same or narrower). On a side the scan leaves open (its known
  extent, completion.consistency; both sides without a scan context) they are held no nearer
  than a car OPEN_SIDE_WIDTH wide measured from the other side: there the plane is the
  overlap score's guess, which for a lone side or a cut-off face seen from afar sits at the
  narrow end of WIDTHS, and a footprint too narrow says a colliding path is clear (random
  traffic's false-safe share 5.4% -> 3.7%, docs/history/completion.md). Not for a piece of a
  car (a partial under PIECE_EXTENT in both horizontal directions, as behind an occluder):
  its mirror image, wherever the plane goes, spans too little to bound the width, and
  PF-Net's is the better guess (on 48 real-car views hidden 88-95%, the 8 pieces' completed
  width error 0.45 -> 0.40 m; in `occbench run`'s most occluded bin 0.26 -> 0.07 m, its
  false-safe rate 6.7% -> 0; docs/history/completion.md). (PF-Net's points next to the seen
  surface mostly blur it, so dropping them lowers Pred->GT more than it raises GT->Pred: on
  the real-car views 267 -> 246 cm^2 against 427 -> 461.);
- with a scan context (completion.consistency), points of either that contradict it are left
  out first (PF-Net's before the plane is chosen); when the scan contradicts every one, the
  prediction is returned as it came;
- for a whole car's partial (not a piece, above), PF-Net's LENGTH_TAIL farthest points past
  each end of it along x that the scan leaves open are left out (`within_length_tails`):
  PF-Net blurs the hidden ends, the farthest point sampling below takes the farthest strays
  first, and a footprint fitted to the cloud reaches as far as they do. So are they at an end
  a bumper rule holds (completion.consistency: the car ends about there, its margin is room
  for a hidden nose): there the farthest of PF-Net's points reached 0.22-0.27 m past the
  partial in the median view against 0.01-0.04 m of the true car (real and procedural views,
  docs/history/completion.md). Any other end the known extent bounds is held there already (where the scan saw
  past it, or near a side's far corner seen whole, where PF-Net falls short as often as
  not), and along y the mirror image and the width hold bound them. A piece's hidden length
  is PF-Net's guess alone: trimmed, `occbench run`'s 95% hidden sedan came out 1.1 m short
  against 0.45. (On 256 of PF-Net's own validation cars, val1k,
  without a scan context: the completed footprint's length error 0.48 -> 0.18 m, the raw
  partial's 0.45; Pred->GT 317 -> 303 cm^2, GT->Pred 349 -> 367; a share of 1% gave 0.22 m,
  4% 0.18 m with GT->Pred 391. docs/history/completion.md.)
- for a whole car seen from below its top, with the sensor's position, the hidden roof between the
  seen top edge and its mirror image is capped flat where neither reaches (`roof_cap`),
  less what the scan contradicts: PF-Net spreads too few points there (on the real-car
  views GT->Pred 3-8% lower and Pred->GT 2-5% lower in every group, docs/history/completion.md);
- exactly `count` points come out: FARTHEST_SHARE of them by farthest point sampling of the
  fused set (so each region is covered by area, its extremes first), the rest evenly through
  the points left, in proportion to the set's density: where the mirror image (real surface,
  as dense as the scan that gave it) outnumbers PF-Net's guesses, more of it (on the real-car
  views 0-6, against all by farthest point sampling: Pred->GT 8-12% lower, GT->Pred 2-3%
  higher, CD-L1 lower in every group; at half, Pred->GT 18-27% lower but GT->Pred 15% higher
  on `occbench regress`'s procedural cars; docs/history/completion.md); repeated in turn if
  fewer are left.
Frames: everything in the partial's frame, metres, vehicle axes (x forward, y left, z up).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from completion.baselines import best_plane, farther_than, mirror_plane, new_points, reflected
from completion.consistency import END_SHARE, END_SLOPE, Check, ScanContext, checker, on_ground
from completion.inputs import bounds, diagonal
from completion.nearest import NearestTree
from completion.sampling import ifps

RADIUS = 0.02  # of the partial's diagonal: PF-Net points this near a mirrored one are dropped
MIRRORED = 2048  # at most about this many of the partial's points are mirrored
PIECE_EXTENT = 2.0  # m: a partial shorter than this along x and y is a piece of a car
WIDTH_MARGIN = 0.03  # m: PF-Net's points kept past the width the partial and its mirror image span
FARTHEST_SHARE = 0.75  # of the points that come out, by farthest point sampling; the rest by density
SMOOTHED = 8  # partial points within SMOOTHING of a mirrored point's source whose mean y it takes
SMOOTHING = 0.1  # m
# m: about the narrowest fifth of the training fleet (val1k's widths: median 1.89, 5% 1.72);
# 1.7 and 1.9 measured beside it (docs/history/completion.md)
OPEN_SIDE_WIDTH = 1.8
LONE_SIDE = 1.0  # m across y: a whole car's partial narrower says nothing of the width (a lone side)
LENGTH_TAIL = 0.02  # share of PF-Net's points, at each end along x, whose reach past the partial is blur
# The plane refined against the partial alone (`refined_plane`) where this share of its mirror
# image lies within OVERLAP_NEAR of it; searched REFINE_SPAN either side, coarse then fine
OVERLAP_SHARE = 0.25
OVERLAP_NEAR = 0.05  # m
REFINE_SPAN = 0.1  # m
REFINE_STEPS = (0.02, 0.005)  # m
REFINED = 1024  # at most about this many of the partial's points are mirrored to score a plane
NORMAL_NEIGHBOURS = 12  # points of that subset whose spread gives each one's surface normal
SIDE_FACING = 0.7  # |normal y| of a point on a side (within 45 degrees of facing across)
# A side facing the sensor (`_seen_side_planes`): at least SIDE_SHARE of that subset facing
# across on the partial's half towards the sensor; the partial's far extreme across, past its
# FAR_STRAYS farthest points (a segmentation's strays there would hold the plane too near the
# side: a wider car)
SIDE_SHARE = 0.2
FAR_STRAYS = 9
# at most about this many of that subset's points are mirrored to tell how much of a plane's
# image the scan contradicts (as many as completion.baselines.mirror_plane's coarse grid takes)
CONTRADICTED_SAMPLE = 128
# An end face seen whole (`face_plane`): the partial's points within FACE_DEPTH of its end
# along x (the face and its rounded corners), at least LONE_SIDE across and FACE_HEIGHT up;
# each corner, its points within CORNER of the face's extreme across y, CORNER_HEIGHT up; no
# other return nearer than the space CORNER_PROBES past each corner (an occluder that cut the
# face short would stand there)
FACE_DEPTH = 0.3  # m
FACE_HEIGHT = 0.3  # m (a scan ring across a hood is no face)
CORNER = 0.1  # m
CORNER_HEIGHT = 0.2  # m
CORNER_PROBES = (0.15, 0.3, 0.5)  # m across y
ROOF_SLICE = 0.1  # m along x: the roof is capped slice by slice
ROOF_STEP = 0.15  # m between the cap's points across y (and ROOF_SLICE / 2 along x)
ROOF_BAND = 0.1  # m below a slice's top: the points of the top edge, whose y-span the cap fills;
# and how near the partial's top a slice's top must lie to be roof (not a hood, a pickup's bed
# or a top cut off by an occluder)
ROOF_UNSEEN = 0.05  # m below the partial's top a sensor must stand for the roof to be unseen
# rad (0.1 degree): a slice the partial reaches this near the sensor's highest beam is cut
# there, its top the field of view's, not the roof (the beam hit the car: a roof's edge below
# it has the beam pass over). A real sensor's top ring lies on its stated elevation within a
# calibration's error; the study's window scans put their top row on it (lidar.targets)
FOV_EDGE = 0.00175


@dataclass(frozen=True, eq=False)
class Mirror:
    """The partial's mirror image as the fusion uses it: plane, the y of the symmetry plane (m);
    image (m, 3), its points that the partial does not already cover; check, the scan
    context's test (completion.consistency.checker), None without one; partial_tree, the
    partial's NearestTree."""

    plane: float
    image: np.ndarray
    check: Check | None
    partial_tree: NearestTree


def mirror_image(partial: np.ndarray, plane: float, tree: NearestTree | None = None) -> np.ndarray:
    """The points (m, 3) of the partial's (n, 3) mirror image through the plane y = plane
    that it does not already cover (completion.baselines.new_points; of a subset of at most
    about MIRRORED of its points): what a model with PFNetConfig.mirror_input sees after the
    partial. Same frame and units as the partial; `tree`, the partial's where the caller has it."""
    seen = partial[:: max(1, len(partial) // MIRRORED)]
    return new_points(reflected(seen, plane), partial, tree)


def _open_ends(check: Check | None, axis: int) -> tuple[bool, bool]:
    """Whether the low and the high end of `axis` are open: the check's known extent's, both
    without a check (nothing is known)."""
    return (True, True) if check is None else check.open_ends(axis)


def _trimmed_ends(check: Check | None) -> tuple[bool, bool]:
    """Whether PF-Net's tails past the low and the high end along x are trimmed
    (`within_length_tails`): at an end the check leaves open or holds at a bumper (both
    without a check)."""
    if check is None:
        return True, True
    open_lo, open_hi = check.open_ends(0)
    bumper_lo, bumper_hi = check.bumper_ends(0)
    return open_lo or bumper_lo, open_hi or bumper_hi


def _whole(lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether a partial whose box is (lo, hi) shows a whole car, not a piece of one
    (PIECE_EXTENT)."""
    return max(hi[0] - lo[0], hi[1] - lo[1]) >= PIECE_EXTENT


def _reach(partial: np.ndarray, check: Check | None) -> float | None:
    """The y the mirror image must reach (module docstring): the far side of a car
    OPEN_SIDE_WIDTH wide from the seen side, for a whole car's partial under LONE_SIDE across
    whose far side the check leaves open (the open one; of two, the one away from the
    sensor); else None."""
    if check is None:
        return None
    lo, hi = bounds(partial)
    if hi[1] - lo[1] >= LONE_SIDE or not _whole(lo, hi):
        return None
    open_lo, open_hi = check.open_ends(1)
    if open_lo and open_hi:  # the far side is the one away from the sensor
        sensor_left = check.context.sensor[1] > (lo[1] + hi[1]) / 2
        open_lo, open_hi = sensor_left, not sensor_left
    if open_lo:
        return float(hi[1]) - OPEN_SIDE_WIDTH
    if open_hi:
        return float(lo[1]) + OPEN_SIDE_WIDTH
    return None


def _mirror(partial: np.ndarray, predicted: np.ndarray, check: Check | None) -> Mirror:
    """The Mirror whose plane best overlaps the partial with `predicted` (points the scan
    does not contradict), its image held inside the y extent the scan shows."""
    within = None if check is None else (float(check.lo[1]), float(check.hi[1]))
    contradicted = None if check is None else lambda points: ~check(points)
    subset = _subset_sides(partial)
    allowed = _seen_side_planes(partial, check, subset)
    plane = face_plane(partial, check)
    if plane is None:
        bounds_of = dict(within=within, reach=_reach(partial, check), contradicted=contradicted)
        reference = np.concatenate([partial, predicted])
        plane = mirror_plane(partial, reference=reference, **bounds_of)
        # searched again within them only where the plane breaks them: a narrower search grid
        # moves the overlap's optimum by chance where they do not bind (one real car's plane
        # to more than 20 cm off, docs/history/completion.md)
        if allowed is not None and not allowed[0] <= plane <= allowed[1]:
            plane = mirror_plane(partial, reference=reference, between=allowed, **bounds_of)
    tree = NearestTree(partial)
    plane = refined_plane(partial, plane, tree, contradicted, subset)
    if allowed is not None:
        plane = float(np.clip(plane, *allowed))
    return Mirror(plane, mirror_image(partial, plane, tree), check, tree)


def _normals(sample: np.ndarray) -> np.ndarray:
    """(k, 3) unit surface normals of the points of a subset (k, 3), k > NORMAL_NEIGHBOURS: the
    direction of least spread of each one's NORMAL_NEIGHBOURS nearest (by PCA; either sign)."""
    near, _ = NearestTree(sample).k_nearest(sample, NORMAL_NEIGHBOURS)
    around = sample[near]
    around -= around.mean(axis=1, keepdims=True)
    return _least_spread(around.transpose(0, 2, 1) @ around)


def _least_spread(cov: np.ndarray) -> np.ndarray:
    """(k, 3) unit eigenvectors (either sign) of the smallest eigenvalue of each symmetric
    positive semi-definite (k, 3, 3): the closed form (the eigenvalue by the trigonometric
    solution of the characteristic cubic, the vector as the longest cross product of two rows
    of cov - lambda I), in a third of np.linalg.eigh's time; eigh still answers where the two
    smallest eigenvalues nearly meet (a neighbourhood along a line, or no spread at all)."""
    a00, a11, a22 = cov[:, 0, 0], cov[:, 1, 1], cov[:, 2, 2]
    a01, a02, a12 = cov[:, 0, 1], cov[:, 0, 2], cov[:, 1, 2]
    q = (a00 + a11 + a22) / 3
    off = a01 * a01 + a02 * a02 + a12 * a12
    p = np.sqrt(((a00 - q) ** 2 + (a11 - q) ** 2 + (a22 - q) ** 2 + 2 * off) / 6)
    safe = np.where(p > 0, p, 1.0)
    b00, b11, b22 = (a00 - q) / safe, (a11 - q) / safe, (a22 - q) / safe
    b01, b02, b12 = a01 / safe, a02 / safe, a12 / safe
    det = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02)
    half_det = det / 2
    least = q + 2 * p * np.cos(np.arccos(np.clip(half_det, -1.0, 1.0)) / 3 + 2 * np.pi / 3)
    rows = cov - least[:, None, None] * np.eye(3)
    pairs = ((0, 1), (0, 2), (1, 2))
    crosses = np.stack([np.cross(rows[:, i], rows[:, j]) for i, j in pairs], axis=1)
    lengths = np.einsum("kij,kij->ki", crosses, crosses)
    pick = lengths.argmax(axis=1)
    longest = lengths[np.arange(len(cov)), pick]
    vectors = crosses[np.arange(len(cov)), pick] / np.sqrt(np.where(longest > 0, longest, 1.0))[:, None]
    # the cross products vanish as the two smallest eigenvalues meet: no direction is least there
    unsure = ~(longest > 1e-10 * (p * p) ** 2)
    if unsure.any():
        vectors[unsure] = np.linalg.eigh(cov[unsure])[1][:, :, 0]
    return vectors


def _subset_sides(partial: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The subset (k, 3) of the partial (n, 3) that the plane's refinement and the side test
    read (at most about REFINED points), and which of its points face across (k,) bool
    (|normal y| >= SIDE_FACING); None when it has too few points for normals."""
    sample = partial[:: max(1, len(partial) // REFINED)]
    if len(sample) <= NORMAL_NEIGHBOURS:
        return None
    return sample, np.abs(_normals(sample)[:, 1]) >= SIDE_FACING


def _seen_side_planes(
    partial: np.ndarray, check: Check | None, subset: tuple[np.ndarray, np.ndarray] | None
) -> tuple[float, float] | None:
    """The planes y = c (c_lo, c_hi) that keep all the partial (n, 3) shows inside the car, where
    it shows a side facing the sensor (the sensor beyond its extent across, SIDE_SHARE of its
    points facing across on its half towards the sensor); else None. Such a side is the car's
    outermost there, so its mirror image, the far side, lies no nearer than the partial's far
    extreme (FAR_STRAYS): the plane lies at most halfway between the two. The overlap score
    alone folds a side seen flat onto itself (its band of points, 10-20 cm deep with the body's
    curve and the range noise, lies on itself about a plane inside it), which the width bound
    does not rule out where the roof seen across the car keeps the implied width within
    completion.baselines.WIDTHS: a procedural city car seen 26 m beside it, its plane 67 cm off
    and its footprint 1.1 m too wide (docs/history/completion.md). For a whole car's partial
    at least LONE_SIDE across; None without a sensor. subset: the partial's `_subset_sides`."""
    if check is None or check.context.sensor is None:
        return None
    lo, hi = bounds(partial)
    if hi[1] - lo[1] < LONE_SIDE or not _whole(lo, hi):
        return None
    sensor_y = check.context.sensor[1]
    if lo[1] <= sensor_y <= hi[1] or subset is None:
        return None
    sample, across = subset
    towards = sample[:, 1] > (lo[1] + hi[1]) / 2 if sensor_y > hi[1] else sample[:, 1] < (lo[1] + hi[1]) / 2
    side = towards & across
    if side.mean() < SIDE_SHARE:
        return None
    strays = min(FAR_STRAYS, len(partial) - 1)
    if sensor_y > hi[1]:
        far = float(np.partition(partial[:, 1], strays)[strays])
        return -np.inf, (far + float(sample[side, 1].max())) / 2
    far = float(np.partition(partial[:, 1], len(partial) - 1 - strays)[len(partial) - 1 - strays])
    return (far + float(sample[side, 1].min())) / 2, np.inf


def face_plane(partial: np.ndarray, check: Check | None) -> float | None:
    """The y (m) of the middle of an end face of the partial (n, 3) that the sensor sees whole,
    or None. A car's front and rear are symmetric about its plane, so the middle of what a
    face spans across is the plane, to within the range noise, where PF-Net's blurred guess
    leaves the overlap score nothing to go on. Seen whole: the sensor stands beyond that end
    within atan(END_SLOPE) of straight on (the car then hides nothing of the face, and the
    far corner's silhouette is its extreme across), the face and each of its corners span the
    heights above (a scan ring across a hood spans none, nor a face cut off at one corner by
    an occluder's edge), and the scan shows no other return in front of the space past either
    corner (an occluder that cut the face short stands there). Needs the check's rays (a
    sensor); None without."""
    if check is None or check.rays is None:
        return None
    sensor = check.context.sensor
    lo, hi = bounds(partial)
    for sign, end in ((-1.0, lo[0]), (1.0, hi[0])):
        out = sign * (sensor[0] - end)  # m the sensor stands beyond this end
        if out <= 0:
            continue
        face = partial[sign * (partial[:, 0] - end) >= -FACE_DEPTH]
        left, right = float(face[:, 1].min()), float(face[:, 1].max())
        middle = (left + right) / 2
        if right - left < LONE_SIDE or np.ptp(face[:, 2]) < FACE_HEIGHT:
            continue
        if abs(sensor[1] - middle) > END_SLOPE * out:
            continue
        corners = [face[face[:, 1] <= left + CORNER], face[face[:, 1] >= right - CORNER]]
        if any(np.ptp(c[:, 2]) < CORNER_HEIGHT for c in corners):
            continue
        for corner, side in zip(corners, (-1.0, 1.0), strict=True):
            shifts = np.outer(CORNER_PROBES, (0.0, side, 0.0))  # out across y, past the corner
            past = (corner[None] + shifts[:, None]).reshape(-1, 3)
            if check.rays.clear_of_others(past).mean() < END_SHARE:
                break
        else:
            return middle
    return None


def refined_plane(
    partial: np.ndarray,
    plane: float,
    tree: NearestTree | None = None,
    contradicted: Callable[[np.ndarray], np.ndarray] | None = None,
    subset: tuple[np.ndarray, np.ndarray] | None = None,
) -> float:
    """The symmetry plane y = plane (m) moved, within REFINE_SPAN, to where the mirror image of
    the partial's (n, 3) sides best overlaps the partial, if at least OVERLAP_SHARE of that
    image lies within OVERLAP_NEAR of it at the best plane; else unchanged. Sides: the points
    whose surface faces across the car (|normal y| >= SIDE_FACING; normals by PCA of
    NORMAL_NEIGHBOURS points): a roof, a hood or a face seen head-on slid along y still lies
    on itself, so they would pull the plane to the middle of whatever the partial shows, while
    a side's image meets the other side only at the car's middle. A partial that shows both
    sides places its middle more exactly than PF-Net's blurred prediction does, against which
    the plane is chosen (completion.baselines.mirror_plane's reference), and a plane off by d
    puts the image of the seen side 2d past the far one (docs/history/completion.md). The
    score of a plane: the mean squared distance of the sides' image to the partial, each capped at twice
    OVERLAP_NEAR. `tree`, the partial's NearestTree where the caller has it; `contradicted`,
    as completion.baselines.mirror_plane's: no plane whose image the scan contradicts
    much more than another's; `subset`, the partial's `_subset_sides` where the caller has it."""
    subset = _subset_sides(partial) if subset is None else subset
    if subset is None:
        return plane
    sample, across = subset
    sides = sample[across]
    if len(sides) < NORMAL_NEIGHBOURS:
        return plane
    tree = NearestTree(partial) if tree is None else tree
    bound = 2 * OVERLAP_NEAR  # a side's image farther from the partial than this counts as this

    def distances(c: float) -> np.ndarray:
        return np.minimum(tree.distances(reflected(sides, c), bound), bound)

    def score(c: float) -> float:
        return float(np.mean(distances(c) ** 2))

    best, span = plane, REFINE_SPAN
    for step in REFINE_STEPS:
        planes = best + np.arange(-span, span + step / 2, step)
        best = best_plane(planes, score, sample[:: max(1, len(sample) // CONTRADICTED_SAMPLE)], contradicted)
        span = step
    return best if (distances(best) <= OVERLAP_NEAR).mean() >= OVERLAP_SHARE else plane


def mirror_of(partial: np.ndarray, predicted: np.ndarray, context: ScanContext | None = None) -> Mirror:
    """The mirror image `fuse` would take for PF-Net's prediction (m, 3) of the partial (n, 3):
    for a second model that sees it (PFNetConfig.mirror_input) and whose own prediction is
    then fused with it (`fuse(..., mirror=)`)."""
    check = checker(partial, context) if context is not None else None
    return _mirror(partial, predicted[check(predicted)] if check is not None else predicted, check)


def roof_cap(partial: np.ndarray, mirrored: np.ndarray, check: Check | None) -> np.ndarray:
    """Points (k, 3) on the roof of a car seen from below its top (the sensor more than
    ROOF_UNSEEN under the partial's top: the roof itself is hidden), where neither the
    partial (n, 3) nor its mirror image (m, 3) reach: in each ROOF_SLICE of the partial's
    length whose seen top lies within ROOF_BAND of the partial's top, a flat grid at that
    top across the y-span of the points within ROOF_BAND of it (the seen top edge and its
    image). The fusion without it kept few points there (on the real-car views 10% of them,
    against 18% of the hidden exterior), and it is the largest part of GT->Pred outside the body
    (docs/history/completion.md). None without a sensor, for a piece of a car, or a car seen
    from above; none in a slice the partial does not reach, nor, where the check's context gives the sensor's
    top_elevation, in one the partial reaches within FOV_EDGE of it: there the field of view
    may end below the roof (an HDL-64 reaches 2 degrees up: a van 3.3 m away is seen to 1.93 of
    its 2.14 m), and a cap at that cut lay 0.2-0.3 m under the roof (docs/history/completion.md)."""
    none = np.zeros((0, 3))
    if check is None or check.context.sensor is None:
        return none
    lo, hi = bounds(partial)
    if not _whole(lo, hi) or check.context.sensor[2] > hi[2] - ROOF_UNSEEN:
        return none
    pool = np.concatenate([partial, mirrored])
    # the image is the partial's reflection across y: its x, like the partial's, is >= lo[0]
    slices = np.floor((pool[:, 0] - lo[0]) / ROOF_SLICE).astype(int)
    # per slice, in one pass each: the seen top edge (the mirror image adds none), then the
    # y-span of the points within ROOF_BAND of it
    top = np.full(slices.max() + 1, -np.inf)
    np.maximum.at(top, slices[: len(partial)], partial[:, 2])
    if check.context.top_elevation is not None:
        elevation = check.rays.own_elevations()  # the check's rays are the partial's, first
        highest = np.full(len(top), -np.inf)
        np.maximum.at(highest, slices[: len(partial)], elevation)
        top[highest >= check.context.top_elevation - FOV_EDGE] = -np.inf  # cut by the field of view
    edge = pool[:, 2] > top[slices] - ROOF_BAND
    y_lo, y_hi = np.full(len(top), np.inf), np.full(len(top), -np.inf)
    np.minimum.at(y_lo, slices[edge], pool[edge, 1])
    np.maximum.at(y_hi, slices[edge], pool[edge, 1])
    cap = []
    for s in np.flatnonzero(top >= hi[2] - ROOF_BAND):
        ys = np.arange(y_lo[s] + ROOF_STEP, y_hi[s] - ROOF_STEP / 2, ROOF_STEP)
        xs = lo[0] + ROOF_SLICE * (s + np.array([0.25, 0.75]))
        cap.append(np.stack(np.broadcast_arrays(xs[:, None], ys[None, :], top[s]), axis=-1).reshape(-1, 3))
    if not cap:
        return none
    cap = np.concatenate(cap)
    # A regular grid ties in the farthest point sampling, and rounding breaks the ties: the
    # same car in another frame would keep other points. A fixed jitter breaks them for good.
    cap[:, :2] += np.random.default_rng(0).uniform(-ROOF_STEP / 10, ROOF_STEP / 10, (len(cap), 2))
    return cap


def beyond_mirror(points: np.ndarray, mirrored: np.ndarray, partial: np.ndarray) -> np.ndarray:
    """(k,) bool: which points (k, 3) lie farther from every mirrored point (m, 3) than the
    fusion's radius (RADIUS of the partial's (n, 3) diagonal): the part of the hidden surface
    the mirror image does not give, which a mirror-input model learns to predict and which
    `fuse` keeps of PF-Net's points."""
    return farther_than(points, mirrored, RADIUS * diagonal(partial))


def within_length_tails(
    predicted: np.ndarray, partial: np.ndarray, check: Check | None = None, share: float = LENGTH_TAIL
) -> np.ndarray:
    """(m,) bool: which of PF-Net's points (m, 3) reach no farther past the partial's (n, 3)
    extent along x, at each end the check's known extent leaves open or holds at a bumper
    (both without a check), than all but `share` of them do (ties kept); the points within
    the partial's extent are all kept. For a whole car's partial, not a piece of one (`fuse`)."""
    keep = np.ones(len(predicted), dtype=bool)
    drop = int(share * len(predicted))
    if drop == 0:
        return keep
    last = len(predicted) - 1 - drop
    for sign, trimmed in zip((-1.0, 1.0), _trimmed_ends(check), strict=True):
        if not trimmed:  # the known extent holds this end already, PF-Net's strays and all
            continue
        out = sign * predicted[:, 0]  # how far out along x at this end
        limit = max(float((sign * partial[:, 0]).max()), float(np.partition(out, last)[last]))
        keep &= out <= limit
    return keep


def _held_width(spanned: np.ndarray, check: Check | None) -> tuple[float, float]:
    """The y limits (lo, hi) PF-Net's points are held to, given the y (k,) of the partial and
    its mirror image (module docstring): WIDTH_MARGIN past what they span, and on a side the
    check's known extent leaves open (both without a check) no nearer than OPEN_SIDE_WIDTH
    from the other side's extreme."""
    lo, hi = float(spanned.min()), float(spanned.max())
    held_lo, held_hi = lo - WIDTH_MARGIN, hi + WIDTH_MARGIN
    open_lo, open_hi = _open_ends(check, 1)
    if open_lo:
        held_lo = min(held_lo, hi - OPEN_SIDE_WIDTH)
    if open_hi:
        held_hi = max(held_hi, lo + OPEN_SIDE_WIDTH)
    return held_lo, held_hi


def fuse(
    partial: np.ndarray,
    predicted: np.ndarray,
    context: ScanContext | None = None,
    *,
    count: int | None = None,
    radius: float = RADIUS,
    mirror: Mirror | None = None,
) -> np.ndarray:
    """The fused prediction (count, 3) of the hidden region (module docstring); partial (n, 3),
    predicted (m, 3) PF-Net's points; count defaults to m; `mirror`, the mirror image where
    a first model's prediction chose it (mirror_of; its check stands for the context's), else
    the one this prediction chooses."""
    count = len(predicted) if count is None else count
    original = predicted
    if mirror is not None:
        check = mirror.check
    else:
        check = checker(partial, context) if context is not None else None
    if check is not None:  # what the scan contradicts tells nothing, not even the width
        predicted = predicted[check(predicted)]
    lo, hi = bounds(partial)
    whole = _whole(lo, hi)
    if whole:
        predicted = predicted[within_length_tails(predicted, partial, check)]
    if mirror is None:
        mirror = _mirror(partial, predicted, check)
    partial_tree = mirror.partial_tree
    mirrored = smoothed_across(mirror.image, mirror.plane, partial, partial_tree)
    if check is not None:
        # less what the scan saw, unless it saw all of it (module docstring), then less what
        # it contradicts
        seen = check.seen(mirrored)
        if not seen.all():
            mirrored = mirrored[~seen]
        mirrored = mirrored[check(mirrored)]
    gap = radius * float(np.linalg.norm(hi - lo))
    if len(mirrored) and len(predicted):
        unmirrored = farther_than(predicted, mirrored, gap)
        unseen = farther_than(predicted, partial_tree, gap)
        keep = unmirrored & unseen
        if whole:
            held_lo, held_hi = _held_width(np.concatenate([partial[:, 1], mirrored[:, 1]]), check)
            keep &= (predicted[:, 1] >= held_lo) & (predicted[:, 1] <= held_hi)
        predicted = predicted[keep]
    fused = np.concatenate([mirrored, predicted])
    cap = roof_cap(partial, mirrored, check)
    if len(cap) and len(fused):  # where nothing else reaches, and the scan does not contradict it
        cap = cap[farther_than(cap, partial_tree, gap) & farther_than(cap, fused, gap)]
        fused = np.concatenate([fused, cap[check(cap)]])
    if len(fused) == 0:  # the scan contradicts every candidate: nothing better is known
        fused = original
    fused = on_ground(fused, context)
    if len(fused) > count:
        return fused[spread_and_dense(fused, count)]
    return fused[np.arange(count) % len(fused)]


def smoothed_across(
    image: np.ndarray, plane: float, partial: np.ndarray, tree: NearestTree, neighbours: int | None = None
) -> np.ndarray:
    """The mirror image (m, 3) through y = plane of points of the partial (n, 3), each point's y
    taken from the mean y of the partial's points (up to `neighbours`, within SMOOTHING) around
    its source (default SMOOTHED); `tree`, the partial's NearestTree. A copy; unchanged for
    neighbours <= 1."""
    neighbours = SMOOTHED if neighbours is None else neighbours
    if neighbours <= 1 or len(image) == 0:
        return image
    sources = image.copy()
    sources[:, 1] = 2.0 * plane - sources[:, 1]
    near, distance = tree.k_nearest(sources, min(neighbours, len(partial)), SMOOTHING)
    found = np.isfinite(distance)
    y = np.where(found, partial[np.where(found, near, 0), 1], 0.0)
    counted = np.maximum(found.sum(axis=1), 1)
    mean = np.where(found.any(axis=1), y.sum(axis=1) / counted, sources[:, 1])
    out = image.copy()
    out[:, 1] = 2.0 * plane - mean
    return out


def spread_and_dense(fused: np.ndarray, count: int, share: float = FARTHEST_SHARE) -> np.ndarray:
    """(count,) distinct indices into the fused set (m, 3), m > count: the first `share` of them
    by farthest point sampling (every region and the extremes a footprint is fitted to), the
    rest evenly through the points left, so in proportion to the set's density (module
    docstring)."""
    first = ifps(fused, max(1, min(count, round(share * count))))
    if len(first) >= count:
        return first
    rest = np.setdiff1d(np.arange(len(fused)), first)
    even = np.linspace(0, len(rest) - 1, count - len(first)).round().astype(int)
    return np.concatenate([first, rest[even]])
