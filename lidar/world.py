"""A ray-casting world of a scenario frame: the ground and every actor's mesh, exactly.

`World`, the default caster (lidar.casters.Caster), on pybullet: each actor's mesh
(scene.vehicles.resolve_mesh) becomes a static concave triangle mesh
(GEOM_FORCE_CONCAVE_TRIMESH; without it pybullet would use the convex hull), split into pieces
below pybullet's limit of 131072 vertices per shape. Moving to another frame only changes
poses; no mesh is rebuilt.
"""

from __future__ import annotations

import numpy as np

from lidar.casters import GROUND, placed_actors
from lidar.raycast import cast_rays, pybullet_module
from scene.model import Actor, Frame

MAX_VERTICES = 131072  # pybullet's limit for one mesh shape


class World:
    """A pybullet DIRECT world; `labels[body_id]` is the actor id ("ground" for the ground)."""

    def __init__(self) -> None:
        p = pybullet_module()

        self._p = p
        self.client = p.connect(p.DIRECT)
        ground = p.createCollisionShape(
            p.GEOM_BOX, halfExtents=[5000, 5000, 0.5], physicsClientId=self.client
        )
        body = p.createMultiBody(0, ground, basePosition=[0, 0, -0.5], physicsClientId=self.client)
        self.labels: dict[int, str] = {body: GROUND}
        self._bodies: dict[str, list[int]] = {}
        self._meshes: dict[str, str] = {}

    def close(self) -> None:
        if self.client is not None:
            self._p.disconnect(physicsClientId=self.client)
            self.client = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def cast(self, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First hits of the segments starts -> ends ((n, 3), metres, world frame): (n,) body
        ids (keys of `labels`, -1 for none) and (n,) fractions of the segment (1 for none)."""
        return cast_rays(self.client, starts, ends)

    def _add(self, actor: Actor) -> None:
        from scene.vehicles import resolve_mesh

        p = self._p
        mesh = resolve_mesh(actor.mesh_id)
        bodies = []
        for faces in _pieces(mesh.faces, MAX_VERTICES):
            used, local = np.unique(faces, return_inverse=True)
            shape = p.createCollisionShape(
                p.GEOM_MESH,
                vertices=mesh.vertices[used].tolist(),
                indices=local.ravel().tolist(),
                flags=p.GEOM_FORCE_CONCAVE_TRIMESH,
                physicsClientId=self.client,
            )
            body = p.createMultiBody(0, shape, physicsClientId=self.client)
            self.labels[body] = actor.id
            bodies.append(body)
        self._bodies[actor.id] = bodies
        self._meshes[actor.id] = actor.mesh_id

    def set_frame(self, frame: Frame, exclude: tuple[str, ...] = ()) -> None:
        """Places every actor of `frame` but those in `exclude`; the rest are moved far below
        the ground."""
        p = self._p
        present = set()
        for actor in placed_actors(frame, exclude, self._meshes):
            if actor.id not in self._bodies:
                self._add(actor)
            q = p.getQuaternionFromEuler([0.0, 0.0, actor.yaw])
            for body in self._bodies[actor.id]:
                p.resetBasePositionAndOrientation(
                    body, [actor.x, actor.y, 0.0], q, physicsClientId=self.client
                )
            present.add(actor.id)
        for vid, bodies in self._bodies.items():
            if vid not in present:
                for body in bodies:
                    p.resetBasePositionAndOrientation(
                        body, [0, 0, -1000.0], [0, 0, 0, 1], physicsClientId=self.client
                    )


def _pieces(faces: np.ndarray, max_vertices: int) -> list[np.ndarray]:
    """Consecutive face blocks that each use at most max_vertices distinct vertices."""
    if len(np.unique(faces)) <= max_vertices:
        return [faces]
    pieces, start = [], 0
    step = max(1, max_vertices // 3)  # each face adds at most 3 new vertices
    while start < len(faces):
        pieces.append(faces[start : start + step])
        start += step
    return pieces
