"""Procedural vehicle meshes: seeded, watertight cars of eight body types, with wheels.

A body is the intersection (manifold3d) of three extrusions, one per view, each a rounded
outline, so that the car has rounded edges in every direction as real cars do:
- the side profile (x forward, z up): bumpers standing proud of the nose and tail, a hood, a
  raked windshield, a roof, a rear window or hatch and a trunk, a cargo bed or none, its
  corners rounded (the roof's and the nose's more than the bumpers');
- the plan (x, y): the footprint with rounded front and rear corners of their own radii;
- the cross-section (y, z): rounded sills, the shoulder at the belt line and the greenhouse
  above it leaning inwards to a narrower roof (tumblehome), its corners rounded.
Wheel arches are cut into the body around each wheel, the wheels' outer faces sit flush
with the body's side, and side mirrors stand at the foot of the windshield (inside the
vehicle's width, which is given without mirrors). Every parameter is drawn from its type's
range with the vehicle's seed; the overall length, width and height are scene.vehicle_types'
dimensions for (body, seed), so a scenario's actor and its mesh always agree. Meshes are in
the vehicle frame (x forward, y left, z up, metres, origin at the footprint centre on the
ground).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scene.vehicle_types import BODY_TYPES, STREAMS, vehicle_dims
from scene.vehicles.loading import VehicleMesh


@dataclass(frozen=True)
class Profile:
    """Ranges of a body type's shape: fractions of its length (x), height (z) or width (y),
    or metres where marked."""

    hood: tuple[float, float]  # front to windshield base, of length
    hood_height: tuple[float, float]  # of height
    windshield: tuple[float, float]  # run of the windshield, of length
    roof: tuple[float, float]  # roof length, of length
    rear_window: tuple[float, float]  # run of the rear window or hatch, of length
    deck_height: tuple[float, float]  # trunk lid or bed rim, of height
    wheelbase: tuple[float, float]  # of length
    wheel_radius: tuple[float, float]  # metres
    clearance: tuple[float, float]  # metres, body bottom above the ground
    roof_width: tuple[float, float]  # roof width, of width (tumblehome)
    corner: tuple[float, float]  # metres, plan radius of the front corners (the rear: 0.6-0.9 of it)
    bed: bool = False  # a pickup's open bed behind the cab (a rim-high deck here)


PROFILES: dict[str, Profile] = {
    "sedan": Profile(
        (0.24, 0.30),
        (0.60, 0.68),
        (0.13, 0.17),
        (0.22, 0.30),
        (0.10, 0.14),
        (0.62, 0.70),
        (0.57, 0.62),
        (0.30, 0.34),
        (0.13, 0.17),
        (0.70, 0.80),
        (0.35, 0.55),
    ),
    "hatchback": Profile(
        (0.20, 0.26),
        (0.58, 0.66),
        (0.15, 0.19),
        (0.30, 0.38),
        (0.06, 0.10),
        (0.55, 0.65),
        (0.60, 0.66),
        (0.29, 0.33),
        (0.13, 0.16),
        (0.70, 0.80),
        (0.30, 0.50),
    ),
    # short hood, upright windshield base and an almost vertical hatch; the wheels at the corners
    "city": Profile(
        (0.14, 0.20),
        (0.55, 0.63),
        (0.14, 0.19),
        (0.32, 0.42),
        (0.03, 0.07),
        (0.55, 0.66),
        (0.62, 0.70),
        (0.26, 0.30),
        (0.12, 0.15),
        (0.72, 0.82),
        (0.25, 0.45),
    ),
    "wagon": Profile(
        (0.22, 0.27),
        (0.60, 0.66),
        (0.13, 0.17),
        (0.40, 0.48),
        (0.02, 0.05),
        (0.60, 0.68),
        (0.57, 0.62),
        (0.30, 0.34),
        (0.13, 0.17),
        (0.72, 0.82),
        (0.35, 0.55),
    ),
    "coupe": Profile(
        (0.27, 0.33),
        (0.60, 0.70),
        (0.16, 0.21),
        (0.14, 0.22),
        (0.16, 0.22),
        (0.64, 0.72),
        (0.56, 0.61),
        (0.31, 0.35),
        (0.11, 0.14),
        (0.66, 0.76),
        (0.40, 0.60),
    ),
    "suv": Profile(
        (0.20, 0.25),
        (0.62, 0.70),
        (0.12, 0.16),
        (0.40, 0.48),
        (0.03, 0.06),
        (0.60, 0.70),
        (0.58, 0.63),
        (0.34, 0.40),
        (0.19, 0.23),
        (0.76, 0.86),
        (0.30, 0.45),
    ),
    "van": Profile(
        (0.08, 0.13),
        (0.45, 0.55),
        (0.14, 0.20),
        (0.55, 0.65),
        (0.01, 0.03),
        (0.55, 0.65),
        (0.58, 0.64),
        (0.31, 0.36),
        (0.15, 0.19),
        (0.84, 0.92),
        (0.25, 0.40),
    ),
    "pickup": Profile(
        (0.22, 0.27),
        (0.60, 0.68),
        (0.10, 0.14),
        (0.14, 0.20),
        (0.04, 0.06),
        (0.60, 0.68),
        (0.58, 0.64),
        (0.36, 0.41),
        (0.20, 0.25),
        (0.78, 0.88),
        (0.25, 0.40),
        bed=True,
    ),
    "minibus": Profile(
        (0.04, 0.09),
        (0.40, 0.50),
        (0.10, 0.15),
        (0.68, 0.78),
        (0.01, 0.02),
        (0.55, 0.65),
        (0.60, 0.66),
        (0.32, 0.37),
        (0.16, 0.20),
        (0.86, 0.94),
        (0.20, 0.35),
    ),
}

_WHEEL_WIDTH = 0.22  # m
_SEGMENTS = 32  # around a wheel, and per turn of a rounded corner
_ARCH_GAP = 0.05  # m between a tyre and its wheel arch
_ROUND = (0.04, 0.10)  # m, corner radii of the side profile and the cross-section


def _draw(rng: np.random.Generator, r: tuple[float, float]) -> float:
    return float(rng.uniform(*r))


def side_profile(body: str, seed: int) -> tuple[np.ndarray, float, float, float, float]:
    """The side profile polygon ((p, 2) x, z in metres, counter-clockwise, before rounding)
    and the wheel layout (wheelbase, wheel radius, clearance, belt-line height) of vehicle
    (body, seed)."""
    dims = vehicle_dims(body, seed)
    p = PROFILES[body]
    rng = np.random.default_rng([seed, 7919, STREAMS.index(body)])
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
    bumper = clearance + min(0.22, 0.3 * (hood_h - clearance))  # top of the bumpers
    points = [
        (back + 0.02 * L, clearance),  # rear bumper, bottom
        (front - 0.02 * L, clearance),  # front bumper, bottom
        (front, clearance + 0.04),  # front bumper, face
        (front, bumper),  # front bumper, top
        (front - 0.012 * L, bumper + 0.02),  # grille, standing back from the bumper
        (front - 0.03 * L, hood_h - 0.03 * H),  # front of the hood
        (roof_front + shield, hood_h),  # windshield base
        (roof_front, H),  # roof, front
        (roof_back, H),  # roof, back
    ]
    if p.bed:  # cab back, then the bed rim to the tailgate
        points += [(roof_back - 0.01 * L, deck_h), (back + 0.01 * L, deck_h)]
    else:
        points += [(rear_top, deck_h), (back + 0.015 * L, deck_h - 0.05 * H)]
    points += [(back + 0.01 * L, bumper + 0.02), (back, bumper), (back, clearance + 0.04)]  # rear bumper
    belt = min(hood_h, deck_h) - 0.02 * H
    return np.array(points), wheelbase, radius, clearance, belt


def _rounded(polygon: np.ndarray, radius: float):
    """The polygon's cross-section with its convex corners rounded to `radius` (m), the
    outline otherwise unchanged (an inward then outward offset)."""
    import manifold3d as m3

    section = m3.CrossSection([polygon.tolist()])
    round_join = m3.JoinType.Round
    return section.offset(-radius, round_join, circular_segments=_SEGMENTS).offset(
        radius, round_join, circular_segments=_SEGMENTS
    )


def _plan(length: float, width: float, front: float, rear: float):
    """The footprint (x, y) with front and rear corner radii (m)."""
    import manifold3d as m3

    def rounded_box(r: float):
        r = min(r, 0.45 * width, 0.45 * length)
        core = m3.CrossSection.square((length - 2 * r, width - 2 * r)).translate(
            (r - length / 2, r - width / 2)
        )
        return core.offset(r, m3.JoinType.Round, circular_segments=_SEGMENTS)

    half = m3.CrossSection.square((length, width + 1.0)).translate((0.0, -width / 2 - 0.5))
    return (rounded_box(front) ^ half) + (rounded_box(rear) ^ half.translate((-length, 0.0)))


def _section(width: float, height: float, belt: float, roof_width: float, clearance: float) -> np.ndarray:
    """The cross-section (y, z) polygon: sills, shoulder at the belt, greenhouse to the roof."""
    w = width / 2
    sill = clearance + 0.12
    half = [(0.92 * w, 0.0), (w, sill), (w, belt), (0.95 * w, belt + 0.04), (roof_width * w, height)]
    return np.array([*half, *[(-y, z) for y, z in reversed(half)]])


def procedural_vehicle(body: str, seed: int) -> VehicleMesh:
    """The watertight mesh of vehicle (body, seed), id "procedural:<body>:<seed>"."""
    import manifold3d as m3

    if body not in BODY_TYPES:
        raise ValueError(f"unknown body type {body!r}; choose from {sorted(BODY_TYPES)}")
    dims = vehicle_dims(body, seed)
    profile, wheelbase, radius, clearance, belt = side_profile(body, seed)
    p = PROFILES[body]
    rng = np.random.default_rng([seed, 104729, STREAMS.index(body)])
    L, W, H = dims.length, dims.width, dims.height
    roof_width = _draw(rng, p.roof_width)
    corner = _draw(rng, p.corner)
    rear_corner = corner * _draw(rng, (0.6, 0.9))
    rounding = _draw(rng, _ROUND)

    # side profile (x, z) extruded along +Z, turned so that it runs along -y, then centred
    side = (
        _rounded(profile, rounding)
        .extrude(W + 1.0)
        .rotate((90.0, 0.0, 0.0))
        .translate((0.0, W / 2 + 0.5, 0.0))
    )
    plan = _plan(L, W, corner, rear_corner).extrude(H + 1.0).translate((0.0, 0.0, -0.5))
    # cross-section (y, z) extruded along +Z, carried to run along x: (y, z, X) -> (X, y, z)
    cyclic = np.array([[0.0, 0.0, 1.0, -L / 2 - 0.5], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    section = _rounded(_section(W, H, belt, roof_width, clearance), 1.5 * rounding)
    across = section.extrude(L + 1.0).transform(cyclic)
    shell = side ^ plan ^ across

    axles = (-wheelbase / 2 + 0.02 * L, wheelbase / 2 + 0.02 * L)
    arch_depth = _WHEEL_WIDTH + 0.1
    arches, wheels = [], []
    for x in axles:
        for y in (W / 2, -W / 2 + arch_depth):
            arch = m3.Manifold.cylinder(arch_depth + 0.2, radius + _ARCH_GAP, radius + _ARCH_GAP, _SEGMENTS)
            arches.append(arch.rotate((90.0, 0.0, 0.0)).translate((x, y + 0.2 if y > 0 else y, radius)))
        for y in (W / 2, -W / 2 + _WHEEL_WIDTH):  # outer faces flush with the vehicle's width
            # a cylinder along +Z, turned to span [-wheel width, 0] in y, axle at height radius
            wheel = m3.Manifold.cylinder(_WHEEL_WIDTH, radius, radius, _SEGMENTS).rotate((90.0, 0.0, 0.0))
            wheels.append(wheel.translate((x, y, radius)))
    shell = shell - m3.Manifold.batch_boolean(arches, m3.OpType.Add)

    # side mirrors at the foot of the windshield, their outer faces at the vehicle's width
    shield_x = profile[6][0]
    mirrors = [
        m3.Manifold.cube((0.12, 0.2, 0.1)).translate((shield_x - 0.1, y, belt + 0.06))
        for y in (W / 2 - 0.2, -W / 2)
    ]
    solid = m3.Manifold.batch_boolean([shell, *wheels, *mirrors], m3.OpType.Add)
    mesh = solid.to_mesh()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    return VehicleMesh(vertices, faces, dims.mesh_id)
