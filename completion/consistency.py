"""What a scan says is empty: predicted points that contradict it are left out.

A LiDAR return tells more than where a surface is: the segment from the sensor to the hit is
free space, and nothing of a car lies below the ground. A caller that knows the sensor's
position, the ground's height or the scan's other returns (all optional, the partial's own
frame: metres, vehicle axes) passes them as a ScanContext; `consistent` marks the predicted
points that agree with it:

- below the ground: a point lower than `ground` by more than GROUND_TOLERANCE contradicts
  it (those within it are lifted onto the ground);
- seen through: a point p whose NEIGHBOUR_RAYS nearest rays in direction from the sensor
  (the partial's points and `scan`, the scan's other returns near the vehicle; all within
  MAX_ANGLE) went on past p by more than FREE_MARGIN contradicts them: they would have hit
  p. Inside the partial's silhouette the nearest rays are its own hits, in front of the
  hidden side, so the hidden side is kept; at the silhouette's edge, where some rays hit and
  some passed, the point is kept too.

With the sensor alone, only the partial's own rays are used, which clears the space in front
of the visible surface; the other returns (the ground behind the car, an occluder in front of
it) also clear the space around it, past the bumpers and above the roof.

The known extent (`known_extent`) bounds the prediction where rays alone cannot: behind the
car's own body, past a bumper seen edge-on. A side seen whole (down into BUMPER_BAND, with
nothing standing between the sensor and the car) bounds the other horizontal axis near the
partial's extent, and the roof seen from above the height: GRAZING_EXTENT past it when seen
at a slope of GRAZING from edge-on, more the flatter it is seen (the rounded far corner hides
more), at most MAX_HIDDEN_END. And
each end of either horizontal axis is bounded where the scan saw through the space just past
it: a curtain of probes END_PROBE beyond the partial's extent there, END_ACROSS positions
across the car by END_HEIGHTS heights from OCCLUDER_HEIGHT above the ground to just under the
roof, seen through for END_SHARE of them (an occluder in front of that end, a hood under a
raked windshield or a rounded nose past a corner keeps it open). Behind an occluder, where that
curtain is half hidden, an end whose curtain is seen through above the bumper band (its heights
over BUMPER_BAND's top, END_SHARE of them) is bounded BUMPER_MARGIN out: what of the car lies
past it lies lower, a bumper or a nose (a hood or a pickup's bed past it fills a row of those
probes and keeps it open); an end along x only where the partial spans SEEN_LENGTH along x,
not a face seen from an end. An end that the partial reaches at bumper height (BUMPER_BAND above the
ground, not a tyre seen under the body) is bounded BUMPER_MARGIN out wherever the probes just
past it, low down, show nothing but the car itself in front of them (no occluder's return
nearer; a car is longest at its bumpers, and an end cut off by an occluder has the occluder in
front of what lies past it); this needs the scan's other returns. An end along x still open
that the partial reaches low (LOW_END, and LOW_END_SHARE of its height), where the probes
above the bumper band that nothing hides from the sensor were seen through, is bounded
BUMPER_MARGIN out too: behind an occluder the curtain's lower rows, and past a far end the
rows the car's own body stands in front of, say nothing either way. No bumper rule bounds
an end seen from behind (the sensor back from it, off the car's middle across by less than
END_SLOPE times that): the car itself hides all that lies past such an end, and what the
partial shows there is whatever stood out last (a minibus seen broadside from below its
roof: the far side of its width "reached at bumper height" by its bumpers' corners, 0.4 m
into its 2 m). The prediction is held to the known extent itself: its allowances are the
only slack. (On the 144 real-car views of `real_car_rows(..., 3)` it cuts 0.8% of the true
cars' surface on average, where a flat 3 cm more cut 0.4%, but that slack widened the
completed footprint in `occbench run` by 2-4 cm where the scan shows the whole width, and
its clearance errors from 0.7 occlusion up to twice the raw partial's; the real cars'
footprints and both errors were the same within their noise, docs/history/completion.md.)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from completion.inputs import bounds
from completion.nearest import NearestTree

GROUND_TOLERANCE = 0.05  # m below the ground still taken as on it (range noise, a tilted road)
FREE_MARGIN = 0.15  # m a ray must pass beyond a point to clear it (range noise, thin parts)
NEIGHBOUR_RAYS = 3  # the rays nearest a point's direction that must all have passed it
SEARCH_RAYS = 24  # the rays nearest a point's direction searched for one on each side of it
GRAZING = 0.3  # a side seen at less than atan(0.3) = 17 degrees from edge-on is not seen whole
OCCLUDER_HEIGHT = 0.3  # m above the ground (or the partial's bottom) a return must be to occlude
MAX_ANGLE = 0.03  # rad: rays farther from a point's direction say nothing of it (1.7 deg, a ring gap)
GRAZING_EXTENT = 0.25  # m past a side seen at slope GRAZING still taken as inside (its far corner)
MAX_HIDDEN_END = 1.0  # m: the most of a side's far end taken as hidden, however edge-on it is seen
END_EDGE = 0.05  # m: the partial's points this near its extent along an axis stand for that end
END_PROBE = 0.15  # m past an end where the scan must have seen through to bound it
END_HEIGHTS = 5  # probe heights, from OCCLUDER_HEIGHT above the ground to under the roof
END_ACROSS = 9  # probe positions across the end, over the partial's extent
END_SHARE = 0.8  # share of an end's probes seen through that bounds it
BUMPER_BAND = (0.2, 0.8)  # m above the ground: the partial's points in it at an end are a bumper's
BUMPER_HEIGHTS = 3  # probe heights past such an end, from OCCLUDER_HEIGHT to the band's top - 0.1
BUMPER_BLOCKED = 0.1  # share of those probes not clear of other returns that still bounds it
SEEN_LENGTH = 2.0  # m along x a partial spans for its x-ends seen above the bumpers to bound them
END_SLOPE = 0.5  # an end seen within atan(0.5) = 27 degrees of straight from behind is in the car's shadow
BUMPER_MARGIN = 0.3  # m past the bumper's last seen point: a rounded nose beyond it hides in the
# car's own shadow (ends so bounded on 272 real and procedural views, the sensor beyond the end:
# the true end lay at most 0.06 m past it, one van's 0.35 m; ends seen from behind, up to 1.64 m
# past it, are left open: _seen_from_behind)
LOW_END = 0.9  # m above the ground: an end the partial reaches this low is below any hood or boot lid
LOW_END_SHARE = 0.6  # ... and no higher than this share of the partial's height (a low sports car's hood)
INFORMED = 0.3  # share of the probes above the bumper band the scan must say something of


@dataclass(frozen=True, eq=False)
class ScanContext:
    """What the caller knows of the scan, in the partial's frame (metres, vehicle axes).

    sensor: (3,) the sensor's position, or None; ground: the ground's height (z), or None;
    scan: (m, 3) other returns of the same scan near the vehicle (the ground around it,
    occluders), or None; they are only used with the sensor; top_elevation: the elevation of
    the sensor's highest beam above the horizontal (radians; an HDL-64's is 2 degrees), or
    None: above it the scan shows nothing, so a car's top seen there may be that cut, not its
    roof (it needs the sensor).
    """

    sensor: np.ndarray | None = None
    ground: float | None = None
    scan: np.ndarray | None = None
    top_elevation: float | None = None

    @classmethod
    def of(cls, sensor=None, ground=None, scan=None, top_elevation=None) -> ScanContext | None:
        """A validated context, or None when nothing is known. ValueError names a wrong
        shape or a non-finite value."""
        if sensor is None and ground is None and scan is None and top_elevation is None:
            return None
        if sensor is not None:
            sensor = np.asarray(sensor, dtype=np.float64)
            if sensor.shape != (3,) or not np.isfinite(sensor).all():
                raise ValueError(f"sensor must be a finite (3,) position, got {sensor!r}")
        if ground is not None:
            try:
                ground = float(ground)
            except (TypeError, ValueError):
                raise ValueError(f"ground must be a height in metres, got {ground!r}") from None
            if not np.isfinite(ground):
                raise ValueError(f"ground must be a finite height, got {ground}")
        if scan is not None:
            scan = np.asarray(scan, dtype=np.float64)
            if scan.ndim != 2 or scan.shape[1] != 3:
                raise ValueError(f"scan must have shape (m, 3), got {scan.shape}")
            if not np.isfinite(scan).all():
                raise ValueError("scan has NaN or infinite coordinates")
            if sensor is None:
                raise ValueError("scan returns need the sensor's position (sensor=...)")
        if top_elevation is not None:
            try:
                top_elevation = float(top_elevation)
            except (TypeError, ValueError):
                raise ValueError(
                    f"top_elevation must be an angle in radians, got {top_elevation!r}"
                ) from None
            if not abs(top_elevation) < np.pi / 2:  # also NaN
                raise ValueError(
                    f"top_elevation must be a finite angle within (-pi/2, pi/2) rad, got {top_elevation}"
                )
            if sensor is None:
                raise ValueError("top_elevation needs the sensor's position (sensor=...)")
        return cls(sensor, ground, scan, top_elevation)


def _rays(points: np.ndarray, sensor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions (n, 3) and ranges (n,) of points seen from the sensor."""
    offset = points - sensor
    ranges = np.linalg.norm(offset, axis=1)
    return offset / np.maximum(ranges, 1e-9)[:, None], ranges


@dataclass(frozen=True, eq=False)
class Rays:
    """A scan's rays seen from its sensor, for finding those around a direction: sensor (3,),
    ranges (n,) and unit directions (n, 3) of the hits, and the directions' tree; the first
    `own` hits are the vehicle's own (the partial's), the rest other returns. Any frame, any
    unit (angles do not change with the scale)."""

    sensor: np.ndarray
    ranges: np.ndarray
    directions: np.ndarray
    tree: NearestTree
    own: int

    @classmethod
    def of(cls, hits: np.ndarray, sensor: np.ndarray, own: int | None = None) -> Rays:
        """own: how many of the hits, first, are the vehicle's (default: all)."""
        sensor = np.asarray(sensor, dtype=np.float64)
        directions, ranges = _rays(np.asarray(hits, dtype=np.float64), sensor)
        return cls(sensor, ranges, directions, NearestTree(directions), len(hits) if own is None else own)

    @classmethod
    def of_scan(cls, partial: np.ndarray, context: ScanContext) -> Rays:
        """The rays of the partial's hits, then of the context's other returns (context.sensor
        must be known)."""
        hits = partial if context.scan is None else np.concatenate([partial, context.scan])
        return cls.of(hits, context.sensor, own=len(partial))

    def own_elevations(self) -> np.ndarray:
        """(own,) the elevation (rad) of each of the vehicle's own hits above the sensor's
        horizontal plane, in the hits' order."""
        return np.arcsin(np.clip(self.directions[: self.own, 2], -1.0, 1.0))

    def _nearest(self, points: np.ndarray, k: int) -> tuple[np.ndarray, ...]:
        """The points' directions (m, 3) and ranges (m,) from the sensor, and their k nearest
        rays (m, k): indices, and whether each lies within MAX_ANGLE."""
        directions, ranges = _rays(points, self.sensor)
        nearest, distance = self.tree.k_nearest(directions, k, MAX_ANGLE)
        return directions, ranges, nearest, np.isfinite(distance)

    def clear_of_others(self, points: np.ndarray) -> np.ndarray:
        """(m,) bool: whether the NEIGHBOUR_RAYS rays nearest each point's direction (all
        within MAX_ANGLE) show nothing but the vehicle itself nearer the sensor than the point
        by more than FREE_MARGIN: no occluder stands in front of it."""
        m, k = len(points), min(NEIGHBOUR_RAYS, len(self.tree))
        if m == 0:
            return np.zeros(0, dtype=bool)
        _, ranges, nearest, found = self._nearest(points, k)
        other_nearer = np.zeros((m, k), dtype=bool)
        other_nearer[found] = (nearest[found] >= self.own) & (
            self.ranges[nearest[found]] < np.broadcast_to(ranges[:, None], (m, k))[found] - FREE_MARGIN
        )
        return found.all(axis=1) & ~other_nearer.any(axis=1)

    def _all_nearest(self, points: np.ndarray, holds) -> np.ndarray:
        """(m,) bool: every one of the NEIGHBOUR_RAYS rays nearest a point's direction lies
        within MAX_ANGLE and `holds`: holds(rays (f,) indices, ranges (f,) of their points)
        -> (f,) bool."""
        m, k = len(points), min(NEIGHBOUR_RAYS, len(self.tree))
        if m == 0:
            return np.zeros(0, dtype=bool)
        _, ranges, nearest, found = self._nearest(points, k)
        held = np.zeros((m, k), dtype=bool)
        held[found] = holds(nearest[found], np.broadcast_to(ranges[:, None], (m, k))[found])
        return found.all(axis=1) & held.all(axis=1)

    def in_view(self, points: np.ndarray) -> np.ndarray:
        """(m,) bool: every one of the NEIGHBOUR_RAYS rays nearest a point's direction (all
        within MAX_ANGLE) reached it, to within FREE_MARGIN: nothing nearer the sensor hides
        it, so the scan says whether it is empty (`seen_through`) or on a surface."""
        return self._all_nearest(points, lambda rays, ranges: self.ranges[rays] >= ranges - FREE_MARGIN)

    def seen_through(self, points: np.ndarray) -> np.ndarray:
        """(m,) bool, the filter's rule: every one of the NEIGHBOUR_RAYS rays nearest a point's
        direction (all within MAX_ANGLE) went on past it by more than FREE_MARGIN."""
        return self._all_nearest(points, lambda rays, ranges: self.ranges[rays] > ranges + FREE_MARGIN)

    def seen_at(self, points: np.ndarray) -> np.ndarray:
        """(m,) bool: every one of the NEIGHBOUR_RAYS rays nearest a point's direction (all
        within MAX_ANGLE) is one of the vehicle's own hits, within FREE_MARGIN of the point's
        range: the point lies on surface the scan saw, not on any it hides."""
        return self._all_nearest(
            points,
            lambda rays, ranges: (rays < self.own) & (np.abs(self.ranges[rays] - ranges) <= FREE_MARGIN),
        )

    def surrounding_range(self, points: np.ndarray) -> np.ndarray:
        """(m,) the range at which the rays around each point's direction hit, the training
        loss's rule: the smallest over the nearest ray on each side of the point (above, below,
        left and right) within MAX_ANGLE, among its SEARCH_RAYS nearest; -inf where a side has
        none, so that the scan says nothing of the point. A point whose own range is below it
        lies where those rays went through.

        The filter's rule (`seen_through`) is quicker to call a point seen through: a point
        beside a ring of a sparse sensor that went on past is dropped there, though the ring
        may have passed above it (on the true hidden surface of the training set, 1% of the
        points, up to 18% of a car, against 0.003% here). A dropped point costs the filter
        little, the others stand in for it, and on real cars its prediction is the better for
        it (Pred->GT 7-20% lower than with this rule); a loss that is not zero on the true
        surface would teach the model to avoid it."""
        m, k = len(points), min(SEARCH_RAYS, len(self.tree))
        if m == 0:
            return np.zeros(0)
        directions, _, nearest, found = self._nearest(points, k)
        nearest = np.where(found, nearest, 0)
        # each ray's offset from the point's direction, along the direction's up and left axes
        offset = self.directions[nearest] - directions[:, None, :]
        left = np.stack([-directions[:, 1], directions[:, 0], np.zeros(m)], axis=1)
        left /= np.maximum(np.linalg.norm(left, axis=1), 1e-9)[:, None]
        up = np.cross(directions, left)
        along_up = np.einsum("mkc,mc->mk", offset, up)
        along_left = np.einsum("mkc,mc->mk", offset, left)
        passing = np.full(m, np.inf)
        rows = np.arange(m)
        for side in (along_up >= 0, along_up <= 0, along_left >= 0, along_left <= 0):
            side &= found
            first = np.argmax(side, axis=1)  # the query's order: the nearest of that side
            passing = np.minimum(
                passing, np.where(side.any(axis=1), self.ranges[nearest[rows, first]], -np.inf)
            )
        return passing


def consistent(prediction: np.ndarray, partial: np.ndarray, context: ScanContext) -> np.ndarray:
    """(m,) bool: which predicted points (m, 3) agree with the context (module docstring);
    partial (n, 3), same frame."""
    return checker(partial, context)(prediction)


@dataclass(frozen=True, eq=False)
class Check:
    """`consistent` for one partial and context, its rays and known extent found once, for
    callers that check several sets of points against the same scan: call it on points
    (m, 3) for the (m,) bool of those that agree. lo, hi (3,): the known extent (-inf / inf
    where the scan shows none), the partial's frame. at_bumper (2, 3) bool: which of those
    ends (row 0 the low ones, row 1 the high ones) a bumper rule holds BUMPER_MARGIN past the
    partial (`known_extent`): the car ends about there, and the margin is only room for a
    nose the car's own shadow may hide."""

    context: ScanContext
    rays: Rays | None
    lo: np.ndarray
    hi: np.ndarray
    at_bumper: np.ndarray = field(default_factory=lambda: np.zeros((2, 3), dtype=bool))

    def __call__(self, prediction: np.ndarray) -> np.ndarray:
        keep = np.ones(len(prediction), dtype=bool)
        if self.context.ground is not None:
            keep &= prediction[:, 2] >= self.context.ground - GROUND_TOLERANCE
        if self.rays is None or len(prediction) == 0:
            return keep
        keep &= ~self.rays.seen_through(prediction)
        keep &= ((prediction >= self.lo) & (prediction <= self.hi)).all(axis=1)
        return keep

    def seen(self, points: np.ndarray) -> np.ndarray:
        """(m,) bool: which points (m, 3) lie on surface the scan saw (Rays.seen_at); none
        without the sensor."""
        if self.rays is None:
            return np.zeros(len(points), dtype=bool)
        return self.rays.seen_at(points)

    def open_ends(self, axis: int) -> tuple[bool, bool]:
        """Whether the known extent leaves the low and the high end of `axis` open."""
        return bool(self.lo[axis] == -np.inf), bool(self.hi[axis] == np.inf)

    def bumper_ends(self, axis: int) -> tuple[bool, bool]:
        """Whether a bumper rule holds the low and the high end of `axis` (at_bumper)."""
        return bool(self.at_bumper[0, axis]), bool(self.at_bumper[1, axis])


def checker(partial: np.ndarray, context: ScanContext) -> Check:
    """The Check of one partial (n, 3) and its context."""
    rays = Rays.of_scan(partial, context) if context.sensor is not None else None
    lo, hi, at_bumper = _known_extent(partial, context, rays)
    return Check(context, rays, lo, hi, at_bumper)


def on_ground(points: np.ndarray, context: ScanContext | None) -> np.ndarray:
    """The points with those just below the context's ground lifted onto it (a copy)."""
    points = points.copy()
    if context is not None and context.ground is not None:
        np.maximum(points[:, 2], context.ground, out=points[:, 2])
    return points


def _floor(context: ScanContext, bottom: float) -> float:
    """The ground's height (m), or the partial's bottom where the context does not give it."""
    return context.ground if context.ground is not None else bottom


def unoccluded(partial: np.ndarray, context: ScanContext) -> bool:
    """Whether the scan shows nothing between the sensor and the car: no return of `scan`
    above the ground nearer to the sensor than the car's nearest hit. False without a scan."""
    if context.sensor is None or context.scan is None:
        return False
    floor = _floor(context, float(partial[:, 2].min()))
    standing = context.scan[context.scan[:, 2] > floor + OCCLUDER_HEIGHT]
    nearest_hit = float(np.linalg.norm(partial - context.sensor, axis=1).min())
    return not (np.linalg.norm(standing - context.sensor, axis=1) < nearest_hit).any()


def known_extent(
    partial: np.ndarray, context: ScanContext, rays: Rays | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (3,): the car's extent that the scan shows (module docstring), -inf and inf
    where it shows none. rays: the partial's and the scan's rays, if the caller has them."""
    lo, hi, _ = _known_extent(partial, context, rays)
    return lo, hi


def _known_extent(
    partial: np.ndarray, context: ScanContext, rays: Rays | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """known_extent's (lo, hi), and which of its ends a bumper rule holds (Check.at_bumper)."""
    lo, hi = np.full(3, -np.inf), np.full(3, np.inf)
    at_bumper = np.zeros((2, 3), dtype=bool)
    if context.sensor is None:
        return lo, hi, at_bumper
    p_lo, p_hi = bounds(partial)
    floor = _floor(context, float(p_lo[2]))
    # A side seen no lower than the bumper band's top shows its upper body only: an occluder
    # may hide the rest without a return in the scan (a sparse sensor's rings lie farther
    # apart than a car's lower body at range: VLP-16, a car 42 m out behind another, its
    # partial 1.2 m up, its width held to what the scan saw, 0.4 m narrow)
    if unoccluded(partial, context) and p_lo[2] <= floor + BUMPER_BAND[1]:
        _bound_by_seen_sides(p_lo, p_hi, context.sensor, lo, hi)
    if rays is None:
        rays = Rays.of_scan(partial, context)
    _bound_by_ends(partial, p_lo, p_hi, context, rays, lo, hi, at_bumper)
    return lo, hi, at_bumper


def _hidden_past(slope: float) -> float:
    """How far (m) a side seen at `slope` from edge-on may reach past its last seen point: the
    rounded corner at its far end hides the more of it the nearer to edge-on it is seen."""
    return min(GRAZING_EXTENT * GRAZING / max(slope, 1e-9), MAX_HIDDEN_END)


def _bound_by_seen_sides(
    p_lo: np.ndarray, p_hi: np.ndarray, sensor: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> None:
    """A side seen whole bounds the other horizontal axis, the roof seen from above the height
    (lo and hi in place); p_lo, p_hi (3,): the partial's bounding box."""
    outside = (sensor < p_lo) | (sensor > p_hi)
    offset = np.abs(sensor[:2] - (p_lo[:2] + p_hi[:2]) / 2)
    for seen, bounded in ((1, 0), (0, 1)):
        if outside[seen]:
            past = _hidden_past(offset[seen] / max(offset[bounded], 1e-9))
            lo[bounded], hi[bounded] = p_lo[bounded] - past, p_hi[bounded] + past
    if sensor[2] > p_hi[2]:
        hi[2] = p_hi[2] + _hidden_past((sensor[2] - p_hi[2]) / max(float(np.hypot(*offset)), 1e-9))


def _probes_past(axis: int, sign: float, end: float, across: np.ndarray, heights: np.ndarray) -> np.ndarray:
    """(len(across) * len(heights), 3): a curtain of points END_PROBE past the end (`sign`: -1
    the low one, 1 the high one) of a horizontal axis, at each position across and height."""
    probes = np.zeros((len(across) * len(heights), 3))
    probes[:, axis] = end + sign * END_PROBE
    probes[:, 1 - axis] = np.repeat(across, len(heights))
    probes[:, 2] = np.tile(heights, len(across))
    return probes


def _seen_from_behind(
    axis: int, sign: float, end: float, p_lo: np.ndarray, p_hi: np.ndarray, sensor: np.ndarray
) -> bool:
    """Whether the sensor sees an end of a partial whose box is (p_lo, p_hi) from behind (the
    end at `end` along horizontal `axis`, `sign` -1 the low one, 1 the high one): not beyond
    it, and less than END_SLOPE times as far off the car's middle across as from the end along."""
    behind = sign * (end - sensor[axis])  # m the sensor stands back from the end, inward
    across = abs(sensor[1 - axis] - (p_lo[1 - axis] + p_hi[1 - axis]) / 2)
    return bool(behind > 0 and across < END_SLOPE * behind)


def _bound_by_ends(
    partial: np.ndarray,
    p_lo: np.ndarray,
    p_hi: np.ndarray,
    context: ScanContext,
    rays: Rays,
    lo: np.ndarray,
    hi: np.ndarray,
    at_bumper: np.ndarray,
) -> None:
    """Each horizontal end past which the scan saw through a curtain of probes across the car's
    whole width (or length) and height bounds that end (past a corner seen alone, a rounded
    nose may still reach further in the middle); one whose curtain is seen through above the
    bumper band alone bounds it BUMPER_MARGIN out (only a bumper or a nose can lie past it;
    along x only for a partial SEEN_LENGTH long); one still open that the partial reaches at
    bumper height (BUMPER_BAND above the ground: not a tyre seen under the body), where nothing
    but the car stands in front of the space just past it low down, bounds it BUMPER_MARGIN
    out (a car is longest at its bumpers, and an end cut off by an occluder has the occluder in
    front of what lies past it; that needs the scan's other returns); one along x still open
    that the partial reaches low, past which the probes in view were seen through, bounds it
    BUMPER_MARGIN out (`_seen_past_low_end`). No bumper rule holds for an end seen from
    behind (`_seen_from_behind`). lo, hi and at_bumper (the ends a
    bumper rule bounds, where no other bound is tighter) in place; p_lo, p_hi (3,): the
    partial's bounding box."""
    floor = _floor(context, float(p_lo[2]))
    curtain = np.linspace(floor + OCCLUDER_HEIGHT, max(p_hi[2] - 0.1, floor + OCCLUDER_HEIGHT), END_HEIGHTS)
    band_lo, band_hi = floor + BUMPER_BAND[0], floor + BUMPER_BAND[1]
    low = np.linspace(floor + OCCLUDER_HEIGHT, band_hi - 0.1, BUMPER_HEIGHTS)
    # PF-Net's guess for a shorter piece along x (a face seen from an end, far away) lies about
    # as far past its seen end as short of the far one: bounding the seen end alone shortened
    # the footprints of the study's random traffic (docs/history/completion.md)
    long_enough = p_hi[0] - p_lo[0] >= SEEN_LENGTH
    above = curtain >= band_hi  # a car too low for two rows above the band says nothing there
    for axis in (0, 1):
        across = np.linspace(p_lo[1 - axis], p_hi[1 - axis], END_ACROSS)
        for sign, end in ((-1.0, p_lo[axis]), (1.0, p_hi[axis])):
            at_end = np.abs(partial[:, axis] - end) <= END_EDGE
            if at_end.sum() < NEIGHBOUR_RAYS:
                continue  # a lone point out there is no end to speak of
            bound = None
            behind = _seen_from_behind(axis, sign, end, p_lo, p_hi, context.sensor)
            probes = _probes_past(axis, sign, end, across, curtain)
            seen = rays.seen_through(probes).reshape(END_ACROSS, -1)
            if seen.mean() >= END_SHARE:
                bound = end
            elif (
                not behind
                and (axis == 1 or long_enough)
                and above.sum() >= 2
                and seen[:, above].mean() >= END_SHARE
            ):
                bound = end + sign * BUMPER_MARGIN
            elif not behind and context.scan is not None and np.isinf(lo[axis] if sign < 0 else hi[axis]):
                bumper = ((partial[at_end, 2] >= band_lo) & (partial[at_end, 2] <= band_hi)).sum()
                if bumper >= NEIGHBOUR_RAYS and (
                    rays.clear_of_others(_probes_past(axis, sign, end, across, low)).mean()
                    >= 1.0 - BUMPER_BLOCKED
                ):
                    bound = end + sign * BUMPER_MARGIN
            if bound is None and axis == 0 and not behind and long_enough and above.any():
                # what the car's own body or an occluder hides of the curtain says nothing
                in_view = rays.in_view(probes).reshape(END_ACROSS, -1)
                if _seen_past_low_end(partial[at_end, 2], floor, p_hi[2], seen[:, above], in_view[:, above]):
                    bound = end + sign * BUMPER_MARGIN
            if bound is not None:
                side = 0 if sign < 0 else 1
                held = (lo, hi)[side]
                if sign * bound <= sign * held[axis]:
                    held[axis] = bound
                    at_bumper[side, axis] = bound != end  # past the end: a bumper rule's margin


def _seen_past_low_end(
    end_heights: np.ndarray, floor: float, top: float, seen: np.ndarray, in_view: np.ndarray
) -> bool:
    """Whether an end along x is one BUMPER_MARGIN past which bounds the car: the partial
    reaches it no higher than LOW_END above the floor, nor than LOW_END_SHARE of the height of
    its top (m) above the floor, and, of the curtain's probes above the bumper band that the
    scan has in view (`in_view`: no return nearer the sensor hides them, the car's own or an
    occluder's; at least INFORMED of them), END_SHARE or more are seen through (`seen`; at
    least NEIGHBOUR_RAYS): past an end that low only a bumper or a nose can lie.
    end_heights: the partial's heights (m) at the end; seen, in_view: the probes' bools, any
    shape alike.

    Behind an occluder the curtain's low rows are hidden, and past a far end the rows the car's
    own body stands in front of: the whole-curtain rules above leave such an end open even
    where every probe in view says the space past it is empty, and PF-Net's guess of a longer
    car then stands (a rally car's tail 0.63 m past its true end). On the bench's views 0-6 of
    the real cars and the control group (1050 ends along x, 191 of them left open) this bounds
    21, none inside its car; an end reached up to 1.0 m high instead bounds 27, 4 of them 8-40
    cm inside (the partial's end there a hood or a boot lid, the rest of it hidden below the
    occluder's edge), up to 0.65 of the partial's height 38, 10 inside. Along y it bounded 41
    more sides, none inside, but moved the mirror plane's search: the widths came out worse in
    6 of the 168 views behind occluders and better in 2 (docs/history/completion.md)."""
    if len(end_heights) == 0 or end_heights.min() > floor + min(LOW_END, LOW_END_SHARE * (top - floor)):
        return False
    through, told = int(seen.sum()), int(in_view.sum())
    return told >= INFORMED * in_view.size and through >= NEIGHBOUR_RAYS and through >= END_SHARE * told


def enforce(prediction: np.ndarray, partial: np.ndarray, context: ScanContext | None) -> np.ndarray:
    """The prediction (m, 3) with the points that contradict the context replaced by the
    others in turn (so the count stays m), and points just below the ground lifted onto it.
    Unchanged without a context, or when every point contradicts it (then nothing better is
    known)."""
    if context is None:
        return prediction
    keep = consistent(prediction, partial, context)
    if keep.any() and not keep.all():
        kept = prediction[keep]
        prediction = kept[np.arange(len(prediction)) % len(kept)]
    return on_ground(prediction, context)
