"""The paper's three driving situations and random traffic, as vehicles to place on the road.

Every situation puts the ego on lane `east_0` of the two-way road with three different cars
around it, each partly hidden from the ego by another car or by the ego's view along the
road. Positions are metres along each vehicle's lane from the lane's start (west lanes start
at the road's far end), speeds m/s.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from scene.model import RoadParams
from scene.sumo_backend import VehicleSpec
from scene.vehicle_types import BODY_TYPES, VehicleDims, vehicle_dims


def _spec(vid: str, d: VehicleDims, lane: str, position: float, speed: float, **kw) -> VehicleSpec:
    return VehicleSpec(
        vid, lane, position, speed, length=d.length, width=d.width, height=d.height, mesh_id=d.mesh_id, **kw
    )


def _car(vid: str, body: str, seed: int, lane: str, position: float, speed: float, **kw) -> VehicleSpec:
    return _spec(vid, vehicle_dims(body, seed), lane, position, speed, **kw)


def _ego(position: float, speed: float, max_speed: float | None = None) -> VehicleSpec:
    return _car("ego", "sedan", 0, "east_0", position, speed, max_speed=max_speed)


def following(road: RoadParams) -> list[VehicleSpec]:
    """A car ahead in the ego's lane, a second one ahead of it (mostly hidden by the first),
    and an oncoming car passing them."""
    far = road.length
    return [
        _ego(100.0, 10.0, max_speed=10.0),  # follows, does not overtake
        _car("car_ahead", "hatchback", 11, "east_0", 120.0, 10.0, max_speed=10.0),
        _car("car_beyond", "sedan", 12, "east_0", 142.0, 10.0, max_speed=10.0),
        _car("oncoming", "suv", 13, "west_0", far - 150.0, 10.0),
    ]


def overtaking(road: RoadParams) -> list[VehicleSpec]:
    """The ego closes on a slow van and overtakes it through the oncoming lane; a car further
    ahead and an oncoming pickup (which passes before the ego pulls out) complete the scene."""
    far = road.length
    return [
        _ego(60.0, 12.0),
        _car("slow_van", "van", 21, "east_0", 110.0, 5.0, max_speed=5.0),
        _car("car_ahead", "sedan", 22, "east_0", 180.0, 8.0, max_speed=8.0),
        _car("oncoming", "pickup", 23, "west_0", far - 200.0, 9.0),
    ]


def oncoming_behind_lead(road: RoadParams) -> list[VehicleSpec]:
    """A tall car ahead in the ego's lane partly hides an oncoming car, and a second oncoming
    car follows that one."""
    far = road.length
    return [
        _ego(100.0, 9.0, max_speed=9.0),  # follows, does not overtake
        _car("lead_suv", "suv", 31, "east_0", 118.0, 9.0, max_speed=9.0),
        _car("oncoming", "hatchback", 32, "west_0", far - 145.0, 9.0),
        _car("oncoming_2", "pickup", 33, "west_0", far - 165.0, 9.0),
    ]


SITUATIONS: dict[str, Callable[[RoadParams], list[VehicleSpec]]] = {
    "following": following,
    "overtaking": overtaking,
    "oncoming_behind_lead": oncoming_behind_lead,
}


def random_traffic(
    road: RoadParams,
    seed: int,
    *,
    density: float = 20.0,
    mean_speed: float = 10.0,
    speed_spread: float = 2.0,
) -> list[VehicleSpec]:
    """The ego 50 m into lane east_0 and random cars on every lane.

    density: vehicles per km per lane (exponential gaps, but never closer than SUMO accepts);
    mean_speed, speed_spread: m/s of the normal speed distribution, clipped to [1, limit].
    Body types and their seeds are drawn from `seed`, so the same seed gives the same traffic.
    """
    if not (density >= 0 and np.isfinite(density)):
        raise ValueError(f"density must be a finite number of vehicles per km >= 0, got {density}")
    if not (mean_speed > 0 and speed_spread >= 0):
        raise ValueError(
            f"mean_speed must be positive and speed_spread >= 0, got {mean_speed}, {speed_spread}"
        )
    rng = np.random.default_rng(seed)
    bodies = sorted(BODY_TYPES)
    ego = _ego(50.0, float(np.clip(mean_speed, 1.0, road.speed_limit)))
    cars = [ego]
    lanes = [f"{d}_{i}" for d in ("east", "west") for i in range(road.lanes_per_direction)]
    for lane in lanes:
        behind = ego if lane == "east_0" else None  # the car the next one is placed ahead of
        position = ego.position if behind else 0.0
        while density > 0:
            position += float(rng.exponential(1000.0 / density))
            body = bodies[int(rng.integers(len(bodies)))]
            dims = vehicle_dims(body, int(rng.integers(1 << 31)))
            speed = float(np.clip(rng.normal(mean_speed, speed_spread), 1.0, road.speed_limit))
            if behind is not None:
                position = max(
                    position,
                    behind.position + (behind.length + dims.length) / 2 + _insertion_gap(behind.speed, speed),
                )
            position = max(position, dims.length / 2)
            if position + dims.length / 2 > road.length:
                break
            car = _spec(f"car_{len(cars)}", dims, lane, position, speed, max_speed=speed)
            cars.append(car)
            behind = car
    return cars


def _insertion_gap(follower_speed: float, leader_speed: float) -> float:
    """Bumper gap (m) SUMO's default car-following model accepts at insertion, with a margin:
    minGap 2.5 m, a 1 s headway and the follower's extra braking distance (decel 4.5 m/s^2)."""
    return 3.5 + 1.2 * follower_speed + max(0.0, follower_speed**2 - leader_speed**2) / (2 * 4.5)
