"""Body types of the vehicles in a scenario and the dimension ranges of real cars of each.

Ranges in metres (length, width without mirrors, height) cover the common European and North
American models of each type. A vehicle's dimensions are drawn from its type's ranges with a
seed, and its mesh id records the type and seed ("procedural:<type>:<seed>"), so the same id
always stands for the same vehicle; scene.vehicles will turn such an id into its mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BodyType:
    name: str
    length: tuple[float, float]  # m
    width: tuple[float, float]  # m
    height: tuple[float, float]  # m


BODY_TYPES: dict[str, BodyType] = {
    t.name: t
    for t in (
        BodyType("sedan", (4.3, 5.0), (1.75, 1.90), (1.40, 1.50)),
        BodyType("hatchback", (3.7, 4.4), (1.65, 1.80), (1.40, 1.55)),
        BodyType("wagon", (4.5, 4.95), (1.78, 1.90), (1.45, 1.55)),
        BodyType("coupe", (4.2, 4.8), (1.78, 1.92), (1.28, 1.40)),
        BodyType("suv", (4.3, 5.1), (1.80, 2.00), (1.60, 1.85)),
        BodyType("van", (4.8, 5.6), (1.90, 2.05), (1.90, 2.30)),
        BodyType("pickup", (5.0, 5.9), (1.85, 2.05), (1.75, 1.95)),
        BodyType("minibus", (4.9, 6.0), (1.90, 2.05), (1.95, 2.45)),
        # city cars and kei cars: Smart fortwo 2.70 m, Toyota Aygo 3.47, Fiat 500 3.57, VW up!
        # 3.60, Suzuki Alto 3.40 x 1.48, Honda N-Box 1.79 high
        BodyType("city", (2.6, 3.7), (1.48, 1.72), (1.45, 1.80)),
    )
}

# Each type's random stream: the alphabetical order the first eight had before the city cars
# came, then the city cars, so that every vehicle of those eight keeps its dimensions and shape
STREAMS = ("coupe", "hatchback", "minibus", "pickup", "sedan", "suv", "van", "wagon", "city")


@dataclass(frozen=True)
class VehicleDims:
    body: str
    seed: int
    length: float  # m
    width: float  # m
    height: float  # m

    @property
    def mesh_id(self) -> str:
        return f"procedural:{self.body}:{self.seed}"


def vehicle_dims(body: str, seed: int) -> VehicleDims:
    """The dimensions of vehicle (body, seed): the same pair always gives the same vehicle."""
    if body not in BODY_TYPES:
        raise ValueError(f"unknown body type {body!r}; choose from {sorted(BODY_TYPES)}")
    t = BODY_TYPES[body]
    rng = np.random.default_rng([seed, STREAMS.index(body)])
    length, width, height = (float(rng.uniform(*r)) for r in (t.length, t.width, t.height))
    return VehicleDims(body, int(seed), round(length, 3), round(width, 3), round(height, 3))
