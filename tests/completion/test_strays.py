"""completion.strays: lone returns off a real car's surface, left out of the completion."""

import numpy as np
import pytest

from completion import Completer, complete
from completion.ground import ROAD_LAYER
from completion.inputs import MIN_POINTS
from completion.strays import MAX_STRAY_SHARE, STRAY_RADIUS, stray_returns
from experiments.completion_benchmark import box_crop, with_strays
from experiments.real_cars import make_view, score


@pytest.fixture(scope="module")
def view():
    return make_view("builtin:car-normal", "self-occluded", 2048, 0, caster="pybullet")


@pytest.fixture(scope="module")
def completer():
    return Completer.from_pretrained()


def lone_returns(view, count: int = 12) -> np.ndarray:
    """count returns spread 0.5-1.5 m past the car's box and at least 0.6 m from each other, as
    mixed pixels behind a silhouette and dust lie (vehicle frame, metres)."""
    rng = np.random.default_rng(3)
    out = []
    while len(out) < count:
        p = rng.uniform(view.lo - 1.5, view.hi + 1.5)
        gap = np.maximum(view.lo - p, p - view.hi).max()
        if 0.5 < gap and p[2] > 0.2 and all(np.linalg.norm(p - q) > 0.6 for q in out):
            out.append(p)
    return np.array(out)


def test_lone_returns_are_found_and_a_car_keeps_every_point(view):
    strays = lone_returns(view)
    found = stray_returns(np.concatenate([view.partial, strays]))
    assert not found[: len(view.partial)].any() and found[len(view.partial) :].all()
    assert not stray_returns(view.partial).any()
    for kind, n in (("occluded", 2048), ("self-occluded", 10048)):
        other = make_view("procedural:suv:7000000", kind, n, 1, caster="pybullet")
        assert not stray_returns(other.partial).any()
    # the benchmark's mixed pixels, pushed 0.3-1.5 m on along their rays: those alone are found
    trailing = with_strays(view, view.partial, 10, seed=0)
    gaps = np.linalg.norm(trailing[:, None] - trailing[None, len(view.partial) :], axis=2)
    gaps[len(view.partial) + np.arange(10), np.arange(10)] = np.inf
    found = stray_returns(trailing)
    assert not found[: len(view.partial)].any()
    np.testing.assert_array_equal(found[len(view.partial) :], gaps.min(axis=0) >= STRAY_RADIUS)
    assert found.sum() == 7


def test_a_cloud_with_strays_completes_as_the_car_alone(view, completer):
    strays = lone_returns(view)
    points = np.concatenate([view.partial, strays])
    known = {"sensor": view.sensor, "ground": 0.0, "top_elevation": view.top_elevation}
    got = completer.complete(points, symmetric=True, scan=view.context, **known)
    alone = completer.complete(view.partial, symmetric=True, scan=view.context, **known)
    np.testing.assert_array_equal(got.missing, alone.missing)
    np.testing.assert_array_equal(got.strays, np.arange(len(points)) >= len(view.partial))
    # the road's rule takes the same returns, the tyres' bottoms, with the strays and without
    np.testing.assert_array_equal(got.road[: len(view.partial)], alone.road)
    assert not got.road[len(view.partial) :].any() and not alone.strays.any()
    np.testing.assert_array_equal(got.completed[: len(points)], points)  # the input unchanged
    # the blind call too, and every baseline
    blind, blind_alone = completer.complete(points), completer.complete(view.partial)
    np.testing.assert_array_equal(blind.missing, blind_alone.missing)
    for method in ("box", "mirror", "none"):
        result = complete(points, method=method)
        assert result.strays[len(view.partial) :].all()
        np.testing.assert_array_equal(result.missing, complete(view.partial, method=method).missing)


def test_strays_and_the_road_in_one_crop(view, completer):
    crop, rest = box_crop(view, 0.2)
    strays = lone_returns(view, 6)
    strays[0, 2] = -0.6  # one below the road, where it would pass for the road's bottom
    points = np.concatenate([crop, strays])
    result = completer.complete(points, symmetric=True, ground=0.0, sensor=view.sensor, scan=rest)
    np.testing.assert_array_equal(result.strays, np.arange(len(points)) >= len(crop))
    road = np.zeros(len(points), dtype=bool)
    road[: len(crop)] = crop[:, 2] < ROAD_LAYER
    np.testing.assert_array_equal(result.road, road)
    assert score(result.missing, view).outside <= 0.01
    batch = completer.complete_batch([points, view.partial])
    assert batch[0].strays[len(crop) :].all() and not batch[1].strays.any()


def test_a_sparse_cloud_keeps_its_lone_points():
    rng = np.random.default_rng(0)
    # a far car seen by a coarse sensor: every point alone, all of them the car's
    sparse = rng.uniform((0, 0, 0), (4.5, 1.8, 1.5), size=(60, 3))
    assert stray_returns(sparse).sum() == 0
    dense = rng.normal(scale=0.05, size=(400, 3))
    lone = np.array([[2.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    assert stray_returns(np.concatenate([dense, lone]))[-2:].all()
    many = np.concatenate([dense, rng.uniform(3, 40, size=(int(MAX_STRAY_SHARE * 420) + 2, 3))])
    assert not stray_returns(many).any()  # more alone than a few strays: a sparse scan, kept
    # taking them would leave fewer points than completion needs
    few = np.concatenate([rng.normal(scale=0.01, size=(MIN_POINTS - 1, 3)), [[5.0, 5.0, 5.0]]])
    assert not stray_returns(few).any()
    assert STRAY_RADIUS == pytest.approx(0.3)
