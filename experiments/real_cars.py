"""The real-mesh evaluation: real car meshes no model trains on, seen as a LiDAR sees them.

Meshes: the sumo-data cars (always there) and, where Debian's trigger-rally-data is
installed, its nine cars (scene.vehicles.trigger_rally). Views of each mesh, drawn from a
seed like the training data (lidar.dataset: a random preset at its mounting height, 6-30 m
away in a random direction, the car's heading random, the preset's range noise):
- "self-occluded": the car alone, so only its near side is seen;
- "occluded": one or two procedural cars between it and the sensor, redrawn until at least
  MIN_OCCLUDED of its surface is hidden.
Every view keeps the sensor's position and the scan's other returns around the car
(lidar.targets' context), so completions can be held to what the scan saw.

Scores of one prediction (`score`): the paper's errors (experiments.metrics), the share of
predicted points more than OUTSIDE_M outside the true box (the mesh's bounds, vehicle frame),
and the footprint (experiments.clearance) of partial + prediction against the true one:
length, width and centre errors in metres. Both errors also against the hidden part of the
car's exterior alone (`View.exterior`, `seen_from_outside`): real meshes hold surface that no
ray from outside reaches (a cabin's insides, the floor pan, panels inside the body; on
trigger-rally's cars about 40% of the hidden samples), which no completion of a scan can know.
How much that costs is what `ideal_exterior` scores: the true hidden exterior itself, as many
points as a prediction, spread by exact farthest point sampling.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from experiments.clearance import footprint
from experiments.metrics import errors

VIEWS = ("self-occluded", "occluded")
MIN_OCCLUDED = 0.65  # share of the surface hidden in an "occluded" view
OUTSIDE_M = 0.10  # m outside the true box that counts a predicted point as outside
SEED = 20_000  # views use seeds no dataset of the project draws
MAX_TRIES = 40
PROCEDURAL_SEED = 7_000_000  # the control group's first car seed (procedural_mesh_ids)
# The exterior: surface samples seen from at least one viewpoint of a hemisphere around the car
# alone, EXTERIOR_RANGE times its bounding box's diagonal from the box's centre.
EXTERIOR_AZIMUTHS = 24
# degrees above the centre (a LiDAR 6-30 m away sees a car from 2-10 degrees), then overhead
EXTERIOR_ELEVATIONS = (3.0, 10.0, 25.0, 50.0)
EXTERIOR_RANGE = 3.0


def procedural_mesh_ids(per_body: int) -> list[str]:
    """A control group for the real meshes: `per_body` cars of each procedural body type
    (scene.vehicle_types), seeds PROCEDURAL_SEED on, seen in the same views. Training draws
    its cars' seeds at random from 2^31, so these are cars no model trained on (bar odds of
    about one in 40,000 for each). Scored beside the real cars, they tell the model's errors
    on its own generator's cars from those the step to real meshes adds."""
    from scene.vehicle_types import BODY_TYPES, vehicle_dims

    if per_body < 0:
        raise ValueError(f"per_body must be >= 0, got {per_body}")
    seeds = range(PROCEDURAL_SEED, PROCEDURAL_SEED + per_body)
    return [vehicle_dims(body, seed).mesh_id for body in sorted(BODY_TYPES) for seed in seeds]


def real_mesh_ids() -> list[str]:
    """The real meshes available here: sumo-data's, then trigger-rally-data's if installed."""
    from scene.vehicles import SUMO_CARS, trigger_rally

    ids = [f"builtin:{name}" for name in sorted(SUMO_CARS)]
    if trigger_rally.available():
        ids += [f"trigger-rally:{name}" for name in trigger_rally.NAMES]
    return ids


@dataclass(frozen=True, eq=False)
class View:
    """One scan of a real mesh. Clouds in its vehicle frame (metres): partial (n, 3), complete
    (m, 3) surface samples with visible (m,) and, cast when first asked for, exterior (m,)
    (`seen_from_outside`); sensor (3,); context (c, 3) other returns; lo, hi (3,) corners of
    the true box; caster, the ray caster that made it; top_elevation, the sensor's highest
    beam (radians)."""

    mesh_id: str
    view: str
    density: int
    partial: np.ndarray
    complete: np.ndarray
    visible: np.ndarray
    occlusion: float
    sensor: np.ndarray
    context: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    caster: str
    top_elevation: float | None = None

    @functools.cached_property
    def exterior(self) -> np.ndarray:
        return seen_from_outside(self.mesh_id, self.complete, self.caster)

    @property
    def missing(self) -> np.ndarray:
        return self.complete[~self.visible]

    @property
    def missing_exterior(self) -> np.ndarray:
        """The hidden samples on the car's exterior (m', 3)."""
        return self.complete[~self.visible & self.exterior]


def ideal_exterior(v: View, count: int = 512) -> np.ndarray | None:
    """(count, 3): the hidden exterior of view v itself, `count` of its samples by exact farthest
    point sampling (all of them, repeated in turn, when fewer); None when none is hidden. It
    stands for a completion that gets every surface a sensor could see exactly right: its
    GT->Pred against the whole truth is about what the surfaces no ray reaches cost alone."""
    from completion.sampling import ifps

    hidden = v.missing_exterior
    if len(hidden) == 0:
        return None
    if len(hidden) <= count:
        return hidden[np.arange(count) % len(hidden)]
    return hidden[ifps(hidden, count, start=0)]


def seen_from_outside(mesh_id: str, samples: np.ndarray, caster: str = "embree") -> np.ndarray:
    """(m,) bool: which surface samples (m, 3) of the mesh, its vehicle frame (metres), some
    viewpoint of the hemisphere around the car alone sees (module constants): the rest no ray
    from outside reaches."""
    from lidar.casters import open_world
    from lidar.targets import seen_from
    from scene.model import Actor, Frame
    from scene.vehicles import resolve_mesh

    mesh = resolve_mesh(mesh_id)
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    car = Actor("target", "car", 0.0, 0.0, 0.0, *mesh.dims, 0.0, mesh_id)
    centre = car.to_world(((lo + hi) / 2)[None])[0]
    reach = EXTERIOR_RANGE * float(np.linalg.norm(hi - lo))
    directions = [(0.0, 90.0)] + [
        (360.0 * k / EXTERIOR_AZIMUTHS, e) for e in EXTERIOR_ELEVATIONS for k in range(EXTERIOR_AZIMUTHS)
    ]
    targets = car.to_world(samples)
    seen = np.zeros(len(samples), dtype=bool)
    # the world needs an ego; it stands far off and is left out of the scene
    away = Actor("viewer", "car", 1e4, 1e4, 0.0, 4.5, 1.8, 1.5, 0.0, "")
    with open_world(caster) as world:
        world.set_frame(Frame(0.0, away, (car,)), exclude=("viewer",))
        for azimuth, elevation in directions:
            a, e = math.radians(azimuth), math.radians(elevation)
            origin = centre + reach * np.array(
                [math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)]
            )
            seen |= seen_from(world, origin, targets)
    return seen


def _placed(rng: np.random.Generator, mesh_id: str, dims: tuple[float, float, float], view: str):
    """One draw of the view's set-up: a sensor preset (mount height jittered), the target at
    the origin with a random heading, the sensor's car 6-30 m away facing it, and for an
    occluded view one or two cars of the procedural fleet between them. Returns (sensor
    spec, the sensor's car, the other cars)."""
    from lidar.sensors import PRESETS
    from scene.model import Actor
    from scene.vehicle_types import BODY_TYPES, vehicle_dims

    length, width, height = dims
    spec = PRESETS[str(rng.choice(sorted(PRESETS)))]
    spec = replace(spec, mount_height=spec.mount_height + float(rng.uniform(-0.15, 0.15)))
    yaw = float(rng.uniform(-math.pi, math.pi))
    target = Actor("target", "car", 0.0, 0.0, yaw, length, width, height, 0.0, mesh_id)
    distance, bearing = float(rng.uniform(6.0, 30.0)), float(rng.uniform(-math.pi, math.pi))
    sx, sy = distance * math.cos(bearing), distance * math.sin(bearing)
    ego = Actor("sensor", "car", sx, sy, bearing + math.pi, 4.5, 1.8, 1.5, 0.0, "")
    others = [target]
    if view == "occluded":
        for k in range(int(rng.integers(1, 3))):
            along, side = float(rng.uniform(0.3, 0.7)), float(rng.uniform(-1.5, 1.5))
            ox, oy = along * sx - side * math.sin(bearing), along * sy + side * math.cos(bearing)
            d = vehicle_dims(str(rng.choice(sorted(BODY_TYPES))), int(rng.integers(1 << 31)))
            heading = float(rng.uniform(-math.pi, math.pi))
            occluder = Actor(
                f"occluder_{k}", "car", ox, oy, heading, d.length, d.width, d.height, 0.0, d.mesh_id
            )
            if all(math.hypot(ox - a.x, oy - a.y) > (a.length + d.length) / 2 + 0.3 for a in [*others, ego]):
                others.append(occluder)
    return spec, ego, others


def make_view(
    mesh_id: str,
    view: str,
    density: int,
    index: int,
    *,
    caster: str = "embree",
    min_occluded: float = MIN_OCCLUDED,
    tries: int = MAX_TRIES,
) -> View:
    """View `index` of one mesh (module docstring): the same view for the same arguments.
    An "occluded" view is redrawn until at least `min_occluded` of the surface is hidden
    (higher for a check of heavy occlusion: 0.88 takes about 60 draws)."""
    from lidar.casters import open_world
    from lidar.targets import Unscannable, target_clouds
    from scene.model import Frame
    from scene.vehicles import resolve_mesh

    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; choose from {VIEWS}")
    mesh = resolve_mesh(mesh_id)
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    rng = np.random.default_rng([SEED, VIEWS.index(view), density, index, *mesh_id.encode()])
    for _ in range(tries):
        spec, ego, others = _placed(rng, mesh_id, mesh.dims, view)
        try:
            with open_world(caster) as world:
                t = target_clouds(
                    world,
                    Frame(0.0, ego, tuple(others)),
                    spec,
                    "target",
                    density,
                    seed=int(rng.integers(1 << 31)),
                    gt_samples=8192,
                    max_occlusion=0.95,
                )
        except Unscannable:
            continue
        if view == "occluded" and t.occlusion < min_occluded:
            continue
        return View(
            mesh_id,
            view,
            density,
            t.partial,
            t.complete,
            t.visible,
            t.occlusion,
            t.sensor,
            t.context,
            lo,
            hi,
            caster,
            t.top_elevation,
        )
    raise RuntimeError(f"{mesh_id}: no {view} view of {density} points in {tries} draws")


@dataclass(frozen=True)
class Score:
    pred_gt_cm2: float  # mean squared nearest distance, cm^2
    gt_pred_cm2: float
    cd_l1_cm: float
    fscore: float
    outside: float  # share of predicted points more than OUTSIDE_M outside the true box
    length_error: float  # m, |footprint length - true length|, of partial + prediction
    width_error: float
    centre_error: float  # m, footprint centre to the true centre
    pred_gt_exterior_cm2: float  # both errors against the hidden exterior alone (NaN: none hidden)
    gt_pred_exterior_cm2: float


def footprint_errors(points: np.ndarray, v: View) -> tuple[float, float, float]:
    """|length|, |width| and centre errors (m) of the footprint of `points` (vehicle frame)."""
    fp = footprint(points)
    true_centre = (v.lo[:2] + v.hi[:2]) / 2
    length, width = v.hi[0] - v.lo[0], v.hi[1] - v.lo[1]
    return abs(fp.length - length), abs(fp.width - width), float(np.linalg.norm(fp.centre - true_centre))


def score(prediction: np.ndarray, v: View) -> Score:
    """The scores of a predicted hidden region (p, 3) of view v (module docstring)."""
    e = errors(prediction, v.missing, v.complete)
    beyond = np.maximum(v.lo - prediction, prediction - v.hi).max(axis=1)
    fp = footprint_errors(np.concatenate([v.partial, prediction]), v)
    hidden_outside = v.missing_exterior
    ext = errors(prediction, hidden_outside, v.complete) if len(hidden_outside) else None
    return Score(
        1e4 * e.pred_gt_m2,
        1e4 * e.gt_pred_m2,
        100 * e.cd_l1_m,
        e.fscore,
        float((beyond > OUTSIDE_M).mean()),
        *fp,
        1e4 * ext.pred_gt_m2 if ext else math.nan,
        1e4 * ext.gt_pred_m2 if ext else math.nan,
    )
