"""Vehicle meshes: procedural cars, user files loaded into the vehicle frame, the built-in set,
and mesh ids that resolve to them."""

from scene.vehicles.builtin import SUMO_CARS, load_builtin
from scene.vehicles.library import export_vehicles, mesh_id_for, resolve_mesh
from scene.vehicles.loading import VehicleMesh, load_vehicle_mesh
from scene.vehicles.procedural import procedural_vehicle

__all__ = [
    "SUMO_CARS",
    "VehicleMesh",
    "export_vehicles",
    "load_builtin",
    "load_vehicle_mesh",
    "mesh_id_for",
    "procedural_vehicle",
    "resolve_mesh",
]
