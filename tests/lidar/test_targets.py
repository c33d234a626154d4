import numpy as np
import pytest

from lidar.sensors import SensorSpec, sensor
from lidar.targets import Unscannable, target_clouds
from lidar.world import World
from scene.model import Actor, Frame
from scene.vehicle_types import vehicle_dims


def car(vid, x, y, yaw=0.0, body="sedan", seed=1):
    d = vehicle_dims(body, seed)
    return Actor(vid, "car", x, y, yaw, d.length, d.width, d.height, 0.0, d.mesh_id)


EGO = car("ego", 0.0, 0.0, seed=0)
CLEAN = SensorSpec("hdl64-clean", sensor("hdl64").elevations, 4500, 120.0, mount_height=1.73)


def in_box(points, actor, tol=1e-3):  # pybullet computes hit fractions in single precision
    return (
        (np.abs(points[:, 0]) <= actor.length / 2 + tol)
        & (np.abs(points[:, 1]) <= actor.width / 2 + tol)
        & (points[:, 2] >= -tol)
        & (points[:, 2] <= actor.height + tol)
    )


@pytest.mark.parametrize("density", [2048, 10048])
def test_exact_density_of_genuine_hits_on_the_target(density):
    target = car("target", 12.0, -3.0, yaw=0.3, seed=4)
    with World() as world:
        t = target_clouds(world, Frame(0.0, EGO, (target,)), CLEAN, "target", density, seed=1)
    assert t.partial.shape == (density, 3) and len(np.unique(t.partial, axis=0)) == density
    assert in_box(t.partial, target).all()
    # seen from behind and to the left: near the front only the left side's edge, nothing of
    # the front face
    front = t.partial[t.partial[:, 0] > target.length / 2 - 0.05]
    assert (front[:, 1] > target.width / 2 - 0.03).all()
    # and what it returns is what the ground truth calls visible: nearly every point's nearest
    # surface sample is a visible one (boundary samples aside)
    from scipy.spatial import cKDTree

    _, nearest = cKDTree(t.complete).query(t.partial)
    assert t.visible[nearest].mean() > 0.95
    # no point above the sensor's highest beam, which the clouds carry for the completion
    assert t.top_elevation == pytest.approx(np.radians(2.0))
    offset = t.partial - t.sensor
    assert (np.arctan2(offset[:, 2], np.hypot(offset[:, 0], offset[:, 1])) <= t.top_elevation + 1e-3).all()


def test_a_car_taller_than_the_field_of_view_is_seen_up_to_the_highest_beam():
    # a van 4.5 m to the side, above the HDL-64's highest beam (2 degrees up, 1.73 m high):
    # the top row of the window scan lies on that beam, as a real sensor's top ring does
    van = car("target", 1.0, 4.5, body="van", seed=2)
    with World() as world:
        t = target_clouds(world, Frame(0.0, EGO, (van,)), CLEAN, "target", 2048, seed=1)
    offset = t.partial - t.sensor
    elevation = np.arctan2(offset[:, 2], np.hypot(offset[:, 0], offset[:, 1]))
    assert t.partial[:, 2].max() < van.height - 0.1  # the roof unseen
    assert elevation.max() == pytest.approx(t.top_elevation, abs=1e-6)
    assert (np.abs(elevation - t.top_elevation) < 1e-6).sum() > 20  # the ring along the side


def test_ground_truth_splits_into_visible_and_missing():
    target = car("target", 10.0, 0.0, seed=6)
    with World() as world:
        t = target_clouds(world, Frame(0.0, EGO, (target,)), CLEAN, "target", 2048, seed=2)
    assert t.complete.shape == (16384, 3) and in_box(t.complete, target, tol=1e-3).all()
    assert len(t.missing) + t.visible.sum() == 16384
    assert 0.4 < t.occlusion < 0.85
    front = t.complete[:, 0] > target.length / 2 - 0.05
    assert not t.visible[front].any()  # the front faces away from the sensor
    # every partial point lies near a visible ground-truth sample, none near only missing ones
    from scipy.spatial import cKDTree

    d_visible, _ = cKDTree(t.complete[t.visible]).query(t.partial)
    assert np.quantile(d_visible, 0.99) < 0.06


def test_an_occluder_raises_the_occlusion_and_is_not_sampled():
    target = car("target", 16.0, 1.5, seed=3)  # half behind the van
    van = car("van", 8.0, 0.0, body="van", seed=2)
    with World() as world:
        alone = target_clouds(world, Frame(0.0, EGO, (target,)), CLEAN, "target", 1000, seed=0)
        hidden = target_clouds(world, Frame(0.0, EGO, (van, target)), CLEAN, "target", 1000, seed=0)
    assert hidden.occlusion > alone.occlusion + 0.1
    assert hidden.partial[:, 1].min() > alone.partial[:, 1].min() + 0.3  # its right part is hidden


def test_seeded_and_errors_name_the_target():
    target = car("target", 10.0, 2.0, seed=6)
    noisy = sensor("hdl64")
    with World() as world:
        f = Frame(0.0, EGO, (target,))
        a = target_clouds(world, f, noisy, "target", 2048, seed=5)
        b = target_clouds(world, f, noisy, "target", 2048, seed=5)
        np.testing.assert_array_equal(a.partial, b.partial)
        np.testing.assert_array_equal(a.visible, b.visible)
        with pytest.raises(ValueError, match="no target 'ghost'"):
            target_clouds(world, f, noisy, "ghost", 2048)
        hidden = car("hidden", 16.0, 0.0, seed=3)  # right behind a van: no ray reaches it
        van = car("van", 8.0, 0.0, body="van", seed=2)
        with pytest.raises(
            Unscannable, match=r"target 'hidden': only 0 rays hit it .* fewer than the density 2048"
        ):
            target_clouds(world, Frame(0.0, EGO, (van, hidden)), CLEAN, "hidden", 2048)


def test_the_context_road_carries_the_sensors_range_noise():
    # the other returns around the car are the same sensor's: its road hits are as noisy as
    # the car's (a clean sensor's lie on the road to pybullet's precision), a ray that hit
    # nothing stays at the sensor's range, and the same seed gives the same returns
    from dataclasses import replace

    target = car("target", 10.0, 2.0, seed=6)
    noisy = replace(CLEAN, name="hdl64-noisy", range_noise=0.03)
    with World() as world:
        f = Frame(0.0, EGO, (target,))
        clean = target_clouds(world, f, CLEAN, "target", 2048, seed=5)
        a = target_clouds(world, f, noisy, "target", 2048, seed=5)
        b = target_clouds(world, f, noisy, "target", 2048, seed=5)
    np.testing.assert_array_equal(a.context, b.context)

    clean_range = np.linalg.norm(clean.context - clean.sensor, axis=1)
    noisy_range = np.linalg.norm(a.context - a.sensor, axis=1)
    nothing = clean_range > CLEAN.max_range - 1e-6
    assert 100 < nothing.sum() < len(nothing) - 200
    np.testing.assert_allclose(noisy_range[nothing], CLEAN.max_range)
    road = ~nothing & (clean_range < 50.0)
    assert road.sum() > 200 and np.abs(clean.context[road, 2]).max() < 1e-3
    along = noisy_range[~nothing] - clean_range[~nothing]
    assert 0.025 < along.std() < 0.035 and abs(along.mean()) < 0.005
