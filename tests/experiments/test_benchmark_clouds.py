import numpy as np
import pytest

from experiments.benchmark_clouds import _CAR_BOXES, box_surface, car_scan


def distance_to_car_surface(points):
    """Distance from each point to the nearest face of the car's boxes (0 on a face)."""
    best = np.full(len(points), np.inf)
    for lo, hi in _CAR_BOXES:
        inside = np.clip(points, lo, hi)
        outside = np.linalg.norm(points - inside, axis=1)
        to_face = np.min(np.concatenate([points - lo, hi - points], axis=1), axis=1)
        best = np.minimum(best, np.where(outside > 0, outside, np.abs(to_face)))
    return best


@pytest.mark.parametrize("n", [2048, 10048])
def test_car_scan_has_exactly_n_points_on_the_car(n):
    points = car_scan(n, seed=1)
    assert points.shape == (n, 3) and points.dtype == np.float32
    # 1 cm range noise: nearly every point within 4 cm of a face
    assert np.quantile(distance_to_car_surface(points.astype(np.float64)), 0.999) < 0.04


def test_car_scan_sees_only_the_side_facing_the_sensor():
    points = car_scan(4000, sensor=(-7.0, 4.5, 1.73), noise=0.0)
    right_face = (np.abs(points[:, 1] + 0.9) < 1e-3) & (points[:, 2] > 0.7) & (points[:, 0] > -2.2)
    assert not right_face.any()  # the body's far (right) side is hidden
    assert (np.abs(points[:, 1] - 0.9) < 1e-3).sum() > 100  # the near (left) side is seen
    assert points[:, 0].min() < -2.2  # the rear, facing the sensor, is seen
    assert (points[:, 0] < 2.25 - 1e-3).all()  # the front face points away


def test_clouds_are_deterministic_by_seed():
    np.testing.assert_array_equal(car_scan(3000, seed=4), car_scan(3000, seed=4))
    assert not np.array_equal(car_scan(3000, seed=4), car_scan(3000, seed=5))
    np.testing.assert_array_equal(box_surface(500, seed=2), box_surface(500, seed=2))


def test_box_surface_points_lie_on_the_box():
    points = box_surface(5000, seed=0).astype(np.float64)
    half = np.array([2.25, 0.9])
    on_x = np.isclose(np.abs(points[:, 0]), half[0], atol=1e-6)
    on_y = np.isclose(np.abs(points[:, 1]), half[1], atol=1e-6)
    on_z = np.isclose(points[:, 2], 0.0, atol=1e-6) | np.isclose(points[:, 2], 1.5, atol=1e-6)
    assert (on_x | on_y | on_z).all()
    assert points.shape == (5000, 3)


def test_bad_sizes():
    with pytest.raises(ValueError, match="n must be positive"):
        car_scan(0)
    with pytest.raises(ValueError, match="n must be positive"):
        box_surface(-1)
