import math
import os

import pytest

from scene.model import RoadParams
from scene.sumo_backend import VehicleSpec, centre_pose, netconvert_path, run_sumo

ROAD = RoadParams(length=800.0)


def test_centre_pose_against_hand_computed_cases():
    # heading north (navigation 0 deg) = yaw +90 deg: the centre is half a length south
    x, y, yaw = centre_pose(10.0, 5.0, 0.0, 4.0)
    assert (x, y) == pytest.approx((10.0, 3.0)) and yaw == pytest.approx(math.pi / 2)
    # heading east (90 deg) = yaw 0
    assert centre_pose(20.0, -1.6, 90.0, 4.5) == pytest.approx((17.75, -1.6, 0.0))
    # heading west (270 deg) = yaw -pi (wrapped to [-pi, pi)); the centre lies east of the bumper
    x, y, yaw = centre_pose(100.0, 1.6, 270.0, 5.0)
    assert (x, y) == pytest.approx((102.5, 1.6)) and yaw == pytest.approx(-math.pi)
    # 45 deg (north-east)
    x, y, yaw = centre_pose(0.0, 0.0, 45.0, 2 * math.sqrt(2))
    assert (x, y, yaw) == pytest.approx((-1.0, -1.0, math.pi / 4))


def three_cars(**ego):
    return [
        VehicleSpec("ego", "east_0", 20.0, 10.0, **ego),
        VehicleSpec("ahead", "east_0", 60.0, 8.0, max_speed=8.0, length=4.2, width=1.7, height=1.4),
        VehicleSpec("oncoming", "west_0", 500.0, 12.0, length=5.0, width=1.9, height=1.8, mesh_id="suv:3"),
    ]


def test_a_run_records_every_actor_with_our_conventions(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    s = run_sumo(ROAD, three_cars(), duration=2.0, seed=4)
    assert list(tmp_path.iterdir()) == []  # nothing left in the working directory
    assert s.backend == "sumo" and s.seed == 4 and s.provenance["step"] == "0.1"
    assert len(s.frames) == 21 and s.frames[-1].time == pytest.approx(2.0)
    first = {a.id: a for a in s.frames[0].actors}
    assert first["ego"].kind == "ego" and first["ego"].x == pytest.approx(20.0)
    assert first["ego"].y == pytest.approx(-1.6) and first["ego"].yaw == pytest.approx(0.0)
    on = first["oncoming"]  # west lanes start at x = length
    assert (on.x, on.y) == pytest.approx((800.0 - 500.0, 1.6)) and abs(on.yaw) == pytest.approx(math.pi)
    assert (on.length, on.width, on.height, on.mesh_id) == (5.0, 1.9, 1.8, "suv:3")
    last = {a.id: a for a in s.frames[-1].actors}
    assert last["ego"].x > first["ego"].x and last["oncoming"].x < on.x  # both drive their way
    assert last["ahead"].speed <= 8.0 + 1e-6


def test_same_seed_same_scenario():
    assert run_sumo(ROAD, three_cars(), duration=1.0, seed=2) == run_sumo(
        ROAD, three_cars(), duration=1.0, seed=2
    )


def test_the_ego_overtakes_through_the_oncoming_lane():
    cars = [
        VehicleSpec("ego", "east_0", 20.0, 10.0),
        VehicleSpec("slow", "east_0", 100.0, 4.0, max_speed=4.0),
    ]
    s = run_sumo(ROAD, cars, duration=60.0, step=0.2)
    on_oncoming_lane = [f for f in s.frames if f.ego.y > 0]
    assert on_oncoming_lane, "the ego never used the oncoming lane"
    assert all(abs(f.ego.yaw) < 0.2 for f in on_oncoming_lane)  # still heading east
    last = s.frames[-1]
    slow = next(a for a in last.others if a.id == "slow")
    assert last.ego.x > slow.x + 10 and last.ego.y == pytest.approx(-1.6)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="duration must be"):
        run_sumo(ROAD, three_cars(), duration=-1.0)
    with pytest.raises(ValueError, match="unknown lane 'east_1'"):
        run_sumo(ROAD, [VehicleSpec("ego", "east_1", 20.0, 5.0)], duration=1.0)
    with pytest.raises(ValueError, match=r"off its 800\.0 m lane"):
        run_sumo(ROAD, [VehicleSpec("ego", "east_0", 799.0, 5.0)], duration=1.0)
    with pytest.raises(ValueError, match="the ego 'ego' is not among"):
        run_sumo(ROAD, [VehicleSpec("car", "east_0", 20.0, 5.0)], duration=1.0)
    with pytest.raises(ValueError, match="must be unique"):
        run_sumo(ROAD, [VehicleSpec("ego", "east_0", 20.0, 5.0)] * 2, duration=1.0)
    with pytest.raises(ValueError, match=r"could not insert \['ego'\]"):  # the follower, placed last
        run_sumo(
            ROAD,
            [VehicleSpec("ego", "east_0", 20.0, 5.0), VehicleSpec("second", "east_0", 21.0, 5.0)],
            duration=1.0,
        )


def test_netconvert_comes_from_the_package():
    path = netconvert_path()
    assert path.is_file() and os.access(path, os.X_OK) and "site-packages" in str(path)
