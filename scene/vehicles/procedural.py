"""Procedural vehicle meshes: seeded, watertight cars of five body types, with wheels.

A vehicle is the union (manifold3d) of a lower body, a narrower greenhouse and four wheels.
Body and greenhouse are extrusions of one side profile (x forward, z up) that the body type
shapes: a hood, a windshield, a roof, a rear window or hatch and a trunk, a cargo bed or none.
Every profile parameter is drawn from its type's range with the vehicle's seed; the overall
length, width and height are scene.vehicle_types' dimensions for (body, seed), so a scenario's
actor and its mesh always agree. Meshes are in the vehicle frame (x forward, y left, z up,
metres, origin at the footprint centre on the ground).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scene.vehicle_types import BODY_TYPES, vehicle_dims
from scene.vehicles.loading import VehicleMesh


@dataclass(frozen=True)
class Profile:
    """Ranges of a body type's side profile, as fractions of its length (x) or height (z)."""

    hood: tuple[float, float]  # front to windshield base, of length
    hood_height: tuple[float, float]  # of height
    windshield: tuple[float, float]  # run of the windshield, of length
    roof: tuple[float, float]  # roof length, of length
    rear_window: tuple[float, float]  # run of the rear window or hatch, of length
    deck_height: tuple[float, float]  # trunk lid or bed rim, of height
    wheelbase: tuple[float, float]  # of length
    wheel_radius: tuple[float, float]  # metres
    clearance: tuple[float, float]  # metres, body bottom above the ground
    bed: bool = False  # a pickup's open bed behind the cab (a rim-high deck here)


PROFILES: dict[str, Profile] = {
    "sedan": Profile((0.24, 0.30), (0.60, 0.68), (0.13, 0.17), (0.22, 0.30), (0.10, 0.14), (0.62, 0.70),
                     (0.57, 0.62), (0.30, 0.34), (0.13, 0.17)),
    "hatchback": Profile((0.20, 0.26), (0.58, 0.66), (0.15, 0.19), (0.30, 0.38), (0.06, 0.10), (0.55, 0.65),
                         (0.60, 0.66), (0.29, 0.33), (0.13, 0.16)),
    "suv": Profile((0.20, 0.25), (0.62, 0.70), (0.12, 0.16), (0.40, 0.48), (0.03, 0.06), (0.60, 0.70),
                   (0.58, 0.63), (0.34, 0.40), (0.19, 0.23)),
    "van": Profile((0.08, 0.13), (0.45, 0.55), (0.14, 0.20), (0.55, 0.65), (0.01, 0.03), (0.55, 0.65),
                   (0.58, 0.64), (0.31, 0.36), (0.15, 0.19)),
    "pickup": Profile((0.22, 0.27), (0.60, 0.68), (0.10, 0.14), (0.14, 0.20), (0.04, 0.06), (0.60, 0.68),
                      (0.58, 0.64), (0.36, 0.41), (0.20, 0.25), bed=True),
}  # fmt: skip

_WHEEL_WIDTH = 0.22  # m
_SEGMENTS = 32  # around a wheel


def _draw(rng: np.random.Generator, r: tuple[float, float]) -> float:
    return float(rng.uniform(*r))


def side_profile(body: str, seed: int) -> tuple[np.ndarray, float, float, float, float]:
    """The side profile polygon ((p, 2) x, z in metres, counter-clockwise) and the wheel layout
    (wheelbase, wheel radius, clearance, belt-line height) of vehicle (body, seed)."""
    dims = vehicle_dims(body, seed)
    p = PROFILES[body]
    rng = np.random.default_rng([seed, 7919, sorted(PROFILES).index(body)])
    L, H = dims.length, dims.height
    hood, hood_h = _draw(rng, p.hood) * L, _draw(rng, p.hood_height) * H
    shield, roof = _draw(rng, p.windshield) * L, _draw(rng, p.roof) * L
    rear, deck_h = _draw(rng, p.rear_window) * L, _draw(rng, p.deck_height) * H
    wheelbase, radius = _draw(rng, p.wheelbase) * L, _draw(rng, p.wheel_radius)
    clearance = min(_draw(rng, p.clearance), 0.8 * radius)
    front, back = L / 2, -L / 2
    roof_front = front - hood - shield
    roof_back = max(roof_front - roof, back + 0.02 * L)
    rear_top = max(roof_back - rear, back + 0.01 * L)
    nose = min(0.45 * hood_h, clearance + 0.35)
    points = [
        (back + 0.03 * L, clearance),  # rear bumper, bottom
        (front - 0.04 * L, clearance),  # front bumper, bottom
        (front, nose),  # nose
        (front - 0.015 * L, hood_h - 0.04 * H),  # front of the hood
        (roof_front + shield, hood_h),  # windshield base
        (roof_front, H),  # roof, front
        (roof_back, H),  # roof, back
    ]
    if p.bed:  # cab back, then the bed rim to the tailgate
        points += [(roof_back - 0.01 * L, deck_h), (back, deck_h)]
    else:
        points += [(rear_top, deck_h), (back, deck_h - 0.05 * H)]
    points.append((back, clearance + 0.25 * (deck_h - clearance)))  # rear bumper
    belt = min(hood_h, deck_h) - 0.02 * H
    return np.array(points), wheelbase, radius, clearance, belt


def procedural_vehicle(body: str, seed: int) -> VehicleMesh:
    """The watertight mesh of vehicle (body, seed), id "procedural:<body>:<seed>"."""
    import manifold3d as m3

    if body not in BODY_TYPES:
        raise ValueError(f"unknown body type {body!r}; choose from {sorted(BODY_TYPES)}")
    dims = vehicle_dims(body, seed)
    profile, wheelbase, radius, _, belt = side_profile(body, seed)
    W, H = dims.width, dims.height
    section = m3.CrossSection([profile])
    below = m3.CrossSection.square((2 * dims.length, belt)).translate((-dims.length, 0.0))
    above = m3.CrossSection.square((2 * dims.length, H)).translate((-dims.length, belt))

    def extrude(cs: m3.CrossSection, width: float) -> m3.Manifold:
        # profile (x, z) extruded along +Z, turned so that the extrusion runs along -y, centred
        return cs.extrude(width).rotate((90.0, 0.0, 0.0)).translate((0.0, width / 2, 0.0))

    body_width = W - 0.02
    parts = [extrude(section ^ below, body_width), extrude(section ^ above, 0.86 * body_width)]
    for x in (-wheelbase / 2 + 0.02 * dims.length, wheelbase / 2 + 0.02 * dims.length):
        for y in (W / 2, -W / 2 + _WHEEL_WIDTH):  # outer faces flush with the vehicle's width
            # a cylinder along +Z, turned to span [-wheel width, 0] in y, axle at height radius
            wheel = m3.Manifold.cylinder(_WHEEL_WIDTH, radius, radius, _SEGMENTS).rotate((90.0, 0.0, 0.0))
            parts.append(wheel.translate((x, y, radius)))
    solid = m3.Manifold.batch_boolean(parts, m3.OpType.Add)
    mesh = solid.to_mesh()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    return VehicleMesh(vertices, faces, dims.mesh_id)
