import numpy as np
import pytest
import trimesh

from scene.vehicles import load_vehicle_mesh, procedural_vehicle
from scene.vehicles.ac3d import read_ac3d

# Two objects under a group: a unit square (one quad) and, placed by the group's loc and its own
# rot (a quarter turn about z) and loc, a strip of two triangles; then an outline with no area
# and a data block of two lines that must be skipped whole.
SMALL = """AC3Db
MATERIAL "paint" rgb 1 0 0  amb 0.2 0.2 0.2  emis 0 0 0  spec 0.5 0.5 0.5  shi 10  trans 0
OBJECT world
kids 1
OBJECT group
name "car body"
loc 10 0 0
kids 3
OBJECT poly
name "roof"
numvert 4
0 0 0
1 0 0
1 1 0
0 1 0
numsurf 1
SURF 0x10
mat 0
refs 4
0 0 0
1 1 0
2 1 1
3 0 1
kids 0
OBJECT poly
data 12
first
second
rot 0 1 0  -1 0 0  0 0 1
loc 0 0 5
numvert 4
0 0 0 0 0 1
1 0 0 0 0 1
0 1 0 0 0 1
1 1 0 0 0 1
numsurf 1
SURF 0x14
refs 5
0 0 0 0 0
1 0 0 0 0
2 0 0 0 0
3 0 0 0 0
3 0 0 0 0
kids 0
OBJECT poly
numvert 2
0 0 0
0 0 9
numsurf 1
SURF 0x2
mat 0
refs 2
0 0 0
1 0 0
kids 0
"""


def test_objects_are_placed_by_their_own_and_their_parents_rot_and_loc(tmp_path):
    path = tmp_path / "small.ac"
    path.write_text(SMALL)
    vertices, faces = read_ac3d(path)
    # the quad fanned into two triangles, the strip's two (its repeated last vertex dropped),
    # nothing of the outline
    assert faces.shape == (4, 3)
    square = vertices[faces[:2]].reshape(-1, 3)
    assert set(map(tuple, square.round(9))) == {(10, 0, 0), (11, 0, 0), (11, 1, 0), (10, 1, 0)}
    # the strip's object: its rows turned by rot ((1, 0, 0) -> (0, 1, 0)), then moved by its loc
    # and the group's
    strip = vertices[faces[2:]].reshape(-1, 3)
    assert set(map(tuple, strip.round(9))) == {(10, 0, 5), (10, 1, 5), (9, 0, 5), (9, 1, 5)}
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert 0.5 * np.linalg.norm(normals, axis=1).sum() == pytest.approx(2.0)
    # every strip triangle's winding agrees with the first's
    assert np.sign(normals[2:, 2]).tolist() == [1.0, 1.0]


def _as_ac3d(vertices: np.ndarray, faces: np.ndarray, parts: int) -> str:
    """The mesh as an AC3D file of `parts` objects, each a slice of the faces with its own
    vertices stored relative to a `loc`, the first half of the faces as polygons and the rest
    as one-triangle strips (TORCS's tools write strips)."""
    out = ["AC3Db", 'MATERIAL "m" rgb 1 1 1 amb 1 1 1 emis 0 0 0 spec 0 0 0 shi 0 trans 0']
    out += ["OBJECT world", f"kids {parts}"]
    for k, chunk in enumerate(np.array_split(faces, parts)):
        used, local = np.unique(chunk, return_inverse=True)
        local = local.reshape(-1, 3)
        loc = vertices[used].mean(axis=0)
        out += ["OBJECT poly", f'name "part {k}"', "loc " + " ".join(f"{c:.9f}" for c in loc)]
        out += [f"numvert {len(used)}"] + [" ".join(f"{c:.9f}" for c in v - loc) for v in vertices[used]]
        out += [f"numsurf {len(local)}"]
        for i, tri in enumerate(local):
            out += ["SURF 0x10" if i % 2 == 0 else "SURF 0x14", "mat 0", "refs 3"]
            out += [f"{t} 0.5 0.5" for t in tri]
        out += ["kids 0"]
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("suffix", [".ac", ".acc"])
def test_a_car_in_ac3d_loads_as_the_same_car_from_ply(tmp_path, suffix):
    car = procedural_vehicle("hatchback", 3)
    y_up = car.vertices @ np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]).T  # AC3D's own axes
    (tmp_path / f"car{suffix}").write_text(_as_ac3d(y_up, car.faces, parts=3))
    trimesh.Trimesh(y_up, car.faces, process=False).export(tmp_path / "car.ply")
    from_ac3d = load_vehicle_mesh(tmp_path / f"car{suffix}")
    from_ply = load_vehicle_mesh(tmp_path / "car.ply")
    assert from_ac3d.dims == pytest.approx(car.dims, abs=1e-6)
    assert len(from_ac3d.faces) == len(car.faces)
    a = from_ac3d.vertices[from_ac3d.faces].reshape(-1, 3)
    b = from_ply.vertices[from_ply.faces].reshape(-1, 3)
    assert np.abs(np.sort(a, axis=0) - np.sort(b, axis=0)).max() < 1e-6
    assert from_ac3d.mesh_id.startswith(f"file:{tmp_path / f'car{suffix}'}#sha256=")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("solid stl\n", "not an AC3D file"),
        ("AC3Db\nOBJECT world\nkids 1\nOBJECT poly\nnumvert 3\n0 0 0\n1 0 0\n", "ends inside an object"),
        ("AC3Db\nOBJECT poly\nnumvert 1\n0 0 zero\nkids 0\n", "line 4: expected 3 numbers, got '0 0 zero'"),
        (
            "AC3Db\nOBJECT poly\nnumvert 3\n0 0 0\n1 0 0\n0 1 0\n"
            "numsurf 1\nSURF 0x10\nrefs 3\n0 0 0\n1 0 0\n7 0 0\nkids 0\n",
            "line 12: the surface refers to vertex 7 of 3",
        ),
        ("AC3Db\nOBJECT poly\nnumsurf 1\nSURF fast\n", "the surface flags 'fast' are not a number"),
        ("AC3Db\nOBJECT poly\nkids 0\nOBJECT poly\nnumvert 3\n0 0 0\n1 0 0\n0 1 0\nkids 0\n", "no faces"),
    ],
)
def test_a_broken_ac3d_file_names_the_file_and_the_line(tmp_path, text, message):
    path = tmp_path / "broken.ac"
    path.write_text(text)
    with pytest.raises(ValueError, match=r"broken\.ac") as caught:
        load_vehicle_mesh(path)
    assert message in str(caught.value)


def test_children_counted_but_missing_are_read_as_torcs_reads_them(tmp_path):
    """`kids 3` with one child, a stray line and then the file's end: the one child is read."""
    path = tmp_path / "short.acc"
    path.write_text(
        "AC3Db\nOBJECT world\nkids 3\nOBJECT poly\nnumvert 3\n0 0 0\n1 0 0\n0 1 0\n"
        "numsurf 1\nSURF 0x10\nmat 0\nrefs 3\n0 0 0\n1 0 0\n2 0 0\nkids 0\nMATERIAL stray\n"
    )
    vertices, faces = read_ac3d(path)
    assert vertices.tolist() == [[0, 0, 0], [1, 0, 0], [0, 1, 0]] and faces.tolist() == [[0, 1, 2]]
