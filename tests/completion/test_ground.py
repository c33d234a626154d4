"""completion.ground: the road's returns in a box crop of a real car's scan, left out of the completion."""

from dataclasses import replace

import numpy as np
import pytest

from completion import Completer, complete
from completion import ground as road_module
from completion.ground import ROAD_LAYER, ground_from_scan, off_road, road_returns
from completion.inputs import MIN_POINTS
from experiments.completion_benchmark import box_crop
from experiments.real_cars import make_view, score

MARGIN = 0.2  # m: the crop's box, the true one widened as a detector's box would be


@pytest.fixture(scope="module")
def view():
    """A real car seen from its side, with the road beside and under it in the scan."""
    return make_view("builtin:car-normal", "self-occluded", 2048, 0, caster="pybullet")


@pytest.fixture(scope="module")
def crop(view):
    """(crop, road, rest): the partial followed by the scan's returns inside the box (the road,
    1.5 cm of height noise), which of the crop's points are those, and the scan's others."""
    scan = view.context.copy()
    scan[:, 2] += np.random.default_rng(0).normal(0.0, 0.015, len(scan)) * (scan[:, 2] < 0.01)
    points, rest = box_crop(replace(view, context=scan), MARGIN)
    road = np.arange(len(points)) >= len(view.partial)
    assert road.sum() > 300 and (np.abs(points[road, 2]) < 0.08).all()  # the road, and only the road
    return points, road, rest


@pytest.fixture(scope="module")
def completer():
    return Completer.from_pretrained()


def test_a_known_ground_takes_every_return_near_it_and_nothing_above(crop):
    points, road, _ = crop
    found = road_returns(points, ground=0.0)
    assert found[road].all()
    np.testing.assert_array_equal(found, points[:, 2] < ROAD_LAYER)
    assert found[~road].sum() < 0.01 * (~road).sum()  # a tyre's last few centimetres


def test_without_the_ground_the_road_is_found_and_a_car_alone_keeps_every_point(view, crop):
    points, road, _ = crop
    found = road_returns(points)
    assert found[road].mean() > 0.95
    assert (points[found & ~road, 2] < 0.1).all()  # of the car, only its lowest returns
    assert not road_returns(view.partial).any()
    other = make_view("procedural:suv:7000000", "occluded", 10048, 1, caster="pybullet")
    assert not road_returns(other.partial).any()


def test_the_crop_completes_as_the_car_alone_with_the_road_among_the_scans_returns(view, crop, completer):
    points, _, rest = crop
    known = {"sensor": view.sensor, "ground": 0.0, "top_elevation": view.top_elevation}
    cropped = completer.complete(points, symmetric=True, scan=rest, **known)
    # the caller's own cut: the car's returns, the road's among the scan's others
    car = points[:, 2] >= ROAD_LAYER
    alone = completer.complete(
        points[car], symmetric=True, scan=np.concatenate([rest, points[~car]]), **known
    )
    np.testing.assert_allclose(cropped.missing, alone.missing, atol=1e-6)
    np.testing.assert_array_equal(cropped.road, ~car)
    np.testing.assert_array_equal(cropped.completed[: len(points)], points)  # the input unchanged
    s = score(cropped.missing, view)
    assert s.outside <= 0.01 and (cropped.missing[:, 2] >= 0.0).all()


def test_every_method_and_the_batch_leave_the_road_out(crop):
    points, road, _ = crop
    for method in ("box", "mirror", "none"):
        result = complete(points, method=method, ground=0.0)
        assert result.road[road].all() and result.road.sum() < road.sum() + 0.01 * len(points)
        assert result.missing[:, 2].min() >= ROAD_LAYER - 1e-9 or method == "box"
    batch = Completer.from_pretrained().complete_batch(
        [points, points[~road]], contexts=[{"ground": 0.0}] * 2
    )
    assert batch[0].road[road].all()
    np.testing.assert_array_equal(batch[1].road, points[~road, 2] < ROAD_LAYER)  # a tyre's bottom


def test_a_car_seen_in_part_keeps_its_flat_roof_and_without_the_ground_its_low_returns(view):
    # a roof seen alone over another car is as flat and dense as a road
    roof = view.partial[view.partial[:, 2] > view.partial[:, 2].max() - 0.15]
    assert len(roof) >= 100 and not road_returns(roof).any()
    # a car's low parts seen under an occluder: a few returns near the road, the rest high up;
    # without the ground they look as the road's few would, and stay
    high = view.partial[view.partial[:, 2] > 0.6]
    low = view.partial[view.partial[:, 2] < ROAD_LAYER][:6]
    assert len(low) == 6
    seen = np.concatenate([high, low])
    assert not road_returns(seen).any()
    # told the ground, every return less than ROAD_LAYER above it goes, a tyre's too
    np.testing.assert_array_equal(road_returns(seen, ground=0.0), np.arange(len(seen)) >= len(high))


def test_a_known_ground_takes_a_crops_few_road_returns(view):
    # a crop whose road is a few rings holds no dense layer at the bottom: told the ground,
    # its returns go all the same, and without it they stay (a tyre's would look the same)
    rng = np.random.default_rng(3)
    xy = view.partial[:, :2].min(0) - 0.15 + rng.random((8, 2)) * 0.1
    road = np.column_stack([xy, rng.normal(0.0, 0.01, 8)])
    points = np.concatenate([view.partial[view.partial[:, 2] >= ROAD_LAYER], road])
    found = road_returns(points, ground=0.0)
    np.testing.assert_array_equal(found, np.arange(len(points)) >= len(points) - 8)
    assert not road_returns(points).any()


def test_a_cloud_that_is_nearly_all_road_is_a_clear_error(crop):
    points, road, _ = crop
    car = np.argsort(np.where(road, -np.inf, points[:, 2]))[-(MIN_POINTS - 2) :]  # its highest
    few = np.concatenate([points[road], points[car]])
    with pytest.raises(ValueError, match=r"points lie less than 0.05 m above the ground z = 0 .* leaves 30"):
        complete(few, ground=0.0)
    with pytest.raises(ValueError, match=r"lie in a flat layer at its bottom .* leaves 30"):
        complete(few)
    with pytest.raises(ValueError, match=r"cloud 1: .*the road's returns"):
        Completer.from_pretrained().complete_batch([points, few], contexts=[{"ground": 0.0}] * 2)
    with pytest.raises(ValueError, match="ground must be a finite height"):
        complete(points, ground=float("nan"))


def test_the_road_joins_the_scan_only_where_there_is_one(crop, view):
    points, _, rest = crop
    from completion.consistency import ScanContext

    car, found, context = off_road(points, ScanContext.of(view.sensor, 0.0, rest))
    assert len(car) == (~found).sum() and len(context.scan) == len(rest) + found.sum()
    # without a scan the road does not become one: a scan tells what stands around the car
    _, _, bare = off_road(points, ScanContext.of(view.sensor, 0.0))
    assert bare.scan is None


def test_the_scans_road_gives_the_ground(view, crop):
    points, _, rest = crop
    noisy = view.context.copy()
    noisy[:, 2] += np.random.default_rng(1).normal(0.0, 0.015, len(noisy)) * (noisy[:, 2] < 0.01)
    assert abs(ground_from_scan(view.partial, noisy)) < 0.005
    assert abs(ground_from_scan(points, rest)) < 0.005  # around a box crop: the road outside it
    # the same road 1.73 m down (KITTI's frame): the height moves with it
    down = np.array([0.0, 0.0, -1.73])
    assert abs(ground_from_scan(view.partial + down, noisy + down) + 1.73) < 0.005
    # a road rising 5% along the car: its lowest around the car, below the car's bottom
    sloped = noisy.copy()
    sloped[:, 2] += 0.05 * sloped[:, 0] * (noisy[:, 2] < 0.05)
    assert -0.6 < ground_from_scan(view.partial, sloped) < -0.05
    assert not road_returns(view.partial, ground_from_scan(view.partial, sloped)).any()
    # a scan without a road near the car, or none at all, gives no ground
    assert ground_from_scan(view.partial, noisy + np.array([30.0, 0.0, 0.0])) is None
    assert ground_from_scan(view.partial, noisy[:0]) is None


@pytest.fixture(scope="module")
def occluded_without_road():
    """A car behind an occluder whose scan's road returns are taken away: its lowest flat slab
    of returns is a ring across the occluder's side."""
    v = make_view("builtin:car-microcargo", "occluded", 10048, 1, caster="pybullet")
    return v, v.context[v.context[:, 2] > ROAD_LAYER]


def test_a_ring_across_an_occluders_side_is_not_the_road(occluded_without_road, monkeypatch):
    v, scan = occluded_without_road
    assert ground_from_scan(v.partial, scan) is None
    # what the check stands against: with returns standing on the slab allowed, the ring is taken
    monkeypatch.setattr(road_module, "ON_SHARE", 1.0)
    taken = ground_from_scan(v.partial, scan)
    assert taken is not None and taken > 0.3


def test_complete_told_the_scan_but_not_the_ground_holds_to_the_road_it_shows(view, crop, completer):
    points, road, rest = crop
    known = {"sensor": view.sensor, "top_elevation": view.top_elevation}
    shown = completer.complete(points, symmetric=True, scan=rest, **known)
    told = completer.complete(points, symmetric=True, scan=rest, ground=0.0, **known)
    assert abs(shown.ground) < 0.005 and told.ground == 0.0
    assert shown.road[road].all() and (shown.road != told.road).sum() <= 0.01 * len(points)
    assert shown.missing[:, 2].min() >= shown.ground
    assert score(shown.missing, view).outside <= 0.01
    np.testing.assert_allclose(shown.missing, told.missing, atol=0.05)
    # without the scan nothing tells the ground; the baselines and the batch take it too
    assert completer.complete(points, symmetric=True, sensor=view.sensor).ground is None
    assert abs(complete(points, method="mirror", scan=rest, sensor=view.sensor).ground) < 0.005
    batch = completer.complete_batch([points], contexts=[{"scan": rest, **known}])
    assert abs(batch[0].ground) < 0.005 and batch[0].road[road].all()
