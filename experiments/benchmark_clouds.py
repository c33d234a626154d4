"""Clouds for the benchmarks, made without a simulator.

``car_scan`` casts LiDAR rings analytically at a car built from boxes (body, cabin, wheels),
so the cloud has what real scans have: one visible side, dense rings far apart, density
falling with range, range noise. ``box_surface`` is the car-sized box surface that
design.md's sampler anchors were measured on.

All clouds are (n, 3) float32, metres, vehicle frame (x forward, y left, z up, origin at the
footprint centre on the ground), with exactly n points.
"""

from __future__ import annotations

import numpy as np

# Car parts as axis-aligned boxes (min corner, max corner), metres, vehicle frame.
_CAR_BOXES = np.array(
    [
        [[-2.25, -0.90, 0.30], [2.25, 0.90, 1.00]],  # body
        [[-1.55, -0.78, 1.00], [0.85, 0.78, 1.45]],  # cabin
        [[1.05, 0.72, 0.00], [1.70, 0.95, 0.65]],  # front left wheel
        [[1.05, -0.95, 0.00], [1.70, -0.72, 0.65]],  # front right wheel
        [[-1.70, 0.72, 0.00], [-1.05, 0.95, 0.65]],  # rear left wheel
        [[-1.70, -0.95, 0.00], [-1.05, -0.72, 0.65]],  # rear right wheel
    ]
)


def _first_hits(origin: np.ndarray, dirs: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Distance along each unit ray to the nearest box (slab method); inf where it misses.

    origin: (3,), dirs: (r, 3) unit vectors, boxes: (m, 2, 3). Returns (r,) metres.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        nearest = np.full(len(dirs), np.inf)
        for lo, hi in boxes:
            t1 = (lo - origin) * inv
            t2 = (hi - origin) * inv
            t_near = np.nanmax(np.minimum(t1, t2), axis=1)
            t_far = np.nanmin(np.maximum(t1, t2), axis=1)
            hit = (t_near <= t_far) & (t_near > 0)
            nearest = np.where(hit & (t_near < nearest), t_near, nearest)
    return nearest


def car_scan(
    n: int,
    *,
    seed: int = 0,
    sensor: tuple[float, float, float] = (-7.0, 4.5, 1.73),
    ring_ratio: float = 6.0,
    noise: float = 0.01,
) -> np.ndarray:
    """A LiDAR scan of a 4.5 x 1.9 x 1.45 m car seen from ``sensor`` (metres, vehicle frame).

    Rings are ``ring_ratio`` times farther apart than the points along a ring, as on a
    spinning LiDAR; the ring spacing is chosen so that at least n rays hit, and exactly n hits
    are kept by a seeded draw. Range noise is Gaussian with ``noise`` metres of deviation.
    Returns (n, 3) float32.
    """
    if n <= 0:
        raise ValueError(f"n must be positive, got {n}")
    rng = np.random.default_rng(seed)
    origin = np.asarray(sensor, dtype=float)
    corners = np.concatenate([_CAR_BOXES[:, 0], _CAR_BOXES[:, 1]])
    rel = corners - origin
    az = np.arctan2(rel[:, 1], rel[:, 0])
    el = np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1]))
    az_lo, az_hi = az.min(), az.max()
    el_lo, el_hi = el.min(), el.max()
    # Solid angle of the window is about (az span) x (el span); grow the density until enough hit.
    step = np.sqrt((az_hi - az_lo) * (el_hi - el_lo) / (ring_ratio * 2.0 * n))
    for _ in range(20):
        azimuths = np.arange(az_lo, az_hi, step)
        elevations = np.arange(el_lo, el_hi, step * ring_ratio)
        a, e = np.meshgrid(azimuths, elevations)
        a, e = a.ravel(), e.ravel()
        dirs = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=1)
        t = _first_hits(origin, dirs, _CAR_BOXES)
        hit = np.isfinite(t)
        if hit.sum() >= n:
            break
        step /= 1.3
    else:
        raise RuntimeError(f"could not place {n} rays on the car")
    t = t[hit] + rng.normal(0.0, noise, hit.sum())
    points = origin + dirs[hit] * t[:, None]
    keep = np.sort(rng.choice(len(points), n, replace=False))  # keep scan order
    return points[keep].astype(np.float32)


def box_surface(n: int, *, seed: int = 0, size: tuple[float, float, float] = (4.5, 1.8, 1.5)) -> np.ndarray:
    """n points uniform by area on the surface of a box of ``size`` (metres) on the ground.

    Returns (n, 3) float32, vehicle frame.
    """
    if n <= 0:
        raise ValueError(f"n must be positive, got {n}")
    rng = np.random.default_rng(seed)
    lx, ly, lz = size
    areas = np.array([ly * lz, ly * lz, lx * lz, lx * lz, lx * ly, lx * ly])
    face = rng.choice(6, n, p=areas / areas.sum())
    u, v = rng.random(n), rng.random(n)
    p = np.empty((n, 3))
    axis = face // 2  # the axis the face is normal to
    side = face % 2
    for ax in range(3):
        sel = axis == ax
        others = [a for a in range(3) if a != ax]
        p[sel, ax] = side[sel] * size[ax]
        p[sel, others[0]] = u[sel] * size[others[0]]
        p[sel, others[1]] = v[sel] * size[others[1]]
    p -= np.array([lx / 2, ly / 2, 0.0])
    return p.astype(np.float32)


SHAPES = {"car_scan": car_scan, "box_surface": box_surface}
SIZES = (2048, 4048, 6048, 8048, 10048, 100000)  # points: the paper's five densities and a large scan
