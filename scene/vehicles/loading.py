"""Vehicle meshes from files (OBJ, PLY, STL, GLB/GLTF, OFF, AC3D) into the vehicle frame.

The vehicle frame (design.md): x forward, y left, z up, metres, origin at the footprint centre
on the ground. A file's own axes and unit are declared or detected:

- forward: declared ("+x", "-z", ...) or detected as the longest axis, its sign the one the
  upward-facing surface leans towards (the windshield leans back over the hood more than any
  glass behind the cabin leans forward), or where that lean is weak (a sedan's, a coupe's
  rear glass leans about as much) away from the cabin, which sits behind the middle;
- up: declared, or for GLTF/GLB "+y" (that format's convention), else the one of the two
  remaining axes that is not a mirror axis (a car is symmetric left to right, not top to
  bottom), its sign towards the roof: just above the ground the tyres leave the wheelbase
  open, just below the top the roof does not (a body without its wheels, as games and CAD
  files often hold them: its section at 80% of the height, the cabin, is shorter and narrower
  than the one at 20%, the body);
- unit: metres per file unit, declared, or "auto": 1 when the mesh is already car-sized,
  else scaled to `length` metres when given.

The result must be vehicle-sized (length 2-8 m, width 1.2-3 m, height 0.8-4 m) and is a
ValueError naming the file otherwise, as is a missing, empty, unreadable or faceless file
or one with non-finite vertices.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scene.vehicles.ac3d import read_ac3d

AC3D_SUFFIXES = (".ac", ".acc")  # read here: trimesh has no AC3D reader
_AXES = {"x": 0, "y": 1, "z": 2}
SIZE_LIMITS = {"length": (2.0, 8.0), "width": (1.2, 3.0), "height": (0.8, 4.0)}  # m


@dataclass(frozen=True, eq=False)
class VehicleMesh:
    """A watertight-or-not triangle mesh in the vehicle frame.

    vertices: (v, 3) float64, metres, vehicle frame; faces: (f, 3) int64 vertex indices;
    mesh_id: what a scenario stores to find it again.
    """

    vertices: np.ndarray
    faces: np.ndarray
    mesh_id: str

    def __post_init__(self) -> None:
        v, f = self.vertices, self.faces
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
            raise ValueError(
                f"mesh {self.mesh_id!r}: needs (v, 3) vertices and (f > 0, 3) faces, "
                f"got {v.shape} and {f.shape}"
            )
        if f.min() < 0 or f.max() >= len(v):
            raise ValueError(f"mesh {self.mesh_id!r}: a face refers to a vertex that does not exist")
        if not np.isfinite(v).all():
            raise ValueError(f"mesh {self.mesh_id!r}: NaN or infinite vertex coordinates")
        if not _surface_weights(v, f)[1].sum() > 0:
            raise ValueError(f"mesh {self.mesh_id!r}: zero surface area, nothing a ray could hit")

    @property
    def dims(self) -> tuple[float, float, float]:
        """(length, width, height) in metres: the extents along x, y and z."""
        ext = self.vertices.max(axis=0) - self.vertices.min(axis=0)
        return float(ext[0]), float(ext[1]), float(ext[2])


def _axis(spec: str, name: str, path: Path) -> tuple[int, float]:
    if len(spec) != 2 or spec[0] not in "+-" or spec[1] not in _AXES:
        raise ValueError(f"{path}: {name} axis must be one of +x, -x, +y, -y, +z, -z, got {spec!r}")
    return _AXES[spec[1]], 1.0 if spec[0] == "+" else -1.0


def file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _read(path: Path):
    import trimesh

    if not path.is_file():
        raise ValueError(f"{path}: no such mesh file")
    if path.stat().st_size == 0:
        raise ValueError(f"{path}: the mesh file is empty")
    if path.suffix.lower() in AC3D_SUFFIXES:
        vertices, faces = read_ac3d(path)
    else:
        try:
            mesh = trimesh.load(path, force="mesh", process=False)
        except Exception as error:  # trimesh raises many kinds for unreadable files
            raise ValueError(f"{path}: cannot read the mesh ({type(error).__name__}: {error})") from None
        faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64)
        vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=np.float64)
    if len(faces) == 0:
        raise ValueError(f"{path}: the mesh has no faces")
    # vertices no face uses are no surface, and would stretch the box the axes are found in
    used, faces = np.unique(faces, return_inverse=True)
    vertices, faces = vertices[used], faces.reshape(-1, 3)
    if not np.isfinite(vertices).all():
        raise ValueError(f"{path}: the mesh has NaN or infinite vertex coordinates")
    return vertices, faces


def _surface_weights(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Face centres (f, 3) and areas (f,)."""
    tri = vertices[faces]
    return tri.mean(axis=1), 0.5 * np.linalg.norm(
        np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1
    )


# The slab at each end of the up axis whose surface is compared (a share of the height), and how
# much wider the largest gap along the forward axis must be at one end than at the other
END_SLAB = 0.03
WHEEL_GAP = 0.15


def _edge_crossings(depth: np.ndarray, along: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """For each of the three edges of every triangle, given its corners' (f, 3) signed depth past
    a level and (f, 3) coordinate along an axis: (f,) whether the edge crosses the level (its
    corners on either side of depth 0, 0 counting as beyond) and (f,) where along the axis it
    does (the first corner's coordinate where it does not)."""
    out = []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        di, dj = depth[:, i], depth[:, j]
        crosses = (di >= 0) != (dj >= 0)
        t = np.divide(di, di - dj, out=np.zeros_like(di), where=crosses)
        out.append((crosses, along[:, i] + (along[:, j] - along[:, i]) * t))
    return out


def _largest_gap(
    vertices: np.ndarray, faces: np.ndarray, u_axis: int, f_axis: int, level: float, sign: float
) -> float:
    """The largest stretch of the forward axis that the surface beyond `level` along the up
    axis (sign 1: above it, -1: below it) leaves uncovered, as a share of the mesh's extent
    along it: each face, clipped to that side, covers the interval of its clipped part. A car's
    tyres leave the wheelbase open just above the ground; its roof leaves no such gap just
    below the top."""
    lo_f, hi_f = float(vertices[:, f_axis].min()), float(vertices[:, f_axis].max())
    tri = vertices[faces]
    depth = (tri[..., u_axis] - level) * sign  # >= 0: beyond the level
    along = tri[..., f_axis]
    inside = depth >= 0
    firsts, lasts = [np.where(inside, along, np.inf)], [np.where(inside, along, -np.inf)]
    for crosses, at in _edge_crossings(depth, along):
        firsts.append(np.where(crosses, at, np.inf)[:, None])
        lasts.append(np.where(crosses, at, -np.inf)[:, None])
    starts = np.concatenate(firsts, axis=1).min(axis=1)
    ends = np.concatenate(lasts, axis=1).max(axis=1)
    touched = np.isfinite(starts)
    if not touched.any() or not hi_f > lo_f:
        return 0.0
    order = np.argsort(starts[touched])
    starts, ends = starts[touched][order], ends[touched][order]
    gaps = starts[1:] - np.maximum.accumulate(ends)[:-1]
    return float(max(gaps.max(initial=0.0), 0.0) / (hi_f - lo_f))


# The heights, as shares of the mesh's height from its bottom, whose cross-sections are compared
GREENHOUSE_LEVELS = (0.2, 0.8)
# The windshield's lean, as a share of the upward-facing area, below which the cabin's place
# tells the front: our sedans and coupes lean -0.008 to 0.021 (a fastback's rear glass more
# than its windshield: below 0), 23 of 40 of them under 0.01, where every cabin lies 3-9% of
# the length behind the middle; the other body types 0.009-0.12 (one hatchback of 20 under
# 0.01, its cabin 2% behind), the rally cars 0.042-0.056, the sumo-data cars 0.044-0.125
WEAK_RAKE = 0.01


def _up_and_forward(path, vertices, faces, centres, areas, up, forward) -> tuple[int, float, int, float]:
    """The axes (index, sign) pointing up and forward: as declared, else detected (module
    docstring)."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    ext = hi - lo
    if forward is not None:
        f_axis, f_sign = _axis(forward, "forward", path)
    else:
        f_axis = int(np.argmax(ext))
        f_sign = None
    if up is not None:
        u_axis, u_sign = _axis(up, "up", path)
    elif path.suffix.lower() in (".glb", ".gltf"):
        u_axis, u_sign = 1, 1.0
    else:  # cars are mirror-symmetric left to right, not top to bottom
        others = [a for a in range(3) if a != f_axis]
        offset = [
            abs(np.average(centres[:, a], weights=areas) - (lo[a] + hi[a]) / 2) / ext[a] for a in others
        ]
        u_axis = others[int(np.argmax(offset))]
        u_sign = None
    if u_axis == f_axis:
        raise ValueError(f"{path}: the up and forward axes must differ")
    mid = (lo + hi) / 2
    if u_sign is None:
        # The tyres touch the ground at the two axles, the roof is one surface: just above the
        # ground the wheelbase is open, just below the top it is not. Failing that (a body
        # without its wheels), the cabin is shorter and narrower than the body below it.
        slab = END_SLAB * ext[u_axis]
        top_gap = _largest_gap(vertices, faces, u_axis, f_axis, hi[u_axis] - slab, 1.0)
        bottom_gap = _largest_gap(vertices, faces, u_axis, f_axis, lo[u_axis] + slab, -1.0)
        if abs(top_gap - bottom_gap) > WHEEL_GAP:
            u_sign = 1.0 if bottom_gap > top_gap else -1.0
        else:
            u_sign = 1.0 if _greenhouse_narrows(vertices, faces, u_axis, f_axis, lo, hi) else -1.0
    if f_sign is None:
        # The windshield leans back over the hood more than any glass behind the cabin leans
        # forward: upward-facing surface (normals turned outwards from the mesh's middle, so
        # that the files' winding does not count) faces forward more than backward. That held
        # for every procedural body type, the sumo-data cars and the rally cars; the front end
        # being the lower one (the rule before) failed for pickups, vans and city cars.
        # A sedan's or a coupe's windshield and rear glass lean about as much (a fastback's rear
        # glass more): where the lean is weak, the cabin sits behind the middle, a long hood
        # before it (the rule before turned coupe seed 0 backwards).
        rake = _forward_rake(vertices, faces, centres, areas, u_axis, u_sign, f_axis)
        cabin = None
        if abs(rake) < WEAK_RAKE:
            level = (lo if u_sign > 0 else hi)[u_axis] + u_sign * GREENHOUSE_LEVELS[1] * ext[u_axis]
            cabin = _section_span(vertices, faces, u_axis, level, f_axis)
        behind = 0.0 if cabin is None else (cabin[0] + cabin[1]) / 2 - mid[f_axis]
        if behind != 0:
            f_sign = -1.0 if behind > 0 else 1.0
        elif rake != 0:
            f_sign = 1.0 if rake > 0 else -1.0
        else:  # nothing faces up at a slant: the lower end (a hood before the cabin)
            heights = (centres[:, u_axis] - mid[u_axis]) * u_sign
            front = centres[:, f_axis] > mid[f_axis]
            high_front = np.average(heights[front], weights=areas[front]) if front.any() else 0.0
            high_back = np.average(heights[~front], weights=areas[~front]) if (~front).any() else 0.0
            f_sign = 1.0 if high_front <= high_back else -1.0
    return u_axis, u_sign, f_axis, f_sign


def _section_span(
    vertices: np.ndarray, faces: np.ndarray, u_axis: int, level: float, axis: int
) -> tuple[float, float] | None:
    """The (lowest, highest) coordinate along `axis` of the mesh's cross-section at `level` along
    the up axis (the points where its edges cross the level), in the mesh's units; None where
    no edge crosses it."""
    tri = vertices[faces]
    edges = _edge_crossings(tri[..., u_axis] - level, tri[..., axis])
    at = np.concatenate([at[crosses] for crosses, at in edges])
    return (float(at.min()), float(at.max())) if len(at) else None


def _section_extent(vertices: np.ndarray, faces: np.ndarray, u_axis: int, level: float, axis: int) -> float:
    """The extent along `axis` of `_section_span` (0 where no edge crosses the level)."""
    span = _section_span(vertices, faces, u_axis, level, axis)
    return 0.0 if span is None else span[1] - span[0]


def _greenhouse_narrows(
    vertices: np.ndarray, faces: np.ndarray, u_axis: int, f_axis: int, lo: np.ndarray, hi: np.ndarray
) -> bool:
    """Whether the cross-section high up (the cabin, the roof) is shorter and narrower than the
    one low down (the body between the bumpers), along +u_axis: the sum of the two extents'
    differences, each a share of the mesh's extent. On every procedural body type, the
    sumo-data cars and the rally cars, with their wheels and without, the cabin's section is
    8-99% narrower and 15-86% shorter; the surface area near each end, the rule before, put 16
    of 27 bodies without wheels upside down."""
    (s_axis,) = {0, 1, 2} - {u_axis, f_axis}
    ext = hi - lo
    low, high = (lo[u_axis] + share * ext[u_axis] for share in GREENHOUSE_LEVELS)
    change = sum(
        (
            _section_extent(vertices, faces, u_axis, high, axis)
            - _section_extent(vertices, faces, u_axis, low, axis)
        )
        / ext[axis]
        for axis in (f_axis, s_axis)
    )
    return change <= 0


def _forward_rake(
    vertices: np.ndarray,
    faces: np.ndarray,
    centres: np.ndarray,
    areas: np.ndarray,
    u_axis: int,
    u_sign: float,
    f_axis: int,
) -> float:
    """Sum over faces of area x (upward normal component, > 0) x (normal component along
    +f_axis), as a share of the upward-facing area (sum of area x upward component): positive
    where upward-facing surface leans towards +f_axis; 0 where nothing faces up."""
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normals, axis=1)
    normals = normals / np.maximum(length, 1e-300)[:, None]
    middle = np.average(centres, axis=0, weights=areas)  # the caller refuses a mesh of no area
    outwards = np.where(np.sum(normals * (centres - middle), axis=1) < 0, -1.0, 1.0)
    normals *= outwards[:, None]
    up = areas * np.clip(normals[:, u_axis] * u_sign, 0.0, None)
    total = float(up.sum())
    return float(np.sum(up * normals[:, f_axis])) / total if total > 0 else 0.0


def _scale(path, length_in_units: float, unit: float | str, length: float | None) -> float:
    """Metres per unit of the file: declared, else from the vehicle's length, else 1 for a
    car-sized mesh."""
    if unit != "auto":
        scale = float(unit)
        if not (np.isfinite(scale) and scale > 0):
            raise ValueError(f"{path}: unit must be a positive number of metres per unit, got {unit!r}")
        return scale
    if length is not None:
        return float(length) / length_in_units
    if SIZE_LIMITS["length"][0] <= length_in_units <= SIZE_LIMITS["length"][1]:
        return 1.0
    raise ValueError(
        f"{path}: the mesh is {length_in_units:.3g} units long: declare its unit (metres per unit) "
        "or the vehicle's length"
    )


def load_vehicle_mesh(
    path: str | Path,
    *,
    up: str | None = None,
    forward: str | None = None,
    unit: float | str = "auto",
    length: float | None = None,
) -> VehicleMesh:
    """Loads `path` into the vehicle frame (see the module docstring for detection)."""
    path = Path(path)
    vertices, faces = _read(path)
    centres, areas = _surface_weights(vertices, faces)
    if not areas.sum() > 0:
        raise ValueError(f"{path}: every face of the mesh has zero area")
    u_axis, u_sign, f_axis, f_sign = _up_and_forward(path, vertices, faces, centres, areas, up, forward)
    # left = up x forward, so the frame stays right-handed
    basis_f, basis_u = np.zeros(3), np.zeros(3)
    basis_f[f_axis], basis_u[u_axis] = f_sign, u_sign
    basis_l = np.cross(basis_u, basis_f)
    mid = (vertices.min(axis=0) + vertices.max(axis=0)) / 2
    rotated = (vertices - mid) @ np.stack([basis_f, basis_l, basis_u], axis=1)
    rotated *= _scale(path, float(rotated[:, 0].max() - rotated[:, 0].min()), unit, length)
    rotated[:, 2] -= rotated[:, 2].min()  # wheels on the ground
    rotated[:, :2] -= (rotated[:, :2].max(axis=0) + rotated[:, :2].min(axis=0)) / 2
    mesh = VehicleMesh(rotated, faces, f"file:{path}#sha256={file_digest(path)}")
    for (name, (low, high)), size in zip(SIZE_LIMITS.items(), mesh.dims, strict=True):
        if not low <= size <= high:
            raise ValueError(
                f"{path}: not vehicle-sized: {name} {size:.2f} m is outside [{low}, {high}] m "
                f"(dimensions {', '.join(f'{d:.2f}' for d in mesh.dims)} m; check unit and axes)"
            )
    return mesh
