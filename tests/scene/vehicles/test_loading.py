import numpy as np
import pytest
import trimesh

from scene.vehicles import SUMO_CARS, VehicleMesh, load_builtin, load_vehicle_mesh
from scene.vehicles.builtin import sumo_data_folder


@pytest.mark.parametrize("name", sorted(SUMO_CARS))
def test_builtin_cars_are_vehicle_sized_in_the_vehicle_frame(name):
    mesh = load_builtin(name)
    length, width, height = mesh.dims
    assert length == pytest.approx(SUMO_CARS[name][1])
    assert 1.5 < width < 2.4 and 1.5 < height < 3.0
    v = mesh.vertices
    assert v[:, 2].min() == pytest.approx(0.0)  # on the ground
    assert v[:, 0].max() == pytest.approx(-v[:, 0].min()) and v[:, 1].max() == pytest.approx(-v[:, 1].min())
    assert mesh.mesh_id.startswith("file:") and "#sha256=" in mesh.mesh_id
    # the hood is at the front: the front quarter is lower than the middle
    front = v[v[:, 0] > 0.3 * length]
    assert front[:, 2].max() < 0.9 * height


@pytest.mark.parametrize("name", sorted(SUMO_CARS))
def test_detection_agrees_with_the_declared_axes(name):
    declared = load_builtin(name)
    detected = load_vehicle_mesh(sumo_data_folder() / SUMO_CARS[name][0], length=SUMO_CARS[name][1])
    np.testing.assert_allclose(detected.vertices, declared.vertices, atol=1e-9)


@pytest.mark.parametrize("suffix", [".ply", ".stl", ".off", ".glb", ".obj"])
def test_other_formats_axes_and_units(tmp_path, suffix):
    reference = load_builtin("car-normal")
    # a file in centimetres, x forward, z up: a typical CAD export
    cm = trimesh.Trimesh(reference.vertices * 100.0, reference.faces, process=False)
    path = tmp_path / f"car{suffix}"
    if suffix == ".glb":  # glTF is y-up by definition: rotate z-up into y-up
        cm.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
        cm.export(path)
        mesh = load_vehicle_mesh(path, forward="+x", unit=0.01)
    else:
        cm.export(path)
        mesh = load_vehicle_mesh(path, up="+z", forward="+x", unit=0.01)

    def unique(v):  # STL stores every triangle's own corners
        return np.unique(np.round(v, 5), axis=0)

    np.testing.assert_allclose(unique(mesh.vertices), unique(reference.vertices), atol=2e-5)


def test_a_mesh_in_metres_loads_without_a_unit(tmp_path):
    reference = load_builtin("car-minibus")
    path = tmp_path / "m.ply"
    trimesh.Trimesh(reference.vertices, reference.faces, process=False).export(path)
    mesh = load_vehicle_mesh(path)
    assert mesh.dims == pytest.approx(reference.dims)


def test_mesh_ids_follow_the_file_content(tmp_path):
    path = tmp_path / "a.obj"
    path.write_bytes((sumo_data_folder() / SUMO_CARS["car-normal"][0]).read_bytes())
    first = load_vehicle_mesh(path, up="+y", forward="+z", length=4.4).mesh_id
    assert first == load_vehicle_mesh(path, up="+y", forward="+z", length=4.4).mesh_id
    path.write_bytes(path.read_bytes() + b"\n# changed\n")
    assert load_vehicle_mesh(path, up="+y", forward="+z", length=4.4).mesh_id != first


def test_bad_files_name_the_file_and_the_problem(tmp_path):
    with pytest.raises(ValueError, match=r"nope\.obj: no such mesh file"):
        load_vehicle_mesh(tmp_path / "nope.obj")
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match=r"empty\.stl: the mesh file is empty"):
        load_vehicle_mesh(empty)
    garbage = tmp_path / "garbage.glb"
    garbage.write_bytes(b"\x00\x01 definitely not a mesh")
    with pytest.raises(ValueError, match=r"garbage\.glb: (cannot read the mesh|the mesh has no faces)"):
        load_vehicle_mesh(garbage)
    points = tmp_path / "points.ply"
    trimesh.PointCloud(np.random.default_rng(0).random((50, 3))).export(points)
    with pytest.raises(ValueError, match=r"points\.ply: the mesh has no faces"):
        load_vehicle_mesh(points)
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    with pytest.raises(ValueError, match=r"nan\.obj: the mesh has NaN"):
        load_vehicle_mesh(nan)
    flat = tmp_path / "flat.obj"  # every triangle degenerate: nothing a ray could hit
    flat.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n")
    with pytest.raises(ValueError, match=r"flat\.obj: every face of the mesh has zero area"):
        load_vehicle_mesh(flat)
    car = load_builtin("car-normal")
    huge = tmp_path / "huge.ply"
    trimesh.Trimesh(car.vertices * 1000.0, car.faces, process=False).export(huge)
    with pytest.raises(ValueError, match=r"huge\.ply: the mesh is 4\.4e\+03 units long: declare its unit"):
        load_vehicle_mesh(huge)
    with pytest.raises(ValueError, match=r"huge\.ply: not vehicle-sized: length 4400\.00 m"):
        load_vehicle_mesh(huge, unit=1.0)
    with pytest.raises(ValueError, match="up axis must be one of"):
        load_vehicle_mesh(huge, up="up", unit=0.001)
    with pytest.raises(ValueError, match="must differ"):
        load_vehicle_mesh(huge, up="+x", forward="-x", unit=0.001)
    with pytest.raises(ValueError, match="unknown built-in mesh"):
        load_builtin("tank")


def test_a_zero_area_or_broken_mesh_is_refused_wherever_it_comes_from():
    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    with pytest.raises(ValueError, match="mesh 'x': zero surface area"):
        VehicleMesh(vertices, np.array([[0, 1, 2]]), "x")
    with pytest.raises(ValueError, match="mesh 'x': a face refers to a vertex that does not exist"):
        VehicleMesh(vertices, np.array([[0, 1, 3]]), "x")
    with pytest.raises(ValueError, match=r"mesh 'x': needs \(v, 3\) vertices and \(f > 0, 3\) faces"):
        VehicleMesh(vertices, np.zeros((0, 3), dtype=np.int64), "x")


def test_a_users_mesh_file_or_id_becomes_a_mesh_id(tmp_path, monkeypatch):
    from scene.vehicles import mesh_id_for, resolve_mesh

    reference = load_builtin("car-minibus")
    path = tmp_path / "van.ply"
    trimesh.Trimesh(reference.vertices, reference.faces, process=False).export(path)
    monkeypatch.chdir(tmp_path)
    mesh_id = mesh_id_for("van.ply")  # relative to where the user stands: the id is absolute
    assert mesh_id.startswith(f"file:{path}#sha256=")
    assert resolve_mesh(mesh_id).dims == pytest.approx(reference.dims)
    assert resolve_mesh(mesh_id) is resolve_mesh(mesh_id)  # loaded once for all its views
    assert mesh_id_for("builtin:car-normal") == "builtin:car-normal"
    with pytest.raises(ValueError, match=r"'nothing\.obj' is neither a mesh file nor a mesh id"):
        mesh_id_for("nothing.obj")
    with pytest.raises(ValueError, match="unknown kind 'car'"):
        mesh_id_for("car:normal")
    trimesh.Trimesh(reference.vertices * 1e-3, reference.faces, process=False).export(tmp_path / "tiny.ply")
    with pytest.raises(ValueError, match=r"tiny\.ply"):
        mesh_id_for("tiny.ply")
    # an "@" in the path is the path's, not a size suffix; one after the hash still sizes it
    (tmp_path / "fleet@2026").mkdir()
    trimesh.Trimesh(reference.vertices, reference.faces, process=False).export(
        tmp_path / "fleet@2026" / "van.ply"
    )
    at_id = mesh_id_for(str(tmp_path / "fleet@2026" / "van.ply"))
    assert resolve_mesh(at_id).dims == pytest.approx(reference.dims)
    assert resolve_mesh(f"{at_id}@5x2x2.5").dims == pytest.approx((5, 2, 2.5))
    with pytest.raises(ValueError, match="needs its content hash"):
        resolve_mesh(f"file:{tmp_path}/fleet@2026/van.ply")
    trimesh.Trimesh(reference.vertices * 1.1, reference.faces, process=False).export(path)
    with pytest.raises(ValueError, match="has changed since the scenario was made"):
        resolve_mesh(mesh_id)  # the cache holds the old content, but the file is read again


def test_our_own_cars_load_the_right_way_up_however_the_file_holds_them(tmp_path):
    from scipy.spatial import cKDTree

    from scene.vehicle_types import BODY_TYPES
    from scene.vehicles import procedural_vehicle

    turns = {  # how a file might hold a car: a rotation of the vehicle frame
        "as is": np.eye(3),
        "upside down": np.diag([1.0, -1.0, -1.0]),
        "y up, as OBJ files often are": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),
    }
    wrong_way_up, backwards, loaded = [], [], 0
    for body in sorted(BODY_TYPES):
        for seed in range(3):
            car = procedural_vehicle(body, seed)
            for name, turn in turns.items():
                path = tmp_path / f"{body}{seed}.ply"
                trimesh.Trimesh(car.vertices @ turn.T, car.faces, process=False).export(path)
                mesh = load_vehicle_mesh(path)
                loaded += 1
                assert mesh.dims == pytest.approx(car.dims)
                for found, flip in ((wrong_way_up, [1, -1, -1]), (backwards, [-1, -1, 1])):
                    other = car.vertices * flip
                    other[:, 2] -= other[:, 2].min()
                    if cKDTree(other).query(mesh.vertices)[0].max() < 1e-6:
                        found.append((body, seed, name))
    # the tyres leave the wheelbase open just above the ground (before: 30 of 54 of these cars
    # came out upside down); the windshield's lean tells the front, and where it is weak (a
    # sedan's, a coupe's: a fastback's rear glass leans more, coupe 0) the cabin behind the
    # middle does (until session 35: the lower end, backwards for 24 of 54; until session 36
    # coupe 0 backwards)
    assert wrong_way_up == [] and loaded == 3 * 3 * len(BODY_TYPES)
    assert backwards == []


def test_bodies_without_their_wheels_load_the_right_way_up(tmp_path):
    """Game and CAD bodies often come without wheels (the program draws them): then no tyre
    leaves the wheelbase open, and the cabin's section being shorter and narrower than the
    body's tells the top; the front is found as with the wheels. The surface area near each
    end, the rule before, put 16 of 27 such bodies (our cars, the rally cars) upside down."""
    from scipy.spatial import cKDTree

    from scene.vehicle_types import BODY_TYPES
    from scene.vehicles import procedural_vehicle
    from scene.vehicles.procedural import _WHEEL_WIDTH, side_profile, vehicle_dims

    turns = {"as is": np.eye(3), "upside down, y up": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])}
    wrong_way_up, loaded = [], 0
    for body in sorted(BODY_TYPES):
        for seed in range(2):
            car, dims = procedural_vehicle(body, seed), vehicle_dims(body, seed)
            _, wheelbase, radius, _, _ = side_profile(body, seed)
            centres = car.vertices[car.faces].mean(axis=1)
            tyre = np.zeros(len(centres), dtype=bool)
            for x in (-wheelbase / 2 + 0.02 * dims.length, wheelbase / 2 + 0.02 * dims.length):
                tyre |= (np.hypot(centres[:, 0] - x, centres[:, 2] - radius) < radius + 0.01) & (
                    np.abs(centres[:, 1]) > dims.width / 2 - _WHEEL_WIDTH - 0.01
                )
            assert 0 < tyre.sum() < len(tyre) / 2
            shell = trimesh.Trimesh(car.vertices, car.faces[~tyre], process=False)
            shell.remove_unreferenced_vertices()
            for name, turn in turns.items():
                path = tmp_path / f"{body}{seed}.ply"
                trimesh.Trimesh(shell.vertices @ turn.T, shell.faces, process=False).export(path)
                mesh = load_vehicle_mesh(path)
                loaded += 1
                # the shell as it was, neither upside down nor turned front to back
                turned = {
                    flip: shell.vertices * flip for flip in ((1, 1, 1), (-1, -1, 1), (1, -1, -1), (-1, 1, -1))
                }
                match = [
                    flip
                    for flip, v in turned.items()
                    if cKDTree(v - [0, 0, v[:, 2].min()]).query(mesh.vertices)[0].max() < 1e-6
                ]
                assert len(match) == 1
                if match[0] != (1, 1, 1):  # upside down, or turned front to back
                    wrong_way_up.append((body, seed, name, match[0]))
    assert wrong_way_up == [] and loaded == 2 * 2 * len(BODY_TYPES)


def test_a_file_id_carries_the_axes_and_unit_declared_for_its_file(tmp_path):
    """A car in centimetres with y up, declared so (and, to tell the declaration from detection,
    its front declared at -x): it comes out exactly as declared, and the declaration is part of
    its id, so a scenario or a benchmark that stores the id loads it the same way."""
    from scene.vehicles import mesh_id_for, procedural_vehicle, resolve_mesh

    car = procedural_vehicle("hatchback", 4)
    y_up_cm = car.vertices @ np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]).T * 100
    path = tmp_path / "hatchback.ply"
    trimesh.Trimesh(y_up_cm, car.faces, process=False).export(path)
    mesh_id = mesh_id_for(str(path), up="+y", forward="-x", unit=0.01)
    assert mesh_id.endswith(",up=+y,forward=-x,unit=0.01") and "#sha256=" in mesh_id
    mesh = resolve_mesh(mesh_id)
    assert mesh.mesh_id == mesh_id
    upright = car.vertices - [0, 0, car.vertices[:, 2].min()]
    assert np.abs(mesh.vertices - upright * [-1, -1, 1]).max() < 1e-6  # turned, as declared
    detected = load_vehicle_mesh(path, length=car.dims[0])  # detection alone: the right way round
    assert np.abs(detected.vertices - upright).max() < 1e-6
    digest = mesh_id.split("#sha256=")[1].split(",")[0]
    for bad, message in (
        (f"file:{path}#sha256={digest},colour=red", "unknown colour"),
        (f"file:{path}#sha256={digest},unit=cm", "unit and length must be numbers"),
        (f"file:{path}#sha256={digest},up", "must be ,key=value pairs"),
        (f"file:{path}#sha256={digest},up=up", "up axis must be one of"),
    ):
        with pytest.raises(ValueError, match=message):
            resolve_mesh(bad)
    with pytest.raises(ValueError, match="declared for mesh files only"):
        mesh_id_for("builtin:car-normal", up="+z")
