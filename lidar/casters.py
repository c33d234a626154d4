"""The ray casters' one interface, and how to open one by name.

A caster is a world of a scenario frame, the ground and every actor's mesh, that casts
segments exactly. Two implement `Caster` (the way trimesh's two ray intersectors share one
interface): lidar.world.World on pybullet (the default) and lidar.embree_world.EmbreeWorld on
trimesh + embreex (the `embree` extra), several times faster and held against pybullet in
the tests.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Protocol, runtime_checkable

import numpy as np

from scene.model import Actor, Frame

GROUND = "ground"
CASTERS = ("pybullet", "embree")


@runtime_checkable
class Caster(Protocol):
    """A ray-casting world; `labels[body_id]` names what a body is (an actor id, or GROUND)."""

    labels: dict[int, str]

    def set_frame(self, frame: Frame, exclude: tuple[str, ...] = ()) -> None:
        """Places every actor of `frame` but those in `exclude`; the others are taken out."""
        ...

    def cast(self, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First hits of the segments starts -> ends ((n, 3), metres, world frame): (n,) body
        ids (keys of `labels`, -1 for none) and (n,) fractions of the segment (1 for none)."""
        ...

    def close(self) -> None: ...

    def __enter__(self) -> Caster: ...

    def __exit__(self, *exc) -> None: ...


def open_world(caster: str = "pybullet") -> Caster:
    """A new empty world on `caster` ("pybullet" or "embree")."""
    if caster == "pybullet":
        from lidar.world import World

        return World()
    if caster == "embree":
        from lidar.embree_world import EmbreeWorld

        return EmbreeWorld()
    raise ValueError(f"unknown ray caster {caster!r}; choose from {CASTERS}")


def placed_actors(frame: Frame, exclude: tuple[str, ...], meshes: dict[str, str]) -> Iterator[Actor]:
    """The actors of `frame` to place, checking that each has a mesh and kept the one it had
    (`meshes`: actor id -> mesh id already in the world)."""
    for actor in frame.actors:
        if actor.id in exclude:
            continue
        if not actor.mesh_id:
            raise ValueError(f"actor {actor.id!r} has no mesh id, so it cannot be scanned")
        if actor.id in meshes and meshes[actor.id] != actor.mesh_id:
            raise ValueError(f"actor {actor.id!r} changed its mesh during the scenario")
        yield actor
