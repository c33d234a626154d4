"""scene.vehicles.trigger_rally: Debian's trigger-rally-data cars, read from the package."""

import pytest

from scene.vehicles import resolve_mesh, trigger_rally
from scene.vehicles.loading import SIZE_LIMITS

needs_package = pytest.mark.skipif(
    not trigger_rally.available(), reason="trigger-rally-data is not installed"
)


def test_a_missing_package_names_how_to_install_it(tmp_path, monkeypatch):
    monkeypatch.setenv(trigger_rally.ENV_VAR, str(tmp_path / "nothing.zip"))
    assert not trigger_rally.available()
    with pytest.raises(RuntimeError, match="apt-get install trigger-rally-data"):
        trigger_rally.load_trigger_rally("cordo_wrc")


def test_unknown_cars_and_corrupt_zips_are_named(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="unknown trigger-rally car 'tesla'"):
        trigger_rally.load_trigger_rally("tesla")
    bad = tmp_path / "data.zip"
    bad.write_bytes(b"not a zip")
    monkeypatch.setenv(trigger_rally.ENV_VAR, str(bad))
    with pytest.raises(ValueError, match="cannot be read"):
        trigger_rally.load_trigger_rally("evo_wrc")


@needs_package
@pytest.mark.parametrize("name", trigger_rally.NAMES)
def test_every_car_is_car_sized_in_the_vehicle_frame(name):
    mesh = resolve_mesh(f"trigger-rally:{name}")
    length, width, height = mesh.dims
    assert length == pytest.approx(trigger_rally.LENGTHS[name.split("_")[0]])
    for (low, high), size in zip(SIZE_LIMITS.values(), mesh.dims, strict=True):
        assert low <= size <= high
    v = mesh.vertices
    assert v[:, 2].min() == pytest.approx(0.0)  # wheels on the ground
    assert abs(v[:, 0].max() + v[:, 0].min()) < 1e-9 and abs(v[:, 1].max() + v[:, 1].min()) < 1e-9
    assert width < 0.5 * length < height * 2  # a car's proportions, not a box of another axis order
    front, back = v[v[:, 0] > 0.3 * length], v[v[:, 0] < -0.3 * length]
    assert front[:, 2].max() < back[:, 2].max()  # the hood before the roof: +x is forward
