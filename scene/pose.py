"""The one rigid transform between a vehicle's frame and the world.

Vehicle frame (design.md): origin at the footprint centre on the ground, x forward, y left,
z up, metres. World frame: right-handed, z up, yaw counter-clockwise from +x. A pose is
(x, y, yaw): the vehicle frame's origin in the world and its heading.
"""

from __future__ import annotations

import math

import numpy as np


def yaw_matrix(yaw: float) -> np.ndarray:
    """(3, 3) rotation taking vehicle-frame axes to world axes (columns: forward, left, up)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def heading_axes(yaw: float) -> np.ndarray:
    """(2, 2) unit vectors in the ground plane, rows forward and left, world frame."""
    return yaw_matrix(yaw)[:2, :2].T


def to_world(points: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    """points (n, 3) in the vehicle frame of pose (x, y, yaw) -> (n, 3) world frame, metres."""
    return np.asarray(points) @ yaw_matrix(yaw).T + np.array([x, y, 0.0])


def to_vehicle(points: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    """points (n, 3) world frame -> (n, 3) in the vehicle frame of pose (x, y, yaw), metres."""
    return (np.asarray(points) - np.array([x, y, 0.0])) @ yaw_matrix(yaw)
