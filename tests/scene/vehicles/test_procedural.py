import numpy as np
import pytest
import trimesh

from experiments.cli import main
from scene.vehicle_types import BODY_TYPES, vehicle_dims
from scene.vehicles import SUMO_CARS, load_builtin, procedural_vehicle, resolve_mesh
from scene.vehicles.procedural import side_profile


@pytest.mark.parametrize("body", sorted(BODY_TYPES))
def test_procedural_vehicles_are_watertight_cars_of_their_dimensions(body):
    for seed in (0, 7):
        mesh = procedural_vehicle(body, seed)
        t = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        assert t.is_watertight and t.volume > 0
        d = vehicle_dims(body, seed)
        assert mesh.dims == pytest.approx((d.length, d.width, d.height), abs=2e-3)
        assert mesh.mesh_id == d.mesh_id
        v = mesh.vertices
        assert v[:, 2].min() == pytest.approx(0.0)
        # not a box: near the ground there are only the four wheels around their axles
        _, wheelbase, radius, clearance, _ = side_profile(body, seed)
        axles = np.array([-wheelbase / 2, wheelbase / 2]) + 0.02 * d.length
        low = v[v[:, 2] < 0.5 * clearance]
        assert np.abs(low[:, :1] - axles[None, :]).min(axis=1).max() <= radius + 1e-6
        assert {bool(x > 0) for x in low[:, 0]} == {True, False} and {bool(y > 0) for y in low[:, 1]} == {
            True,
            False,
        }
        # the front (hood) is lower than the roof
        front = v[:, 0] > 0.4 * d.length
        assert v[front, 2].max() < 0.8 * d.height


def test_same_id_same_mesh_and_profiles_differ_by_seed():
    a, b = procedural_vehicle("suv", 5), procedural_vehicle("suv", 5)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    assert not np.array_equal(side_profile("suv", 5)[0], side_profile("suv", 6)[0])


def test_mesh_ids_resolve(tmp_path):
    np.testing.assert_array_equal(
        resolve_mesh("procedural:van:3").vertices, procedural_vehicle("van", 3).vertices
    )
    assert resolve_mesh("builtin:car-normal").dims == load_builtin("car-normal").dims
    car = load_builtin("car-minibus")
    path = tmp_path / "mine.ply"
    trimesh.Trimesh(car.vertices, car.faces, process=False).export(path)
    from scene.vehicles import load_vehicle_mesh

    mine = load_vehicle_mesh(path)
    assert resolve_mesh(mine.mesh_id).dims == pytest.approx(mine.dims)
    path.write_bytes(path.read_bytes() + b" ")
    with pytest.raises(ValueError, match="has changed since"):
        resolve_mesh(mine.mesh_id)
    stretched = resolve_mesh("procedural:sedan:4@5.0x2.0x1.45")
    assert stretched.dims == pytest.approx((5.0, 2.0, 1.45)) and stretched.mesh_id.endswith("@5.0x2.0x1.45")
    for bad in (
        "procedural:tank:1",
        "procedural:sedan:x",
        "lego:1",
        "file:/nowhere.obj",
        "procedural:van:1@5x2",
    ):
        with pytest.raises(ValueError, match="mesh id"):
            resolve_mesh(bad)
    assert sorted(SUMO_CARS)


def test_vehicles_command_exports_meshes_and_a_contact_sheet(tmp_path, capsys):
    assert main(["vehicles", "--out", str(tmp_path), "--count", "6", "--seed", "1"]) == 0
    plys = sorted(tmp_path.glob("*.ply"))
    assert len(plys) == 6 and (tmp_path / "vehicles.png").stat().st_size > 10_000
    for ply in plys:
        assert trimesh.load(ply, process=False).is_watertight
    assert "wrote" in capsys.readouterr().out
    assert main(["vehicles", "--out", str(tmp_path / "missing")]) == 2
    assert "no such folder" in capsys.readouterr().err


def test_the_body_types_cover_real_fleets_with_rounded_bodies_and_wheel_arches():
    assert set(BODY_TYPES) >= {"sedan", "hatchback", "wagon", "coupe", "suv", "van", "pickup", "minibus"}
    mesh = procedural_vehicle("sedan", 3)
    v = mesh.vertices
    length, width, height = mesh.dims
    # rounded plan corners: at the very front the body is narrower than its width
    nose = v[v[:, 0] > length / 2 - 0.02]
    assert np.ptp(nose[:, 1]) < 0.9 * width
    # tumblehome: the roof is narrower than the body
    roof = v[v[:, 2] > height - 0.02]
    assert np.ptp(roof[:, 1]) < 0.9 * width
    # wheel arches: straight down through the tyre's outer half, the body ends at the arch
    # (axle height + radius + the gap) and the tyre starts below it
    from scene.vehicles.procedural import _ARCH_GAP

    _, wheelbase, radius, _, _ = side_profile("sedan", 3)
    axle = wheelbase / 2 + 0.02 * length
    t = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    down = t.ray.intersects_location(np.array([[axle, width / 2 - 0.05, 3.0]]), np.array([[0.0, 0.0, -1.0]]))[
        0
    ]
    z = np.sort(down[:, 2])[::-1]
    arch, tyre = z[np.argmin(np.abs(z - 2 * radius - _ARCH_GAP))], z[np.argmin(np.abs(z - 2 * radius))]
    assert arch == pytest.approx(2 * radius + _ARCH_GAP, abs=0.01) and tyre == pytest.approx(
        2 * radius, abs=0.01
    )
