"""The second ray caster: the same world as lidar.world.World on trimesh + embreex.

Each actor's mesh gets one embree scene, built once in the vehicle frame; a cast carries the
rays into each placed actor's frame instead of moving meshes, so a new frame costs nothing.
Rays that miss an actor's bounding box skip it. The ground is the plane z = 0 (pybullet's
ground box is 10 km wide; so is this plane). Needs the `embree` extra (embreex).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lidar.casters import GROUND, placed_actors
from scene.model import Frame
from scene.pose import yaw_matrix

GROUND_HALF_WIDTH = 5000.0  # m, as lidar.world's ground box
_BOX_PAD = 1e-3  # m: bounding boxes a little larger, so grazing rays are still tried


@dataclass(frozen=True, eq=False)
class _Body:
    body_id: int
    intersector: object  # trimesh.ray.ray_pyembree.RayMeshIntersector
    lo: np.ndarray  # (3,) bounding box, vehicle frame, metres
    hi: np.ndarray


class EmbreeWorld:
    """`labels[body_id]` is the actor id (0 is "ground"); the interface is lidar.casters.Caster."""

    def __init__(self) -> None:
        try:
            import embreex  # noqa: F401
        except ImportError:
            raise ImportError("the embree ray caster needs embreex: pip install 'occbench[embree]'") from None
        self.labels: dict[int, str] = {0: GROUND}
        self._bodies: dict[str, _Body] = {}
        self._meshes: dict[str, str] = {}
        self._poses: dict[str, tuple[float, float, float]] = {}

    def close(self) -> None:
        self._bodies.clear()
        self._poses.clear()

    def __enter__(self) -> EmbreeWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def set_frame(self, frame: Frame, exclude: tuple[str, ...] = ()) -> None:
        """Places every actor of `frame` but those in `exclude`; the others are taken out."""
        import trimesh
        from trimesh.ray.ray_pyembree import RayMeshIntersector

        from scene.vehicles import resolve_mesh

        self._poses = {}
        for actor in placed_actors(frame, exclude, self._meshes):
            if actor.id not in self._bodies:
                mesh = resolve_mesh(actor.mesh_id)
                tri = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
                body_id = len(self.labels)
                self.labels[body_id] = actor.id
                self._bodies[actor.id] = _Body(
                    body_id,
                    RayMeshIntersector(tri),
                    mesh.vertices.min(axis=0) - _BOX_PAD,
                    mesh.vertices.max(axis=0) + _BOX_PAD,
                )
                self._meshes[actor.id] = actor.mesh_id
            self._poses[actor.id] = (actor.x, actor.y, actor.yaw)

    def cast(self, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First hits of the segments starts -> ends ((n, 3), metres, world frame): (n,) body
        ids (keys of `labels`, -1 for none) and (n,) fractions of the segment (1 for none)."""
        starts = np.ascontiguousarray(starts, dtype=np.float64)
        ends = np.ascontiguousarray(ends, dtype=np.float64)
        if starts.shape != ends.shape or starts.ndim != 2 or starts.shape[1] != 3:
            raise ValueError(f"starts and ends must both be (n, 3), got {starts.shape} and {ends.shape}")
        segment = ends - starts
        length = np.linalg.norm(segment, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            directions = segment / length[:, None]
        directions[length == 0] = (0.0, 0.0, 1.0)
        best = length.copy()  # distance to the nearest hit so far, metres
        body = np.full(len(starts), -1, dtype=np.int64)

        with np.errstate(invalid="ignore", divide="ignore"):
            t = -starts[:, 2] / directions[:, 2]
        ground_point = starts[:, :2] + directions[:, :2] * t[:, None]
        down = (directions[:, 2] < 0) & (starts[:, 2] >= 0) & (t <= best)
        down &= (np.abs(ground_point) <= GROUND_HALF_WIDTH).all(axis=1)
        best[down], body[down] = t[down], 0

        for vid, (x, y, yaw) in self._poses.items():
            b = self._bodies[vid]
            rotation = yaw_matrix(yaw)
            origin = (starts - (x, y, 0.0)) @ rotation
            direction = directions @ rotation
            near, far = _box_entry_exit(origin, direction, b.lo, b.hi)
            tried = np.flatnonzero((far >= np.maximum(near, 0.0)) & (near < best))
            if len(tried) == 0:
                continue
            locations, ray, _ = b.intersector.intersects_location(
                origin[tried], direction[tried], multiple_hits=False
            )
            rays = tried[ray]
            distance = np.einsum("ij,ij->i", locations - origin[rays], direction[rays])
            closer = (distance >= 0) & (distance < best[rays])
            best[rays[closer]], body[rays[closer]] = distance[closer], b.body_id
        with np.errstate(invalid="ignore", divide="ignore"):
            fraction = np.where(body >= 0, best / length, 1.0)
        return body, fraction


def _box_entry_exit(
    origin: np.ndarray, direction: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Distances (n,) where the rays enter and leave the box [lo, hi] (slab test)."""
    safe = np.where(direction == 0, 1e-30, direction)
    a, b = (lo - origin) / safe, (hi - origin) / safe
    return np.minimum(a, b).max(axis=1), np.maximum(a, b).min(axis=1)
