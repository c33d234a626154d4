"""Per-vehicle partial clouds at an exact density, and their ground truth.

Exact density: the regular scan hits a car a few hundred times, the paper wants exactly 2048
to 10048 points. So the target's angular window (the directions of its bounding box seen
from the sensor, within the sensor's vertical field of view) is scanned again on a finer
grid of the sensor's own aspect (rings farther apart than columns), refined until at least n
rays hit the target, and exactly n of those hits are kept by a seeded draw. Every point is
a real first hit from the sensor's position, with the sensor's range noise.

Ground truth: `complete`, area-uniform samples of the target's mesh; a sample is visible
when the segment from the sensor to it meets nothing before it (neither another actor nor
the target itself), and `missing` is the rest. `occlusion` is the hidden share of the
surface. All clouds are in the target's vehicle frame (x forward, y left, z up, metres).

Context: what the rest of the scan says around the target, for completions that respect free
space (completion.consistency): the sensor's position and `context`, the returns of the
sensor's own rays (its native ring and column spacing) in the target's window widened by
CONTEXT_MARGIN that hit something else (the ground behind it, an occluder), with the same range
noise as the partial (a real scan's road is as noisy as its cars), or nothing (placed at the
sensor's range).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lidar.casters import Caster
from lidar.scan import sensor_origin
from lidar.sensors import SensorSpec
from lidar.windows import angular_window
from scene.model import Actor, Frame

DENSITIES = (2048, 4048, 6048, 8048, 10048)
MAX_WINDOW_RAYS = 4_000_000
MAX_DENSITY = MAX_WINDOW_RAYS // 8  # points a window scan can be asked for (a target fills part of it)
NO_HIT_RAYS = 200_000  # a window this finely scanned without one hit holds nothing to find
CONTEXT_MARGIN = 1.0  # m added around the target's box for the context rays


class Unscannable(ValueError):
    """A target this sensor position cannot give the cloud asked for: outside the vertical
    field of view, or hit fewer times than the density. Callers that draw or skip targets
    catch this; every other ValueError is a mistake in the input."""


class TooOccluded(Unscannable):
    """A target hidden beyond the caller's limit (target_clouds' max_occlusion)."""


@dataclass(frozen=True, eq=False)
class TargetClouds:
    """One target's clouds, vehicle frame. partial (n, 3); complete (m, 3); visible (m,) bool;
    missing = complete[~visible]; occlusion in [0, 1]; window_rays: rays cast for the partial;
    sensor (3,) the sensor's position; context (c, 3) the other returns around the target
    (module docstring); top_elevation: the sensor's highest beam above the horizontal
    (radians), above which it shows nothing."""

    actor_id: str
    partial: np.ndarray
    complete: np.ndarray
    visible: np.ndarray
    occlusion: float
    window_rays: int
    sensor: np.ndarray
    context: np.ndarray
    top_elevation: float

    @property
    def missing(self) -> np.ndarray:
        return self.complete[~self.visible]


def target_clouds(
    world: Caster,
    frame: Frame,
    sensor: SensorSpec,
    actor_id: str,
    density: int,
    *,
    seed: int = 0,
    gt_samples: int = 16384,
    max_occlusion: float | None = None,
) -> TargetClouds:
    """The partial cloud of exactly `density` points and the ground truth of one target.

    Raises ValueError naming the target, its hit count and the density when even the finest
    window scan hits it fewer than `density` times or it lies outside the vertical field of
    view (both Unscannable, a ValueError), and TooOccluded (an Unscannable) before
    any window scan when more than `max_occlusion` of its surface is hidden.
    """
    actor = _requested_target(frame, actor_id, density)
    world.set_frame(frame, exclude=(frame.ego.id,))
    origin = sensor_origin(frame, sensor)
    rng = np.random.default_rng(seed)
    samples, visible = ground_truth(world, actor, origin, gt_samples, int(rng.integers(1 << 31)))
    occlusion = float(1.0 - visible.mean())
    if max_occlusion is not None and occlusion > max_occlusion:
        raise TooOccluded(f"target {actor_id!r} is {occlusion:.1%} occluded, more than {max_occlusion:.1%}")
    target_bodies = {b for b, label in world.labels.items() if label == actor_id}
    directions, fraction, on_target = window_scan(world, actor, origin, sensor, density, target_bodies)
    chosen = np.sort(rng.choice(np.flatnonzero(on_target), density, replace=False))
    ranges = fraction[chosen] * sensor.max_range
    ranges = ranges + sensor.range_errors(len(ranges), rng)
    partial = actor.to_vehicle(origin + directions[chosen] * ranges[:, None])
    context = actor.to_vehicle(context_returns(world, origin, actor, sensor, target_bodies, rng))
    sensor_position = actor.to_vehicle(origin[None])[0]
    return TargetClouds(
        actor_id,
        partial,
        samples,
        visible,
        occlusion,
        len(directions),
        sensor_position,
        context,
        sensor.top_elevation,
    )


def _requested_target(frame: Frame, actor_id: str, density: int) -> Actor:
    targets = {a.id: a for a in frame.others}
    if actor_id not in targets:
        raise ValueError(f"no target {actor_id!r} in the frame; its other actors are {sorted(targets)}")
    if isinstance(density, bool) or not isinstance(density, (int, np.integer)) or density < 1:
        raise ValueError(f"density must be a positive integer, got {density!r}")
    if density > MAX_DENSITY:
        raise ValueError(
            f"density {density} is more than a window scan can give (at most {MAX_DENSITY} "
            f"points: it stops at {MAX_WINDOW_RAYS} rays)"
        )
    return targets[actor_id]


def ground_truth(
    world: Caster, actor: Actor, origin: np.ndarray, count: int, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """(samples (count, 3), area-uniform on the actor's mesh, its vehicle frame, metres;
    visible (count,): the sensor at `origin` (world frame) sees the sample, nothing between)."""
    import trimesh

    from scene.vehicles import resolve_mesh

    mesh = resolve_mesh(actor.mesh_id)
    samples, _ = trimesh.sample.sample_surface(
        trimesh.Trimesh(mesh.vertices, mesh.faces, process=False), count, seed=seed
    )
    return samples, seen_from(world, origin, actor.to_world(samples))


def seen_from(world: Caster, origin: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(n,) bool: whether the segment from `origin` (3,) to each of points (n, 3), world frame,
    metres, meets nothing before it (it stops 2 mm short, so the point's own surface does not
    count)."""
    to_point = points - origin
    distance = np.linalg.norm(to_point, axis=1)
    short = origin + to_point * ((distance - 2e-3) / distance)[:, None]
    blocker, _ = world.cast(np.broadcast_to(origin, short.shape), short)
    return blocker < 0


def window_scan(
    world: Caster, actor: Actor, origin: np.ndarray, sensor: SensorSpec, density: int, target_bodies: set[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A ray grid over the actor's angular window, refined until at least `density` rays hit
    it: (directions (r, 3) unit, world frame; fraction (r,) of sensor.max_range to the first
    hit; on_target (r,) bool); none above the sensor's highest beam, which is the top row
    where the window reaches it. Unscannable when the window is outside the vertical field of
    view or even MAX_WINDOW_RAYS rays hit it fewer than `density` times."""
    az_lo, az_hi, el_lo, el_hi = angular_window(origin, actor, sensor)
    if el_hi <= el_lo:
        raise Unscannable(f"target {actor.id!r} lies outside the sensor's vertical field of view")
    top = sensor.top_elevation
    ring_gap = (top - min(sensor.elevations)) / max(1, len(sensor.elevations) - 1)
    aspect = max(1.0, ring_gap / sensor.azimuth_step)  # rings this many times farther apart than columns
    rays = max(4 * density, 4096)
    while True:
        area = (az_hi - az_lo) * (el_hi - el_lo)
        step_az = math.sqrt(area / (rays * aspect))
        az = np.arange(az_lo, az_hi, step_az)
        if el_hi > top:
            # where the field of view cuts the window, its top row is the highest beam, as a
            # real sensor's top ring is, and no ray goes above it: a tall car close by is seen
            # up to that cut (completion.symmetric.roof_cap tells it from a roof's edge by it)
            el = np.arange(top, el_lo, -step_az * aspect)[::-1]
        else:
            el = np.arange(el_lo, el_hi, step_az * aspect)
        a, e = (g.ravel() for g in np.meshgrid(az, el))
        directions = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=1)
        body, fraction = world.cast(
            np.broadcast_to(origin, directions.shape), origin + directions * sensor.max_range
        )
        on_target = np.isin(body, list(target_bodies))
        hits = int(on_target.sum())
        if hits >= density:
            return directions, fraction, on_target
        if len(a) >= MAX_WINDOW_RAYS or (hits == 0 and len(a) >= NO_HIT_RAYS):
            raise Unscannable(
                f"target {actor.id!r}: only {hits} rays hit it (of {len(a)} cast at its window), "
                f"fewer than the density {density}"
            )
        rays = min(MAX_WINDOW_RAYS, int(len(a) * 2.5 * density / max(hits, density / 50)))


def context_returns(
    world: Caster,
    origin: np.ndarray,
    actor: Actor,
    sensor: SensorSpec,
    target_bodies: set[int],
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """(c, 3) world points: the returns of the sensor's own ray grid in the actor's window
    widened by CONTEXT_MARGIN that are not on the target (module docstring); with `rng`, the
    hits carry the sensor's range noise."""
    from dataclasses import replace

    wide = replace(
        actor,
        length=actor.length + 2 * CONTEXT_MARGIN,
        width=actor.width + 2 * CONTEXT_MARGIN,
        height=actor.height + CONTEXT_MARGIN,
    )
    az_lo, az_hi, el_lo, el_hi = angular_window(origin, wide, sensor)
    elevations = np.asarray(sensor.elevations)
    el = elevations[(elevations >= el_lo) & (elevations <= el_hi)]
    az = np.arange(az_lo, az_hi, sensor.azimuth_step)
    if len(el) == 0 or len(az) == 0:
        return np.zeros((0, 3))
    a, e = (g.ravel() for g in np.meshgrid(az, el))
    directions = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=1)
    body, fraction = world.cast(
        np.broadcast_to(origin, directions.shape), origin + directions * sensor.max_range
    )
    other = ~np.isin(body, list(target_bodies))
    ranges = fraction[other] * sensor.max_range  # 1 for a ray that hit nothing
    if rng is not None:
        hit = fraction[other] < 1.0
        ranges[hit] += sensor.range_errors(int(hit.sum()), rng)
    return origin + directions[other] * ranges[:, None]
