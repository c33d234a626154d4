"""Vehicle meshes: user files loaded into the vehicle frame, and the built-in real-mesh set."""

from scene.vehicles.builtin import SUMO_CARS, load_builtin
from scene.vehicles.loading import VehicleMesh, load_vehicle_mesh

__all__ = ["SUMO_CARS", "VehicleMesh", "load_builtin", "load_vehicle_mesh"]
