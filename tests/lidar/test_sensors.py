"""The sensor specifications: their checks and the range errors every scan draws from them."""

import re

import numpy as np
import pytest

from lidar.sensors import PRESETS, SensorSpec, sensor


def test_range_errors_follow_the_sensors_noise_and_seed():
    spec = sensor("vlp16")  # 3 cm
    errors = spec.range_errors(20000, np.random.default_rng(5))
    assert errors.shape == (20000,) and errors.dtype == np.float64
    assert abs(errors.std() - 0.03) < 0.001 and abs(errors.mean()) < 0.001
    np.testing.assert_array_equal(errors, spec.range_errors(20000, np.random.default_rng(5)))


def test_a_sensor_without_noise_draws_nothing():
    clean = SensorSpec("clean", PRESETS["hdl64"].elevations, 4500, 120.0)
    rng = np.random.default_rng(3)
    assert not clean.range_errors(100, rng).any()
    # the draws after it are the seed's first: a noiseless scan's dropout and sample choice
    # do not shift with the noise it never drew
    assert rng.random() == np.random.default_rng(3).random()


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("range_noise", -0.01, "range_noise must be >= 0"),
        ("range_noise", float("nan"), "range_noise must be >= 0"),
        ("dropout", 1.0, "dropout must lie in [0, 1)"),
        ("columns", 0, "columns must be at least 1"),
        ("max_range", float("inf"), "max_range must be positive"),
        ("mount_height", 0.0, "mount_height must be positive"),
    ],
)
def test_a_bad_specification_is_named(field, value, message):
    kwargs = dict(name="bad", elevations=(0.0,), columns=10, max_range=50.0)
    kwargs[field] = value
    with pytest.raises(ValueError, match=re.escape(f"sensor 'bad': {message}")):
        SensorSpec(**kwargs)
