"""`occbench bench shapes`: how far the procedural generator's cars are from real ones.

For each real mesh available here (experiments.real_cars.real_mesh_ids) or given, every
candidate procedural car (each body type, seeds 0 .. seeds-1) is stretched to the real car's
length, width and height, so only the shape counts, and the Chamfer distance between the two
surfaces (mean squared nearest-neighbour distance each way, averaged, of `samples` area-uniform
points each; cm^2, vehicle frame) is taken; the row gives the best candidate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class ShapeGap:
    real: str  # mesh id
    best: str  # the nearest procedural mesh id
    chamfer_cm2: float


def _surface(mesh, samples: int, seed: int) -> np.ndarray:
    import trimesh

    points, _ = trimesh.sample.sample_surface(
        trimesh.Trimesh(mesh.vertices, mesh.faces, process=False), samples, seed=seed
    )
    return points


def chamfer_cm2(a: np.ndarray, b: np.ndarray) -> float:
    """Mean squared nearest distance a->b and b->a, averaged, of (n, 3) metre clouds, in cm^2."""
    ab, _ = cKDTree(b).query(a)
    ba, _ = cKDTree(a).query(b)
    return 1e4 * float((np.mean(ab**2) + np.mean(ba**2)) / 2)


def shape_gaps(
    seeds: int = 6, samples: int = 4096, real_meshes: Sequence[str] | None = None
) -> list[ShapeGap]:
    """The best-fitting procedural car of every real mesh (module docstring); real_meshes: the
    real meshes' ids (a user's own: scene.vehicles.mesh_id_for), by default every one available
    here (experiments.real_cars.real_mesh_ids)."""
    from experiments.real_cars import real_mesh_ids
    from scene.vehicle_types import BODY_TYPES
    from scene.vehicles import resolve_mesh

    if seeds < 1 or samples < 1:
        raise ValueError(f"seeds and samples must be positive, got {seeds} and {samples}")
    candidates = [f"procedural:{body}:{seed}" for body in sorted(BODY_TYPES) for seed in range(seeds)]
    rows = []
    for real_id in real_mesh_ids() if real_meshes is None else real_meshes:
        real = resolve_mesh(real_id)
        target = _surface(real, samples, 0)
        dims = "x".join(f"{d:.4f}" for d in real.dims)
        scores = {
            c: chamfer_cm2(target, _surface(resolve_mesh(f"{c}@{dims}"), samples, 1)) for c in candidates
        }
        best = min(scores, key=scores.get)
        rows.append(ShapeGap(real_id, best, scores[best]))
    return rows


def format_gaps(rows: list[ShapeGap]) -> str:
    lines = ["| real mesh | best procedural car | Chamfer cm^2 |", "|---|---|---|"]
    lines += [f"| {r.real} | {r.best} | {r.chamfer_cm2:.1f} |" for r in rows]
    lines.append(f"| mean | | {np.mean([r.chamfer_cm2 for r in rows]):.1f} |")
    return "\n".join(lines)
