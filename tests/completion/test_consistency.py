"""completion.consistency: predicted points held to what the scan saw, on real geometry."""

import numpy as np
import pytest

from completion.consistency import (
    BUMPER_MARGIN,
    MAX_HIDDEN_END,
    SEEN_LENGTH,
    ScanContext,
    checker,
    consistent,
    enforce,
    known_extent,
)

SENSOR = np.array([0.0, -10.0, 1.8])  # beside a car at the origin, looking along +y


def _side(rng, n=3000):
    """The near side (y = -0.9) and roof edge of a 4.4 x 1.8 x 1.5 m box car at the origin."""
    side = np.column_stack([rng.uniform(-2.2, 2.2, n), np.full(n, -0.9), rng.uniform(0.3, 1.5, n)])
    roof = np.column_stack(
        [rng.uniform(-2.2, 2.2, n // 3), rng.uniform(-0.9, 0.0, n // 3), np.full(n // 3, 1.5)]
    )
    return np.concatenate([side, roof])


def _wall(rng, x_range, z_range, y=-6.0, n=600):
    """Returns of an occluder, a wall across the sensor's view at y."""
    return np.column_stack([rng.uniform(*x_range, n), np.full(n, y), rng.uniform(*z_range, n)])


def _behind(points, x_range, z_range, y=-6.0):
    """(n,) bool: which points the wall at y (x_range by z_range) hides from SENSOR."""
    t = (y - SENSOR[1]) / (points[:, 1] - SENSOR[1])
    at = SENSOR + t[:, None] * (points - SENSOR)
    inside_x = (at[:, 0] >= x_range[0]) & (at[:, 0] <= x_range[1])
    return inside_x & (at[:, 2] >= z_range[0]) & (at[:, 2] <= z_range[1])


def _scanned_behind_wall(rng, partial, ground, x_range, z_range):
    """The partial and the ground as a scan behind the wall sees them, and the scan's other
    returns (the ground it does not hide, the wall)."""
    seen = partial[~_behind(partial, x_range, z_range)]
    scan = np.concatenate([ground[~_behind(ground, x_range, z_range)], _wall(rng, x_range, z_range)])
    return seen, scan


def _ground_behind(rng, n=4000, across=4.0, behind=8.0):
    """Ground returns around the car, as the sensor's rays past it would give: x within
    +-across, y from -3 m to `behind`."""
    xy = np.column_stack([rng.uniform(-across, across, n), rng.uniform(-3.0, behind, n)])
    outside = (np.abs(xy[:, 0]) > 2.25) | (xy[:, 1] > 0.9) | (xy[:, 1] < -0.95)
    return np.column_stack([xy[outside], np.zeros(outside.sum())])


def test_the_context_is_validated_with_the_value_in_the_message():
    assert ScanContext.of() is None
    with pytest.raises(ValueError, match=r"sensor must be a finite \(3,\)"):
        ScanContext.of(sensor=[0.0, 1.0])
    with pytest.raises(ValueError, match="sensor must be a finite"):
        ScanContext.of(sensor=[0.0, np.nan, 1.0])
    with pytest.raises(ValueError, match="ground must be a height"):
        ScanContext.of(ground="low")
    with pytest.raises(ValueError, match="ground must be a finite"):
        ScanContext.of(ground=np.inf)
    with pytest.raises(ValueError, match=r"scan must have shape \(m, 3\), got \(4, 2\)"):
        ScanContext.of(sensor=SENSOR, scan=np.zeros((4, 2)))
    with pytest.raises(ValueError, match="scan has NaN"):
        ScanContext.of(sensor=SENSOR, scan=np.full((4, 3), np.nan))
    with pytest.raises(ValueError, match="need the sensor"):
        ScanContext.of(scan=np.zeros((4, 3)))
    with pytest.raises(ValueError, match="top_elevation must be an angle in radians, got 'up'"):
        ScanContext.of(sensor=SENSOR, top_elevation="up")
    for bad in (np.nan, 2.0, -np.inf):
        with pytest.raises(ValueError, match="top_elevation must be a finite angle"):
            ScanContext.of(sensor=SENSOR, top_elevation=bad)
    with pytest.raises(ValueError, match="top_elevation needs the sensor"):
        ScanContext.of(top_elevation=0.03)
    assert ScanContext.of(sensor=SENSOR, top_elevation=np.radians(2.0)).top_elevation == pytest.approx(
        0.0349, abs=1e-4
    )


def test_points_in_front_of_the_seen_side_and_below_the_ground_contradict_it():
    rng = np.random.default_rng(0)
    partial = _side(rng)
    context = ScanContext.of(sensor=SENSOR, ground=0.0)
    far_side = np.column_stack([rng.uniform(-2.0, 2.0, 200), np.full(200, 0.9), rng.uniform(0.4, 1.4, 200)])
    in_front = far_side - (0.0, 2.5, 0.0)  # between the sensor and the seen side: seen through
    below = far_side * (1, 1, 0) - (0, 0, 0.3)
    assert consistent(far_side, partial, context).all()
    assert not consistent(in_front, partial, context).any()
    assert not consistent(below, partial, context).any()
    lifted = enforce(far_side * (1, 1, 0) - (0, 0, 0.02), partial, context)
    assert lifted[:, 2].min() == 0.0  # within the tolerance: put onto the ground


def test_points_on_the_seen_side_are_seen_those_behind_or_in_front_of_it_are_not():
    rng = np.random.default_rng(10)
    # an occluder's returns, 4 m in front of the car, and the car's side less what it hides
    wall = _wall(rng, (-1.0, 1.0), (0.3, 1.2))
    partial = _side(rng)
    partial = partial[~_behind(partial, (-1.0, 1.0), (0.3, 1.2))]
    check = checker(partial, ScanContext.of(sensor=SENSOR, ground=0.0, scan=wall))
    on_side = np.column_stack([rng.uniform(-2.0, 2.0, 400), np.full(400, -0.9), rng.uniform(0.4, 1.4, 400)])
    on_side = on_side[~_behind(on_side, (-1.2, 1.2), (0.2, 1.3))]  # clear of the wall's shadow
    assert check.seen(on_side + np.array([0.0, 0.1, 0.0])).all()  # within FREE_MARGIN of the hits
    assert not check.seen(on_side + np.array([0.0, 1.8, 0.0])).any()  # the far side, hidden behind it
    assert not check.seen(on_side - (0.0, 1.0, 0.0)).any()  # in front of it, seen through
    # where the nearest rays are the occluder's, the car's surface there was not seen
    on_wall = np.column_stack([rng.uniform(-0.5, 0.5, 50), np.full(50, -6.0), rng.uniform(0.5, 1.0, 50)])
    assert not check.seen(on_wall).any()
    blind = checker(partial, ScanContext.of(ground=0.0))  # without the sensor: nothing is seen
    assert not blind.seen(on_side).any()


def test_a_side_seen_whole_bounds_the_length_unless_something_stands_in_front():
    rng = np.random.default_rng(1)
    partial, ground = _side(rng), _ground_behind(rng)
    past_bumper = np.column_stack(
        [rng.uniform(2.5, 3.0, 100), rng.uniform(-0.8, 0.8, 100), rng.uniform(0.3, 1.2, 100)]
    )
    clear = ScanContext.of(sensor=SENSOR, ground=0.0, scan=ground)
    lo, hi = known_extent(partial, clear)
    assert lo[0] == pytest.approx(partial[:, 0].min()) and hi[0] == pytest.approx(partial[:, 0].max())
    assert checker(partial, clear).bumper_ends(0) == (False, False)  # seen past, not a bumper's margin
    assert np.isinf(hi[1])  # the far side is not seen (the near one bounds only itself)
    assert lo[1] <= partial[:, 1].min()
    # the roof is seen from above, but at 2 degrees: all of it only as far as MAX_HIDDEN_END
    assert hi[2] == pytest.approx(1.5 + MAX_HIDDEN_END)
    high = ScanContext.of(
        sensor=SENSOR + np.array([0.0, 0.0, 4.0]), ground=0.0, scan=ground
    )  # 24 degrees: 17 cm
    assert 1.5 < known_extent(partial, high)[1][2] < 1.5 + 0.2
    assert not consistent(past_bumper, partial, clear).any()
    # an occluder standing before the whole side, hiding all but its top: neither the side's
    # ends nor its bumpers say anything
    seen, scan = _scanned_behind_wall(rng, partial, ground, (-3.0, 3.0), (0.0, 1.6))
    lo, hi = known_extent(seen, ScanContext.of(sensor=SENSOR, ground=0.0, scan=scan))
    assert np.isinf([lo[0], hi[0], hi[1]]).all()
    without_scan = ScanContext.of(sensor=SENSOR, ground=0.0)
    assert np.isinf(known_extent(partial, without_scan)[1]).all()  # nothing known to stand clear


def test_a_side_seen_only_above_the_bumpers_bounds_nothing_across_though_no_occluder_shows():
    # an occluder hides the car's lower body and no ray of the scan meets it (a sparse sensor's
    # rings passing above and below it): only the upper body is seen, which says nothing of
    # what lies behind it, nor (seen from the side) of how high the far roof goes
    rng = np.random.default_rng(2)
    whole, ground = _side(rng), _ground_behind(rng)
    upper = whole[whole[:, 2] > 0.9]
    clear = ScanContext.of(sensor=SENSOR, ground=0.0, scan=ground)
    assert known_extent(whole, clear)[1][2] == pytest.approx(1.5 + MAX_HIDDEN_END)
    assert np.isinf(known_extent(upper, clear)[1][2])
    # without the ground's height the partial's own bottom stands for it, as before
    assert np.isfinite(known_extent(upper, ScanContext.of(sensor=SENSOR, scan=ground))[1][2])


def test_an_end_reached_at_bumper_height_bounds_the_car_behind_an_occluder():
    rng = np.random.default_rng(4)
    partial, ground = _side(rng), _ground_behind(rng)
    # an occluder before the middle of the side: the seen side no longer bounds the length
    middle = ((-0.4, 0.4), (0.0, 1.4))
    seen, scan = _scanned_behind_wall(rng, partial, ground, *middle)
    context = ScanContext.of(sensor=SENSOR, ground=0.0, scan=scan)
    lo, hi = known_extent(seen, context)
    # both ends reach down to the bumpers (the side from 0.3 m up) with nothing but the car
    # in front of the space past them: bounded BUMPER_MARGIN out
    assert lo[0] == pytest.approx(seen[:, 0].min() - BUMPER_MARGIN)
    assert hi[0] == pytest.approx(seen[:, 0].max() + BUMPER_MARGIN)
    check = checker(seen, context)
    np.testing.assert_array_equal(np.stack([check.lo, check.hi]), np.stack([lo, hi]))
    assert check.bumper_ends(0) == (True, True)
    # an end seen only above the bumpers (a hood or a trunk may reach further below) stays open
    high_front = seen[(seen[:, 0] < 1.8) | (seen[:, 2] > 1.0)]
    assert np.isinf(known_extent(high_front, ScanContext.of(sensor=SENSOR, ground=0.0, scan=scan))[1][0])
    # nor does a tyre seen under the body (points below BUMPER_BAND) make an end
    tyre = np.column_stack([rng.uniform(2.6, 2.7, 20), np.full(20, -0.9), rng.uniform(0.0, 0.1, 20)])
    with_tyre = np.concatenate([high_front, tyre])
    assert np.isinf(known_extent(with_tyre, ScanContext.of(sensor=SENSOR, ground=0.0, scan=scan))[1][0])


def _hooded(rng, n=3000):
    """The near side and top of a box car whose front metre is a hood 1.0 m high (x 1.2..2.2)
    in front of a 1.5 m cabin."""
    side = np.column_stack([rng.uniform(-2.2, 2.2, n), np.full(n, -0.9), rng.uniform(0.3, 1.5, n)])
    side = side[(side[:, 0] < 1.2) | (side[:, 2] <= 1.0)]
    x = rng.uniform(-2.2, 2.2, n // 3)
    top = np.column_stack([x, rng.uniform(-0.9, 0.0, n // 3), np.where(x < 1.2, 1.5, 1.0)])
    return np.concatenate([side, top])


def test_an_end_seen_clear_above_the_bumpers_bounds_the_car_behind_a_low_occluder(monkeypatch):
    import completion.consistency as consistency

    # the bumper rule off (no share of blocked probes is low enough): these ends are bounded
    # by the space seen above the bumper band alone
    monkeypatch.setattr(consistency, "BUMPER_BLOCKED", -1.0)
    rng = np.random.default_rng(5)
    ground = _ground_behind(rng, 40000, 16.0, 45.0)  # out to where rays over an occluder land
    # a wall before the whole side hiding it below about 0.8 m: no end reaches the bumpers,
    # but the rays over the wall went on past both ends above them
    seen, scan = _scanned_behind_wall(rng, _side(rng), ground, (-3.0, 3.0), (0.0, 1.36))
    assert 0.7 < seen[:, 2].min() < 0.85
    lo, hi = known_extent(seen, ScanContext.of(sensor=SENSOR, ground=0.0, scan=scan))
    assert lo[0] == pytest.approx(seen[:, 0].min() - BUMPER_MARGIN)
    assert hi[0] == pytest.approx(seen[:, 0].max() + BUMPER_MARGIN)
    # a face seen from an end, not the car's length: its ends along x stay open (PF-Net guesses
    # the car past them), its sides are bounded
    piece = seen[seen[:, 0] > 0.5]
    lo, hi = known_extent(piece, ScanContext.of(sensor=SENSOR, ground=0.0, scan=scan))
    assert piece[:, 0].max() - piece[:, 0].min() < SEEN_LENGTH
    assert np.isinf(hi[0])
    # a hood hidden past the cabin's end fills the space just past it above the bumpers: the
    # front stays open (the rear, a vertical end, is bounded as before)
    car = _hooded(rng)
    seen, scan = _scanned_behind_wall(rng, car, ground, (-3.0, 3.0), (0.0, 1.5))
    assert seen[:, 0].max() < 1.25  # the hood is hidden
    lo, hi = known_extent(seen, ScanContext.of(sensor=SENSOR, ground=0.0, scan=scan))
    assert np.isinf(hi[0])
    # seen down to the bumpers' top, the hood's end bounds the car
    seen, scan = _scanned_behind_wall(rng, car, ground, (-3.0, 3.0), (0.0, 1.36))
    lo, hi = known_extent(seen, ScanContext.of(sensor=SENSOR, ground=0.0, scan=scan))
    assert hi[0] == pytest.approx(seen[:, 0].max() + BUMPER_MARGIN)


def test_the_check_holds_the_prediction_to_the_known_extent_itself():
    # no slack on top of the known extent's own allowances: a flat margin there widened the
    # completed footprint where the scan shows the whole car (completion.consistency)
    rng = np.random.default_rng(3)
    partial, ground = _side(rng), _ground_behind(rng)
    context = ScanContext.of(sensor=SENSOR, ground=0.0, scan=ground)
    end = partial[:, 0].max()
    hidden = np.array([[end - 0.02, 0.5, 1.0], [end + 0.02, 0.5, 1.0]])  # behind the seen side
    assert known_extent(partial, context)[1][0] == pytest.approx(end, abs=1e-3)
    assert consistent(hidden, partial, context).tolist() == [True, False]
    # the Check carries that extent for the fusion's mirror plane, and tests as consistent does
    check = checker(partial, context)
    np.testing.assert_array_equal(np.stack([check.lo, check.hi]), np.stack(known_extent(partial, context)))
    assert check(hidden).tolist() == [True, False]


def test_enforce_keeps_the_count_and_drops_what_contradicts():
    rng = np.random.default_rng(2)
    partial = _side(rng)
    context = ScanContext.of(sensor=SENSOR, ground=0.0)
    good = np.column_stack([rng.uniform(-2.0, 2.0, 100), np.full(100, 0.9), rng.uniform(0.4, 1.4, 100)])
    bad = good - (0.0, 2.5, 0.0)
    out = enforce(np.concatenate([good, bad]), partial, context)
    assert out.shape == (200, 3)
    assert np.isin(out.view([("", out.dtype)] * 3), good.view([("", good.dtype)] * 3)).all()
    assert enforce(bad, partial, None) is bad  # no context: unchanged


@pytest.fixture(scope="module")
def real_views():
    """A real car mesh (SUMO's), scanned by pybullet in self-occluded views and behind occluders."""
    from experiments.real_cars import VIEWS, make_view

    return [
        make_view("builtin:car-normal", view, 2048, i, caster="pybullet") for view in VIEWS for i in range(3)
    ]


def test_an_end_seen_from_behind_is_not_bounded_by_the_bumpers_it_shows():
    # a 2.1 m minibus seen broadside from 7 m by a sensor 2.0 m up, below its roof: the partial
    # is its near side, 0.4 m deep where its bumpers' corners wrap round, and the far side of
    # its width lies in its own shadow. Those corners reach the partial's far y at bumper
    # height with nothing but the car in front of the space past them, which bounded the
    # width there, 1.3 m inside the true far side
    from experiments.real_cars import make_view

    v = make_view("procedural:minibus:7000000", "self-occluded", 2048, 1, caster="pybullet")
    assert v.sensor[1] > 6 and abs(v.sensor[0]) < 0.5 and v.partial[:, 1].min() > 0.5  # as described
    lo, hi = known_extent(v.partial, ScanContext.of(v.sensor, 0.0, v.context))
    assert lo[1] <= v.lo[1]  # the far side is left open (or bounded outside the car)
    # its length, seen from the side, is still bounded, within centimetres of the truth
    assert np.isfinite([lo[0], hi[0]]).all()
    assert abs(lo[0] - v.lo[0]) < 0.1 and abs(hi[0] - v.hi[0]) < 0.1


def test_the_known_extent_of_real_scans_keeps_the_whole_true_car(real_views):
    for v in real_views:
        lo, hi = known_extent(v.partial, ScanContext.of(v.sensor, 0.0, v.context))
        inside = ((v.complete >= lo) & (v.complete <= hi)).all(axis=1)  # the check's own bound
        assert inside.all(), (v.view, v.sensor, lo, hi)


def test_the_ends_the_scan_saw_past_bound_the_car_even_behind_an_occluder(real_views, monkeypatch):
    import completion.consistency as consistency

    monkeypatch.setattr(consistency, "BUMPER_BAND", (9.0, 9.5))  # the curtain alone (bumpers: below)
    for v in real_views:
        lo, hi = known_extent(v.partial, ScanContext.of(v.sensor, 0.0, v.context))
        if v.view == "self-occluded":  # nothing in front: the length is bounded at both ends
            assert np.isfinite([lo[0], hi[0]]).all()
            assert hi[0] - lo[0] < (v.hi[0] - v.lo[0]) + 0.5
    # behind an occluder, the end past which the scan's rays went (the far side, seen over the
    # car's roof and past its flank) is bounded, within centimetres of the true one
    bounded = [
        (lo, hi, v)
        for v in real_views
        if v.view == "occluded"
        for lo, hi in [known_extent(v.partial, ScanContext.of(v.sensor, 0.0, v.context))]
        if np.isfinite(np.concatenate([lo[:2], hi[:2]])).any()
    ]
    assert bounded
    for lo, hi, v in bounded:
        finite_lo, finite_hi = np.isfinite(lo[:2]), np.isfinite(hi[:2])
        assert (np.abs(lo[:2] - v.lo[:2])[finite_lo] < 0.1).all() and (
            np.abs(hi[:2] - v.hi[:2])[finite_hi] < 0.1
        ).all()


def test_an_end_bounded_behind_an_occluder_lies_outside_the_true_car(real_views, monkeypatch):
    import completion.consistency as consistency

    def extent(v):
        return known_extent(v.partial, ScanContext.of(v.sensor, 0.0, v.context))

    occluded = [v for v in real_views if v.view == "occluded"]
    with_bumpers = [extent(v) for v in occluded]
    # no point is a bumper's, and no curtain height lies above the band
    monkeypatch.setattr(consistency, "BUMPER_BAND", (9.0, 9.5))
    without = [extent(v) for v in occluded]
    newly = 0
    for v, (lo, hi), (lo0, hi0) in zip(occluded, with_bumpers, without, strict=True):
        for bound, before, true, outward in ((lo, lo0, v.lo, -1.0), (hi, hi0, v.hi, 1.0)):
            new = np.isfinite(bound[:2]) & np.isinf(before[:2])
            newly += int(new.sum())
            # never inside the true car; the margin past the partial's end, which range noise
            # and a side mirror put up to centimetres past the true box
            gap = outward * (bound[:2] - true[:2])[new]
            assert ((gap > -0.02) & (gap < BUMPER_MARGIN + 0.1)).all(), (v.sensor, bound, true)
    assert newly >= 1


def test_an_end_reached_low_is_bounded_by_the_probes_the_scan_has_in_view(monkeypatch):
    import completion.consistency as consistency
    from experiments.real_cars import make_view

    # a minibus behind an occluder, its rear reached at sill height: past it the curtain's low
    # rows are hidden by the occluder and much of the rest by the bus's own body, so the
    # whole-curtain rules leave the rear open; the probes the scan has in view there were all
    # seen through
    v = make_view("builtin:car-minibus", "occluded", 10048, 2, caster="pybullet")
    context = ScanContext.of(v.sensor, 0.0, v.context)
    rear = v.partial[:, 0].min()
    at_end = v.partial[np.abs(v.partial[:, 0] - rear) <= consistency.END_EDGE]
    assert at_end[:, 2].min() <= consistency.LOW_END  # as described
    lo = known_extent(v.partial, context)[0]
    assert lo[0] == pytest.approx(rear - BUMPER_MARGIN)
    assert lo[0] <= v.lo[0]  # outside the true bus
    assert checker(v.partial, context).bumper_ends(0)[0]
    # reached only higher (a cabin seen over an occluder, its hood or boot hidden) it stays open
    monkeypatch.setattr(consistency, "LOW_END", at_end[:, 2].min() - 0.01)
    assert np.isinf(known_extent(v.partial, context)[0][0])


def test_the_probes_in_view_must_be_enough_and_seen_through():
    from completion.consistency import _seen_past_low_end as bounds

    low, seen, told = np.array([0.5, 1.2]), np.zeros(27, dtype=bool), np.zeros(27, dtype=bool)
    told[:9] = seen[:9] = True
    assert bounds(low, 0.0, 1.5, seen, told) is True  # a third in view, all seen through
    assert bounds(low + 0.5, 0.5, 2.0, seen, told) is True  # heights from the floor
    assert bounds(low + 0.5, 0.0, 2.0, seen, told) is False  # the end reached no lower than 1.0 m
    assert bounds(low, 0.0, 0.8, seen, told) is False  # 0.5 m is 62% of a car 0.8 m high
    told[:7] = seen[:7] = True
    told[7:9] = seen[7:9] = False
    assert bounds(low, 0.0, 1.5, seen, told) is False  # 7 of 27 in view: too few to say
    told[7:12] = True  # 12 in view, 7 seen through, the rest on a surface past the end
    assert bounds(low, 0.0, 1.5, seen, told) is False
    assert bounds(np.zeros(0), 0.0, 1.5, seen, told) is False
