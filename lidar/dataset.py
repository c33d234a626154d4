"""Training data: random vehicles scanned from random viewpoints, in shards with a manifest.

Sample i of a dataset with seed S draws everything from numpy's Generator([S, i]) alone, so
it is the same sample whichever process makes it and however often the run was interrupted:
- a vehicle from the library (procedural bodies with a random seed, or the sumo-data cars)
  at the origin, with a random heading;
- a sensor preset, placed 5 to 40 m away in a random direction at that preset's mounting
  height (+-0.15 m), its forward axis towards the vehicle, with half to twice the preset's
  range noise;
- 0 to 2 other vehicles between or beside them as occluders;
- the target's partial cloud of exactly `points` genuine hits (lidar.targets) and its
  complete surface (`gt_points` area-uniform samples) with the visibility of each sample.
A draw whose target is more than `max_occlusion` hidden, or hit fewer than `points` times, is
drawn again from the same generator.

On disk (`out`): shard-00000.npz ... each of `shard_size` samples (the last one may hold
fewer), and manifest.json with the config and the finished shards. A shard's keys, all
arrays of s samples, vehicle frame (x forward, y left, z up, metres):
  partial (s, points, 3) float32; complete (s, gt_points, 3) float32; visible (s, gt_points)
  bool; occlusion (s,) float32; sensor_position (s, 3) float32; dims (s, 3) float32 (length,
  width, height); mesh_id (s,) str; sensor (s,) str; index (s,) int64 (sample numbers).
Shards are written whole or not at all; a run on an existing folder checks that the config
matches and makes only the shards that are missing.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from lidar.casters import CASTERS, open_world
from lidar.executors import EXECUTORS, completed
from lidar.scan_file import save_arrays
from lidar.sensors import PRESETS
from lidar.targets import MAX_DENSITY, Unscannable, target_clouds
from scene.model import Actor, Frame
from scene.vehicle_types import BODY_TYPES, vehicle_dims
from storage.atomic import written_whole
from storage.dataset_layout import MANIFEST, manifest_text, shard_path
from storage.dataset_layout import read_manifest as read_layout

VEHICLE_SETS = ("procedural", "builtin")
MAX_TRIES = 20  # draws per sample before giving up (never reached in practice)
MAX_GT_POINTS = 1_000_000


def sample_bytes(config: DatasetConfig) -> int:
    """About how many bytes one sample takes on disk (float32 clouds, the visibility mask)."""
    return 12 * config.points + 13 * config.gt_points + 256


MIN_POINTS = 16  # fewer can all lie on one ring of a scan, or at one place


@dataclass(frozen=True)
class DatasetConfig:
    """What a dataset is made of; two runs with equal configs make identical files."""

    samples: int
    seed: int = 0
    shard_size: int = 256
    points: int = 2048  # partial points per sample
    gt_points: int = 4096  # complete-surface samples per sample
    min_distance: float = 5.0  # m, sensor to the vehicle's centre
    max_distance: float = 40.0  # m
    max_occluders: int = 2
    max_occlusion: float = 0.9  # share of the surface hidden; more hidden is drawn again
    sensors: tuple[str, ...] = ("vlp16", "hdl32", "hdl64", "os1-128")
    vehicles: str = "procedural"  # or "builtin": the sumo-data cars, a held-out set
    caster: str = "pybullet"

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2**63:
            raise ValueError(f"dataset seed must be an integer from 0 to 2**63 - 1, got {self.seed!r}")
        for name in ("samples", "shard_size", "points", "gt_points"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"dataset {name} must be a positive integer, got {value!r}")
        if self.points < MIN_POINTS:
            raise ValueError(
                f"dataset points must be at least {MIN_POINTS}: a partial of {self.points} "
                "point(s) has no extent for the model to be trained on"
            )
        if self.points > MAX_DENSITY:
            raise ValueError(
                f"dataset points must be at most {MAX_DENSITY} (a window scan's limit), got {self.points}"
            )
        if self.gt_points > MAX_GT_POINTS:
            raise ValueError(f"dataset gt_points must be at most {MAX_GT_POINTS}, got {self.gt_points}")
        if not 0 < self.min_distance <= self.max_distance:
            raise ValueError(
                f"dataset distances must satisfy 0 < min <= max, got "
                f"{self.min_distance} and {self.max_distance}"
            )
        if not 0 < self.max_occlusion <= 1:
            raise ValueError(f"dataset max_occlusion must lie in (0, 1], got {self.max_occlusion}")
        if self.max_occluders < 0:
            raise ValueError(f"dataset max_occluders must be >= 0, got {self.max_occluders}")
        unknown = sorted(set(self.sensors) - set(PRESETS))
        if not self.sensors or unknown:
            raise ValueError(
                f"dataset sensors must be presets of {sorted(PRESETS)}, got {list(self.sensors)}"
            )
        if self.vehicles not in VEHICLE_SETS:
            raise ValueError(f"dataset vehicles must be one of {VEHICLE_SETS}, got {self.vehicles!r}")
        if self.caster not in CASTERS:
            raise ValueError(f"dataset caster must be one of {CASTERS}, got {self.caster!r}")

    @property
    def shards(self) -> int:
        return math.ceil(self.samples / self.shard_size)

    def to_json(self) -> dict:
        return {**asdict(self), "sensors": list(self.sensors)}


def _vehicle(rng: np.random.Generator, vid: str, vehicles: str, x: float, y: float, yaw: float) -> Actor:
    if vehicles == "builtin":
        from scene.vehicles import SUMO_CARS, load_builtin

        name = str(rng.choice(sorted(SUMO_CARS)))
        length, width, height = load_builtin(name).dims
        mesh_id = f"builtin:{name}"
    else:
        d = vehicle_dims(str(rng.choice(sorted(BODY_TYPES))), int(rng.integers(1 << 31)))
        length, width, height, mesh_id = d.length, d.width, d.height, d.mesh_id
    return Actor(vid, "car", x, y, yaw, length, width, height, 0.0, mesh_id)


def _draw_scene(rng: np.random.Generator, config: DatasetConfig) -> tuple[Frame, str]:
    """A frame with the sensor's carrier as ego, the target and its occluders; the sensor."""
    sensor_name = str(rng.choice(list(config.sensors)))
    target = _vehicle(rng, "target", config.vehicles, 0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))
    distance = float(rng.uniform(config.min_distance, config.max_distance))
    bearing = float(rng.uniform(-math.pi, math.pi))  # of the sensor, seen from the target
    sx, sy = distance * math.cos(bearing), distance * math.sin(bearing)
    ego = Actor("sensor", "car", sx, sy, bearing + math.pi, 4.5, 1.8, 1.5, 0.0, "")
    others = [target]
    for k in range(int(rng.integers(config.max_occluders + 1))):
        for _ in range(MAX_TRIES):
            along = rng.uniform(0.25, 0.8)  # share of the way from the target to the sensor
            side = rng.uniform(-3.0, 3.0)  # m across the line of sight
            ox = along * sx - side * math.sin(bearing)
            oy = along * sy + side * math.cos(bearing)
            yaw = float(target.yaw + rng.choice([0.0, math.pi]) + rng.normal(0, 0.1))
            occluder = _vehicle(rng, f"occluder_{k}", config.vehicles, ox, oy, yaw)
            clear = all(
                math.hypot(ox - a.x, oy - a.y) > (a.length + occluder.length) / 2 + 0.3
                for a in [*others, ego]
            )
            if clear:
                others.append(occluder)
                break
    return Frame(0.0, ego, tuple(others)), sensor_name


def make_sample(config: DatasetConfig, index: int) -> dict:
    """Sample `index` of the dataset: the arrays of one row of a shard (module docstring)."""
    from dataclasses import replace

    rng = np.random.default_rng([config.seed, index])
    for _ in range(MAX_TRIES):
        frame, sensor_name = _draw_scene(rng, config)
        spec = PRESETS[sensor_name]
        # the preset's range noise from half to twice its published figure: sensors age and differ
        spec = replace(
            spec,
            mount_height=spec.mount_height + float(rng.uniform(-0.15, 0.15)),
            range_noise=spec.range_noise * float(rng.uniform(0.5, 2.0)),
        )
        try:
            with open_world(config.caster) as world:  # a fresh one: no vehicle is seen twice
                t = target_clouds(
                    world,
                    frame,
                    spec,
                    "target",
                    config.points,
                    seed=int(rng.integers(1 << 31)),
                    gt_samples=config.gt_points,
                    max_occlusion=config.max_occlusion,
                )
        except Unscannable:  # too hidden, too few hits or out of view: draw again
            continue
        target = frame.others[0]
        return {
            "partial": t.partial.astype(np.float32),
            "complete": t.complete.astype(np.float32),
            "visible": t.visible,
            "occlusion": np.float32(t.occlusion),
            "sensor_position": t.sensor.astype(np.float32),
            "dims": np.array([target.length, target.width, target.height], dtype=np.float32),
            "mesh_id": target.mesh_id,
            "sensor": sensor_name,
            "index": np.int64(index),
        }
    raise RuntimeError(f"sample {index}: no draw of {MAX_TRIES} hit its target {config.points} times")


def _make_shard(config: DatasetConfig, out: Path, shard: int) -> int:

    lo = shard * config.shard_size
    hi = min(config.samples, lo + config.shard_size)
    rows = [make_sample(config, i) for i in range(lo, hi)]
    arrays = {key: np.stack([r[key] for r in rows]) for key in rows[0]}
    save_arrays(arrays, shard_path(out, shard))
    return hi - lo


def _write_manifest(out: Path, config: DatasetConfig, done: list[int]) -> None:
    with written_whole(out / MANIFEST) as tmp:
        tmp.write_text(manifest_text(config.to_json(), done))


def read_manifest(out: Path) -> tuple[DatasetConfig, list[int]]:
    """The config and finished shards of the dataset in `out`; ValueError for a corrupt one."""
    raw, shards = read_layout(out)
    try:
        known = {f.name for f in fields(DatasetConfig)}
        if set(raw) - known:
            raise ValueError(f"unknown config keys {sorted(set(raw) - known)}")
        return DatasetConfig(**{**raw, "sensors": tuple(raw["sensors"])}), shards
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{Path(out) / MANIFEST}: not a readable dataset manifest ({error})") from None


def make_dataset(
    config: DatasetConfig,
    out: str | Path,
    *,
    workers: int | None = None,
    executor: str = "local",
    address: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> int:
    """Makes (or finishes) the dataset `config` in folder `out`, in `workers` processes
    (default: the cores) or as Ray tasks (executor "ray", on the cluster at `address`:
    lidar.executors; the folder must then be one the cluster's machines share); returns how
    many samples it made (0 when it was complete). `progress(n)` is told of every n samples
    written, first of those already there."""
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; choose from {EXECUTORS}")
    out = Path(out).resolve()
    fresh = not out.exists()
    need = config.samples * sample_bytes(config)
    free = shutil.disk_usage(next(p for p in (out, *out.parents) if p.exists())).free
    if need > free:
        raise ValueError(
            f"{config.samples} samples need about {need / 1e9:.3g} GB; {out} has {free / 1e9:.3g} GB free"
        )
    out.mkdir(parents=True, exist_ok=True)
    done: set[int] = set()
    if (out / MANIFEST).exists():
        existing, shards = read_manifest(out)
        if existing != config:
            mine, theirs = config.to_json(), existing.to_json()
            differ = ", ".join(
                f"{k} {mine[k]!r} here, {theirs[k]!r} there" for k in mine if mine[k] != theirs[k]
            )
            raise ValueError(
                f"{out} holds another dataset ({differ}); "
                "choose another folder, or the same settings to resume"
            )
        done = {s for s in shards if shard_path(out, s).exists()}
    for stale in out.glob(".shard-*.npz*"):  # temporary files of an interrupted write
        stale.unlink(missing_ok=True)
    _write_manifest(out, config, sorted(done))
    if progress:
        progress(sum(min(config.shard_size, config.samples - s * config.shard_size) for s in done))
    todo = [s for s in range(config.shards) if s not in done]
    made = 0
    jobs = [(shard, (config, out, shard)) for shard in todo]
    results = completed(_make_shard, jobs, workers=workers, executor=executor, address=address)
    try:
        for shard, count in results:
            made += count
            done.add(shard)
            _write_manifest(out, config, sorted(done))
            if progress:
                progress(count)
    except BaseException:
        results.close()  # the workers are stopped: none writes after the scan below
        # A shard a worker finished as the interruption came is whole (written to a temporary
        # file, then renamed) but missing from the manifest: it is kept, not left a stray. The
        # manifest is written again even when every finished shard is in `done`: the
        # interruption may have cut short the very write that was to record the last of them.
        done |= {s for s in todo if shard_path(out, s).exists()}
        _write_manifest(out, config, sorted(done))
        if fresh and not done:  # nothing to resume: leave no folder that would refuse the fixed rerun
            shutil.rmtree(out, ignore_errors=True)
        raise
    return made
