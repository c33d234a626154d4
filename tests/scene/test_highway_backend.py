import math

import pytest

from scene.highway_backend import run_highway


def test_two_way_traffic_in_our_axes():
    s = run_highway(seed=3, duration=1.0)
    assert s.backend == "highway" and len(s.frames) == 16  # 15 Hz, t = 0 .. 1 s
    assert s.frames[1].time == pytest.approx(1 / 15)
    lanes = {lane.id: lane for lane in s.road.lanes}
    assert lanes["east_0"].centre[0][1] == -2.0 and lanes["west_0"].centre[0][1] == 2.0
    assert s.road.params.length == 800.0 and s.road.params.lane_width == 4.0
    first = s.frames[0]
    assert (
        first.ego.kind == "ego" and first.ego.y == pytest.approx(-2.0) and first.ego.yaw == pytest.approx(0.0)
    )
    assert (first.ego.length, first.ego.width) == (5.0, 2.0)
    from scene.vehicles import resolve_mesh

    for a in first.actors[:3]:  # meshes stretched to the env's footprint, with their own height
        assert resolve_mesh(a.mesh_id).dims == pytest.approx((a.length, a.width, a.height))
        assert 1.4 <= a.height <= 2.3
    east = [a for a in first.others if a.y < 0]
    west = [a for a in first.others if a.y > 0]
    assert east and west  # both directions present
    assert all(abs(a.yaw) < 1e-6 for a in east)
    assert all(abs(abs(a.yaw) - math.pi) < 1e-6 for a in west)  # heading -x
    later = {a.id: a for a in s.frames[-1].actors}
    for a in first.actors:  # everyone drives its lane's way
        assert (later[a.id].x - a.x) * math.cos(a.yaw) > 0


def test_same_seed_same_scenario_and_a_different_one_differs():
    assert run_highway(seed=5, duration=0.5) == run_highway(seed=5, duration=0.5)
    assert run_highway(seed=5, duration=0.5) != run_highway(seed=6, duration=0.5)


def test_the_ego_does_not_crash_into_the_car_ahead():
    s = run_highway(seed=3, duration=8.0)
    for frame in s.frames:
        for other in frame.others:
            same_lane = abs(other.y - frame.ego.y) < 1.0
            assert not (same_lane and abs(other.x - frame.ego.x) < 0.5 * (other.length + frame.ego.length))


def test_bad_arguments():
    with pytest.raises(ValueError, match="duration"):
        run_highway(seed=1, duration=-2.0)
    with pytest.raises(TypeError, match="seed must be an integer"):
        run_highway(seed=1.5, duration=1.0)
