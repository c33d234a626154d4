"""highway-env backend: `two-way-v0` traffic, with the ego driven by IDM, in the scenario model.

highway-env's y axis points down, so y_world = -y and yaw = -heading (design.md). Its two
4 m lanes lie at y = 4 (towards +x) and y = 0 (towards -x); we shift them by 2 m so that the
road's centre line is y = 0, as on the SUMO road: lane `east_0` at y = -2, `west_0` at y = +2.
The env's agent would crash into the car ahead under the IDLE action, so the ego is replaced by
an IDM vehicle and the road is stepped directly at the env's simulation frequency (15 Hz),
without the env's 15-step episode limit. The env's own vehicles get procedural meshes of
random body types stretched to its 5 x 2 m footprint, with those meshes' heights; vehicles
placed from a situation keep their own sizes and meshes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version

import numpy as np

from scene.model import Actor, Frame, Lane, Road, RoadParams, Scenario, check_duration
from scene.sumo_backend import VehicleSpec
from scene.vehicle_types import BODY_TYPES, vehicle_dims

_Y_SHIFT = 2.0  # m: moves the env's lanes (y_world = 0 and -4) to +2 and -2


def _mesh_for(vehicle, rng: np.random.Generator) -> tuple[str, float]:
    """A procedural mesh of a random body type, stretched to the env's fixed footprint, and its
    height (the env has none): the mesh id and the height in metres."""
    body = sorted(BODY_TYPES)[int(rng.integers(len(BODY_TYPES)))]
    dims = vehicle_dims(body, int(rng.integers(1 << 31)))
    length, width = float(vehicle.LENGTH), float(vehicle.WIDTH)
    return f"{dims.mesh_id}@{length!r}x{width!r}x{dims.height!r}", dims.height


def _actor(vehicle, vid: str, kind: str, mesh: tuple[str, float]) -> Actor:
    x, y_env = (float(c) for c in vehicle.position)
    yaw = (-float(vehicle.heading) + math.pi) % (2 * math.pi) - math.pi
    return Actor(
        id=vid,
        kind=kind,
        x=x,
        y=-y_env + _Y_SHIFT,
        yaw=yaw,
        length=float(vehicle.LENGTH),
        width=float(vehicle.WIDTH),
        height=mesh[1],
        speed=float(vehicle.speed),
        mesh_id=mesh[0],
    )


_LANES = {"east_0": ("a", "b", 1), "west_0": ("b", "a", 0)}  # ours -> highway-env's


def _place(world, vehicles: Sequence[VehicleSpec], ego_id: str, idm_class) -> tuple[object, dict, dict]:
    """Replaces the env's traffic by `vehicles` (IDM-driven, with their own sizes and meshes)."""
    placed, names, meshes = [], {}, {}
    for spec in vehicles:
        if spec.lane not in _LANES:
            raise ValueError(
                f"vehicle {spec.id!r}: lane {spec.lane!r} is not on highway-env's road {sorted(_LANES)}"
            )
        lane = world.road.network.get_lane(_LANES[spec.lane])
        v = idm_class(
            world.road,
            lane.position(spec.position, 0.0),
            lane.heading_at(spec.position),
            spec.speed,
            target_lane_index=_LANES[spec.lane],
            target_speed=spec.max_speed or spec.speed,
        )
        v.LENGTH, v.WIDTH = spec.length, spec.width  # the env's collision checks read these
        placed.append(v)
        names[id(v)] = spec.id
        meshes[id(v)] = (spec.mesh_id, spec.height)
    world.road.vehicles = placed
    ego = placed[[s.id for s in vehicles].index(ego_id)]
    world.vehicle = ego
    return ego, names, meshes


def _own_traffic(world, ego: str, seed: int, idm) -> tuple[object, dict[int, str], dict[int, str]]:
    """The env's own traffic with an IDM-driven ego: the ego vehicle, and each vehicle's id
    ("ego", "car_1", ... in the env's order) and mesh, by Python id."""
    ego_vehicle = idm.create_from(world.vehicle)
    world.road.vehicles[world.road.vehicles.index(world.vehicle)] = ego_vehicle
    world.vehicle = ego_vehicle
    names = {id(v): (ego if v is ego_vehicle else f"car_{i}") for i, v in enumerate(world.road.vehicles)}
    rng = np.random.default_rng([seed, 1])  # the meshes, apart from the env's own randomness
    meshes = {id(v): _mesh_for(v, rng) for v in world.road.vehicles}
    return ego_vehicle, names, meshes


def _road(length: float, width: float, speed_limit: float) -> Road:
    """The env's straight two-way road in our frame (lanes east_0 and west_0)."""
    params = RoadParams(length=length, lanes_per_direction=1, lane_width=width, speed_limit=speed_limit)
    return Road(
        params,
        (
            Lane("east_0", ((0.0, -_Y_SHIFT), (length, -_Y_SHIFT)), width),
            Lane("west_0", ((length, _Y_SHIFT), (0.0, _Y_SHIFT)), width),
        ),
    )


def _provenance(frequency: float, extra: dict[str, str] | None) -> dict[str, str]:
    try:
        env_version = version("highway-env")
    except PackageNotFoundError:
        env_version = "unknown"
    return {
        "env": "two-way-v0",
        "highway_env_version": env_version,
        "step": repr(1 / frequency),
        **(extra or {}),
    }


def run_highway(
    *,
    seed: int,
    duration: float,
    vehicles: Sequence[VehicleSpec] | None = None,
    ego: str = "ego",
    provenance: dict[str, str] | None = None,
) -> Scenario:
    """Resets `two-way-v0` with `seed` and records every simulation step for `duration` s.

    vehicles: None keeps the env's own traffic (ids "ego", "car_1", ... in the env's order at
    reset); else these vehicles replace it, placed as on the SUMO road (lanes east_0 and
    west_0, positions along the lane), IDM-driven towards their max_speed.
    """
    check_duration(duration)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise TypeError(f"seed must be an integer, got {seed!r}")
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the envs)
    from highway_env.vehicle.behavior import IDMVehicle

    env = gym.make("two-way-v0", render_mode=None)
    try:
        env.reset(seed=seed)
        world = env.unwrapped
        if vehicles is None:
            ego_vehicle, names, meshes = _own_traffic(world, ego, seed, IDMVehicle)
        else:
            if ego not in [v.id for v in vehicles]:
                raise ValueError(f"the ego {ego!r} is not among the vehicles {[v.id for v in vehicles]}")
            ego_vehicle, names, meshes = _place(world, vehicles, ego, IDMVehicle)
        frequency = world.config["simulation_frequency"]
        lane = world.road.network.get_lane(("a", "b", 1))
        length, width = float(lane.length), float(lane.width_at(0))
        frames = []
        for i in range(math.floor(duration * frequency + 1e-9) + 1):
            actors = [
                _actor(v, names[id(v)], "ego" if v is ego_vehicle else "car", meshes[id(v)])
                for v in world.road.vehicles
            ]
            frames.append(
                Frame(
                    time=i / frequency,
                    ego=actors[[a.id for a in actors].index(ego)],
                    others=tuple(a for a in actors if a.id != ego),
                )
            )
            world.road.act()
            world.road.step(1 / frequency)
    finally:
        env.close()
    return Scenario(
        _road(length, width, float(lane.speed_limit)),
        tuple(frames),
        seed=seed,
        backend="highway",
        provenance=_provenance(frequency, provenance),
    )
