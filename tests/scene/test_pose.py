"""The vehicle/world transform: known poses, round trips, and the Actor's methods."""

import math

import numpy as np

from scene.model import Actor
from scene.pose import heading_axes, to_vehicle, to_world, yaw_matrix


def test_a_car_facing_north_has_its_nose_north_and_its_left_west():
    nose_and_left = np.array([[2.0, 0.0, 0.5], [0.0, 1.0, 0.0]])
    world = to_world(nose_and_left, 10.0, -5.0, math.pi / 2)
    np.testing.assert_allclose(world, [[10.0, -3.0, 0.5], [9.0, -5.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(heading_axes(math.pi / 2), [[0.0, 1.0], [-1.0, 0.0]], atol=1e-12)


def test_to_vehicle_undoes_to_world_and_the_rotation_is_proper():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(50, 3)) * 3
    for yaw in (-3.0, -0.4, 0.0, 1.1, 2.9):
        r = yaw_matrix(yaw)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert abs(np.linalg.det(r) - 1) < 1e-12
        back = to_vehicle(to_world(points, 4.0, 7.0, yaw), 4.0, 7.0, yaw)
        np.testing.assert_allclose(back, points, atol=1e-12)


def test_the_actor_transforms_with_its_own_pose():
    a = Actor("car", "car", x=3.0, y=1.0, yaw=0.7, length=4.5, width=1.8, height=1.5, speed=0.0, mesh_id="")
    points = np.array([[1.0, 2.0, 0.3]])
    np.testing.assert_allclose(a.to_world(points), to_world(points, 3.0, 1.0, 0.7))
    np.testing.assert_allclose(a.to_vehicle(a.to_world(points)), points, atol=1e-12)
