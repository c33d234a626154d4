"""The built-in real-mesh set: the three OBJ cars that the sumo-data package ships.

They are drawn with y up and z forward, about 1.8 units long; each is scaled to a length
typical of its kind of vehicle.
"""

from __future__ import annotations

from pathlib import Path

from scene.vehicles.loading import VehicleMesh, load_vehicle_mesh

# name: (file in sumo/data/3D, length in metres)
SUMO_CARS = {
    "car-normal": ("car-normal-citrus.obj", 4.4),
    "car-minibus": ("car-minibus-citrus.obj", 5.0),
    "car-microcargo": ("car-microcargo-citrus.obj", 3.4),
}


def sumo_data_folder() -> Path:
    import sumo

    folder = Path(sumo.SUMO_HOME) / "data" / "3D"
    if not folder.is_dir():
        raise RuntimeError(
            f"the sumo-data meshes are missing: {folder} does not exist (pip install sumo-data)"
        )
    return folder


def load_builtin(name: str) -> VehicleMesh:
    """One of SUMO_CARS in the vehicle frame, its mesh id naming the file and its hash."""
    if name not in SUMO_CARS:
        raise ValueError(f"unknown built-in mesh {name!r}; choose from {sorted(SUMO_CARS)}")
    file, length = SUMO_CARS[name]
    return load_vehicle_mesh(sumo_data_folder() / file, up="+y", forward="+z", length=length)
