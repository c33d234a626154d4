import math

import pytest

from scene.generate import make_scenario
from scene.model import RoadParams
from scene.situations import SITUATIONS, random_traffic
from scene.vehicle_types import BODY_TYPES, vehicle_dims


def test_vehicle_dims_are_seeded_and_inside_their_type():
    for body, t in BODY_TYPES.items():
        for seed in range(20):
            d = vehicle_dims(body, seed)
            assert t.length[0] <= d.length <= t.length[1] and t.width[0] <= d.width <= t.width[1]
            assert t.height[0] <= d.height <= t.height[1]
            assert d == vehicle_dims(body, seed) and d.mesh_id == f"procedural:{body}:{seed}"
    with pytest.raises(ValueError, match="unknown body type 'tank'"):
        vehicle_dims("tank", 1)


@pytest.mark.parametrize("name", sorted(SITUATIONS))
def test_situations_put_three_different_cars_around_the_ego(name):
    s = make_scenario("sumo", name, seed=1, duration=3.0)
    first = s.frames[0]
    assert first.ego.y == pytest.approx(-1.6) and abs(first.ego.yaw) < 1e-9
    assert len(first.others) == 3
    assert len({a.mesh_id for a in first.actors}) == 4  # all different vehicles
    assert {a.y > 0 for a in first.others} == {True, False}  # traffic both ways
    for a in first.others:  # every car near the ego, ahead of it
        assert 0 < a.x - first.ego.x < 150
    assert s.provenance["situation"] == name


def test_the_overtaking_situation_overtakes():
    s = make_scenario("sumo", "overtaking", seed=0, duration=20.0)
    assert any(f.ego.y > 0 for f in s.frames)
    van = [next(a for a in f.others if a.id == "slow_van") for f in s.frames]
    assert s.frames[-1].ego.x > van[-1].x


def test_random_traffic_is_seeded_spaced_and_on_the_road():
    road = RoadParams()
    a, b = random_traffic(road, 4, density=30.0), random_traffic(road, 4, density=30.0)
    assert a == b and a != random_traffic(road, 5, density=30.0)
    for lane in ("east_0", "west_0"):
        on_lane = sorted((v for v in a if v.lane == lane), key=lambda v: v.position)
        assert len(on_lane) > 5
        for front, back in zip(on_lane[1:], on_lane, strict=False):
            assert (
                front.position - back.position
                >= (front.length + back.length) / 2 + 3.5 + 1.2 * back.speed - 1e-9
            )
        assert on_lane[-1].position + on_lane[-1].length / 2 <= road.length
    s = make_scenario("sumo", "random", seed=4, duration=1.0, density=10.0)
    assert len(s.frames[0].others) == len(random_traffic(road, 4, density=10.0)) - 1


@pytest.mark.parametrize("name", sorted(SITUATIONS))
def test_situations_on_highway_env(name):
    s = make_scenario("highway", name, seed=1, duration=2.0)
    first = s.frames[0]
    sumo = make_scenario("sumo", name, seed=1, duration=0.0).frames[0]
    assert sorted(a.id for a in first.actors) == sorted(a.id for a in sumo.actors)
    by_id = {a.id: a for a in sumo.actors}
    for a in first.actors:  # the same places (up to the roads' lane offsets), sizes and meshes
        b = by_id[a.id]
        assert a.x == pytest.approx(b.x) and (a.y > 0) == (b.y > 0) and a.mesh_id == b.mesh_id
        assert (a.length, a.width, a.height) == (b.length, b.width, b.height)
    assert s.frames[-1].ego.x > first.ego.x


def test_backend_and_situation_names_are_checked():
    s = make_scenario("highway", "random", seed=2, duration=0.5)
    assert s.backend == "highway" and s.provenance["situation"] == "random"
    with pytest.raises(ValueError, match="unknown backend 'carla'"):
        make_scenario("carla", "random")
    with pytest.raises(ValueError, match="unknown situation 'parking'"):
        make_scenario("sumo", "parking")
    with pytest.raises(ValueError, match="density"):
        random_traffic(RoadParams(), 1, density=-1.0)
    assert math.isfinite(s.frames[-1].time)


@pytest.mark.parametrize("name", ["following", "oncoming_behind_lead"])
def test_following_situations_keep_the_ego_in_its_lane(name):
    s = make_scenario("sumo", name, seed=0, duration=12.0)
    assert all(f.ego.y == pytest.approx(-1.6) for f in s.frames)
