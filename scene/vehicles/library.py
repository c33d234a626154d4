"""Mesh ids to meshes, and exporting a set of generated vehicles.

A mesh id is one of
- "procedural:<body>:<seed>": scene.vehicles.procedural (body: sedan, hatchback, suv, van,
  pickup), always the same mesh for the same id;
- "builtin:<name>": one of the sumo-data cars (scene.vehicles.builtin);
- "trigger-rally:<name>": one of trigger-rally-data's cars (scene.vehicles.trigger_rally), an
  evaluation set read from that Debian package where it is installed;
- "file:<path>#sha256=<hex>": a user's mesh, loaded with detected axes; the file must still
  have that content; what the user declared of it follows as ",key=value" pairs (up, forward,
  unit, length: `loading.load_vehicle_mesh`'s arguments), e.g. "...#sha256=<hex>,up=+y,forward=-z";
- any of these followed by "@<length>x<width>x<height>" (metres): that mesh stretched to those
  dimensions, for simulators whose vehicles have fixed sizes (highway-env's are 5 x 2 m).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from scene.vehicle_types import BODY_TYPES
from scene.vehicles.builtin import load_builtin
from scene.vehicles.loading import VehicleMesh, file_digest, load_vehicle_mesh
from scene.vehicles.procedural import procedural_vehicle
from scene.vehicles.trigger_rally import load_trigger_rally


@functools.lru_cache(maxsize=256)
def _generated(mesh_id: str) -> VehicleMesh:
    """A procedural or built-in mesh: a pure function of its id, so it is made once and
    shared (read-only) by the world, the ground-truth sampling and the recordings."""
    kind, _, rest = mesh_id.partition(":")
    if kind == "procedural":
        body, _, seed = rest.partition(":")
        if body not in BODY_TYPES or not seed.lstrip("-").isdigit():
            raise ValueError(f"mesh id {mesh_id!r}: expected procedural:<body>:<integer seed>")
        mesh = procedural_vehicle(body, int(seed))
    elif kind == "trigger-rally":
        mesh = load_trigger_rally(rest)
    else:
        mesh = load_builtin(rest)
    mesh.vertices.setflags(write=False)
    mesh.faces.setflags(write=False)
    return mesh


DECLARED = ("up", "forward", "unit", "length")  # what a file id may say of its file, in this order


def _declared_options(declared: dict[str, str], mesh_id: str) -> dict:
    """load_vehicle_mesh's keyword arguments from a file id's ",key=value" pairs."""
    unknown = sorted(set(declared) - set(DECLARED))
    if unknown:
        raise ValueError(
            f"mesh id {mesh_id!r}: unknown {', '.join(unknown)} (a file id may declare {', '.join(DECLARED)})"
        )
    options: dict = {k: declared[k] for k in ("up", "forward") if k in declared}
    try:
        if "unit" in declared:
            options["unit"] = declared["unit"] if declared["unit"] == "auto" else float(declared["unit"])
        if "length" in declared:
            options["length"] = float(declared["length"])
    except ValueError:
        raise ValueError(f"mesh id {mesh_id!r}: unit and length must be numbers of metres") from None
    return options


@functools.lru_cache(maxsize=64)
def _file_mesh(path: str, digest: str, declared: tuple[tuple[str, str], ...] = ()) -> VehicleMesh:
    """A user's mesh file, loaded once per content and declaration (the digest is checked before
    each use): a benchmark makes every view of a mesh from the same file."""
    loaded = load_vehicle_mesh(path, **_declared_options(dict(declared), path))
    mesh_id = loaded.mesh_id + "".join(f",{k}={v}" for k, v in declared)  # the only writer of them
    mesh = VehicleMesh(loaded.vertices, loaded.faces, mesh_id)
    mesh.vertices.setflags(write=False)
    mesh.faces.setflags(write=False)
    return mesh


def resolve_mesh(mesh_id: str) -> VehicleMesh:
    """The mesh a scenario's mesh id stands for; ValueError for an id that resolves to nothing."""
    # a file id's path may hold an "@" of its own: its size suffix can only follow the hash
    at = mesh_id.rfind("@")
    if mesh_id.startswith("file:") and not 0 <= mesh_id.find("#sha256=") < at:
        at = -1
    if at >= 0:
        base, size = mesh_id[:at], mesh_id[at + 1 :]
        try:
            target = np.array([float(v) for v in size.split("x")])
        except ValueError:
            target = np.array([])
        if target.shape != (3,) or not (np.isfinite(target).all() and (target > 0).all()):
            raise ValueError(
                f"mesh id {mesh_id!r}: expected @<length>x<width>x<height> in metres after the id"
            )
        mesh = resolve_mesh(base)
        vertices = mesh.vertices * (target / np.array(mesh.dims))
        return VehicleMesh(vertices, mesh.faces, mesh_id)
    kind, _, rest = mesh_id.partition(":")
    if kind in ("procedural", "builtin", "trigger-rally"):
        return _generated(mesh_id)
    if kind == "file":
        path, _, digest = rest.partition("#sha256=")
        digest, *pairs = digest.split(",")
        if not digest:
            raise ValueError(f"mesh id {mesh_id!r}: a file id needs its content hash (#sha256=...)")
        if not all(k and v for k, _, v in (pair.partition("=") for pair in pairs)):
            raise ValueError(f"mesh id {mesh_id!r}: what follows the hash must be ,key=value pairs")
        declared = tuple(pair.partition("=")[::2] for pair in pairs)
        _declared_options(dict(declared), mesh_id)
        if not Path(path).is_file():
            raise ValueError(f"mesh id {mesh_id!r}: {path} does not exist")
        if file_digest(Path(path)) != digest:
            raise ValueError(f"mesh id {mesh_id!r}: {path} has changed since the scenario was made")
        return _file_mesh(path, digest, declared)
    raise ValueError(
        f"mesh id {mesh_id!r}: unknown kind {kind!r} (procedural, builtin, trigger-rally or file)"
    )


def mesh_id_for(
    name_or_path: str,
    *,
    up: str | None = None,
    forward: str | None = None,
    unit: float | str = "auto",
    length: float | None = None,
) -> str:
    """The mesh id a user means: a path to a mesh file (OBJ, PLY, STL, GLB/GLTF, OFF, AC3D) becomes
    its "file:" id, the absolute path with the content's hash and what is declared of it (up,
    forward, unit, length: as load_vehicle_mesh takes them; detected where not given), loaded
    once to check that it is a vehicle; anything else must already be a mesh id that resolves
    (and declares nothing here). ValueError naming what was given when neither holds."""
    declared = {"up": up, "forward": forward, "unit": None if unit == "auto" else unit, "length": length}
    given = tuple((k, str(v)) for k, v in declared.items() if v is not None)  # as an id spells them
    path = Path(name_or_path)
    if path.is_file():  # loaded here once, and kept for the id's later resolves
        path = path.resolve()
        return _file_mesh(str(path), file_digest(path), given).mesh_id
    if ":" not in name_or_path:
        raise ValueError(f"{name_or_path!r} is neither a mesh file nor a mesh id (kind:name)")
    if given:
        raise ValueError(f"{name_or_path!r}: axes, unit and length are declared for mesh files only")
    resolve_mesh(name_or_path)
    return name_or_path


def export_vehicles(out: str | Path, count: int, seed: int) -> list[Path]:
    """Writes `count` generated vehicles (body types in turn, seeds from `seed`) as PLY files
    and a contact sheet `vehicles.png` into folder `out`; returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import trimesh
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if count < 1:
        raise ValueError(f"count must be at least 1, got {count}")
    out = Path(out)
    if not out.is_dir():
        raise ValueError(f"{out}: no such folder")
    bodies = sorted(BODY_TYPES)
    rng = np.random.default_rng(seed)
    written, meshes = [], []
    for i in range(count):
        body = bodies[i % len(bodies)]
        mesh = procedural_vehicle(body, int(rng.integers(1 << 31)))
        path = out / f"{i:03d}_{mesh.mesh_id.replace(':', '_')}.ply"
        trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).export(path)
        written.append(path)
        meshes.append(mesh)
    columns = min(count, 5)
    rows = -(-count // columns)
    fig = plt.figure(figsize=(3 * columns, 2.6 * rows), dpi=100)
    light = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
    for i, mesh in enumerate(meshes):
        ax = fig.add_subplot(rows, columns, i + 1, projection="3d")
        tri = mesh.vertices[mesh.faces]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normal /= np.linalg.norm(normal, axis=1, keepdims=True) + 1e-12
        shade = 0.35 + 0.65 * np.clip(normal @ light, 0, 1)
        ax.add_collection3d(Poly3DCollection(tri, facecolors=plt.cm.Blues(shade), edgecolor="none"))
        ax.set_xlim(-3, 3)
        ax.set_ylim(-3, 3)
        ax.set_zlim(0, 3)
        ax.set_box_aspect((2, 2, 1), zoom=1.5)
        ax.view_init(18, -60)
        ax.set_axis_off()
        length, width, height = mesh.dims
        ax.set_title(f"{mesh.mesh_id}\n{length:.2f} x {width:.2f} x {height:.2f} m", fontsize=7)
    sheet = out / "vehicles.png"
    fig.savefig(sheet, bbox_inches="tight")
    plt.close(fig)
    return [*written, sheet]
