import math

import numpy as np
import pytest

from lidar.raycast import BATCH
from lidar.scan import scan
from lidar.sensors import PRESETS, SensorSpec, sensor
from lidar.world import World
from scene.model import Actor, Frame
from scene.pose import yaw_matrix
from scene.vehicle_types import vehicle_dims


def car(vid, x, y, yaw=0.0, body="sedan", seed=1):
    d = vehicle_dims(body, seed)
    return Actor(vid, "car", x, y, yaw, d.length, d.width, d.height, 0.0, d.mesh_id)


def frame(*others, ego=None):
    return Frame(0.0, ego or car("ego", 0.0, 0.0, seed=0), tuple(others))


def local(points, actor):
    """World points in the actor's own frame."""
    return (points - np.array([actor.x, actor.y, 0.0])) @ yaw_matrix(actor.yaw)


def test_presets_match_design_md():
    hdl64 = sensor("hdl64")
    assert len(hdl64.elevations) == 64 and hdl64.mount_height == 1.73 and hdl64.columns == 4500
    assert math.degrees(hdl64.elevations[0]) == pytest.approx(-24.8) and math.degrees(
        hdl64.elevations[-1]
    ) == pytest.approx(2.0)
    assert np.diff(np.degrees(sensor("vlp16").elevations)) == pytest.approx(np.full(15, 2.0))
    assert set(PRESETS) == {"vlp16", "hdl32", "hdl64", "os1-128"}
    with pytest.raises(ValueError, match="unknown sensor 'hdl128'"):
        sensor("hdl128")
    with pytest.raises(ValueError, match="dropout"):
        SensorSpec("x", (0.0,), 10, 50.0, dropout=1.0)


def test_a_car_ahead_is_hit_on_its_near_side_only():
    target = car("target", 10.0, 0.0, seed=5)
    exact = SensorSpec("test", tuple(np.radians(np.linspace(-20, 5, 40))), 3600, 80.0, mount_height=1.73)
    with World() as world:
        s = scan(world, frame(target), exact)
    pts = local(s.of("target"), target)
    assert len(pts) > 300 and len(s.label) == 40 * 3600 > BATCH  # several ray batches
    L, W, H = target.length, target.width, target.height
    inside = (
        (np.abs(pts[:, 0]) <= L / 2 + 1e-6) & (np.abs(pts[:, 1]) <= W / 2 + 1e-6) & (pts[:, 2] <= H + 1e-6)
    )
    assert inside.all()  # every return lies on the car's body
    assert pts[:, 0].min() == pytest.approx(-L / 2, abs=0.05)  # its rear, facing the sensor, is seen
    assert (pts[:, 0] < L / 2 - 0.3).all()  # its front, facing away, is not
    ground = s.points_world[s.label == "ground"]
    assert np.abs(ground[:, 2]).max() < 1e-6
    assert (s.range[s.label == "miss"] != s.range[s.label == "miss"]).all()  # NaN where nothing returned
    np.testing.assert_allclose(s.origin, [0.0, 0.0, 1.73])


def test_nothing_behind_an_opaque_occluder():
    near, far = car("near", 8.0, 0.0, body="van", seed=2), car("far", 16.0, 0.0, seed=3)
    spec = SensorSpec("test", tuple(np.radians(np.linspace(-15, 3, 30))), 3600, 80.0, mount_height=1.73)
    with World() as world:
        s = scan(world, frame(near, far), spec)
    hidden = local(s.of("far"), far)
    # the van (height ~2 m) hides the far sedan's lower body: what is seen of it is above the van's roof line
    assert len(s.of("near")) > len(s.of("far"))
    assert (hidden[:, 2] > 0.6 * far.height).all()


def test_noise_and_dropout_are_seeded():
    target = car("target", 12.0, 3.0, yaw=0.4)
    noisy = SensorSpec(
        "noisy", tuple(np.radians(np.linspace(-15, 2, 24))), 1800, 60.0, range_noise=0.02, dropout=0.2
    )
    with World() as world:
        a, b = scan(world, frame(target), noisy, seed=3), scan(world, frame(target), noisy, seed=3)
        c = scan(world, frame(target), noisy, seed=4)
        clean = scan(world, frame(target), SensorSpec("clean", noisy.elevations, 1800, 60.0))
    np.testing.assert_array_equal(a.range, b.range)
    assert not np.array_equal(np.nan_to_num(a.range), np.nan_to_num(c.range))
    returned = clean.label != "miss"
    dropped = a.label[returned] == "dropped"
    assert 0.15 < dropped.mean() < 0.25
    kept = returned & (a.label != "dropped")
    assert np.std(a.range[kept] - clean.range[kept]) == pytest.approx(0.02, rel=0.15)


def test_poses_update_without_rebuilding():
    with World() as world:
        first = scan(world, frame(car("target", 10.0, 0.0)), sensor("vlp16"))
        bodies = dict(world.labels)
        moved = scan(world, frame(car("target", 10.0, 8.0)), sensor("vlp16"))
        assert world.labels == bodies
    assert np.median(first.of("target")[:, 1]) == pytest.approx(0.0, abs=1.0)
    assert np.median(moved.of("target")[:, 1]) == pytest.approx(8.0, abs=1.0)


def test_the_ego_does_not_see_itself_and_actors_need_meshes():
    with World() as world:
        s = scan(world, frame(), sensor("vlp16"))
        assert "ego" not in set(s.label)
        bare = Actor("bare", "car", 5.0, 0.0, 0.0, 4.0, 1.8, 1.5, 0.0, "")
        with pytest.raises(ValueError, match="actor 'bare' has no mesh id"):
            scan(world, frame(bare), sensor("vlp16"))
