"""Clouds the experiments' tests share."""

from __future__ import annotations

import math

import numpy as np
import pytest


def _box_surface(length, width, height, yaw=0.0, x=0.0, y=0.0, n=4000, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = rng.uniform((-length / 2, -width / 2, 0), (length / 2, width / 2, height), (n, 3))
    axis = rng.integers(0, 2, n)  # push every point onto a side wall
    p[axis == 0, 0] = np.sign(p[axis == 0, 0]) * length / 2
    p[axis == 1, 1] = np.sign(p[axis == 1, 1]) * width / 2
    c, s = math.cos(yaw), math.sin(yaw)
    return p @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]) + (x, y, 0)


@pytest.fixture
def box_surface():
    """box_surface(length, width, height, yaw=0, x=0, y=0, n=4000, seed=0) -> (n, 3): n points
    on the four side walls of an upright box standing on z = 0 (metres), its centre at (x, y),
    turned by yaw (radians) about z; the same points for the same seed."""
    return _box_surface
