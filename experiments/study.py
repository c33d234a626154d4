"""`occbench run`: the paper's study end to end, on built-in defaults or a TOML config.

For each situation: a SUMO (or highway-env) scenario, one frame of it (by default the one
whose farthest other vehicle is nearest, so that all of them are targets), the ego's HDL-64E
scan, and for every other vehicle (the targets) at every density its exact-density partial
cloud and ground truth (lidar.targets). Every method completes every partial: PF-Net with
each sampler (the paper's original IFPS loop and Cell-IFPS by default), the symmetry-aware
default completion ("symmetric": PF-Net with Cell-IFPS fused with the mirror image and held to
what the scan shows: the sensor's position, the ground, the other returns around the target)
and the baselines.
Each (situation, vehicle, density, method) is one row of results.parquet: the errors of
experiments.metrics, the times t1/t2/t3 (one torch thread, as one vehicle at a time), the
target's occlusion, and the collision-clearance check of experiments.clearance on the
completed cloud (partial + prediction); a "ground_truth" row per target checks the complete
surface the same way. The run folder also gets a manifest, the report (experiments.report)
and a Rerun recording (experiments.recording).
"""

from __future__ import annotations

import math
import shutil
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from completion import Completer, complete
from experiments.clearance import check, true_footprint
from experiments.config_files import read_table
from experiments.metrics import Errors, errors
from experiments.provenance import git_revision, package_versions
from experiments.result_files import write_json, write_table
from scene.pose import heading_axes

BASELINE_METHODS = ("mirror", "box", "none")


@dataclass(frozen=True)
class StudyConfig:
    """What a study runs; every field can be set in the [study] table of a TOML file."""

    situations: tuple[str, ...] = ("following", "overtaking", "oncoming_behind_lead")
    backend: str = "sumo"  # or "highway"
    seed: int = 0
    duration: float = 10.0  # s of simulation
    # the frame to scan; None: the one whose farthest other vehicle is nearest the ego
    traffic_density: float = 20.0  # vehicles per km and lane, for the "random" situation
    max_distance: float = 120.0  # m: vehicles farther from the ego are not targets (HDL-64E range)
    frame: int | None = None
    sensor: str = "hdl64"
    densities: tuple[int, ...] = (2048, 4048, 6048, 8048, 10048)
    samplers: tuple[str, ...] = ("ifps_reference", "cell_ifps")
    baselines: tuple[str, ...] = BASELINE_METHODS
    symmetric: bool = True  # the default completion (completion.symmetric) with the scan context
    weights: str | None = None  # a weights file; None: the shipped ones
    caster: str = "pybullet"
    gt_samples: int = 16384  # complete-surface samples per target
    record: bool = True  # write recording.rrd

    def __post_init__(self) -> None:
        from completion.inputs import SAMPLERS
        from lidar.casters import CASTERS
        from lidar.sensors import PRESETS
        from scene.generate import BACKENDS
        from scene.situations import SITUATIONS

        for name in ("situations", "densities", "samplers", "baselines"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        checks = [
            ("situations", self.situations, [*SITUATIONS, "random"]),
            ("backend", (self.backend,), BACKENDS),
            ("sensor", (self.sensor,), sorted(PRESETS)),
            ("samplers", self.samplers, SAMPLERS),
            ("baselines", self.baselines, BASELINE_METHODS),
            ("caster", (self.caster,), CASTERS),
        ]
        for name, values, allowed in checks:
            bad = [v for v in values if v not in allowed]
            if bad:
                raise ValueError(f"study {name}: unknown {bad}; choose from {list(allowed)}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2**31:
            raise ValueError(f"study seed must be an integer from 0 to 2**31 - 1, got {self.seed!r}")
        for name in ("symmetric", "record"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"study {name} must be true or false, got {getattr(self, name)!r}")
        for name in ("situations", "densities", "samplers", "baselines"):
            values = getattr(self, name)
            if len(set(values)) != len(values):
                raise ValueError(
                    f"study {name} repeats a value: {list(values)} (rows would be counted twice)"
                )
        if (
            not self.situations
            or not self.densities
            or not (self.samplers or self.baselines or self.symmetric)
        ):
            raise ValueError("a study needs situations, densities and at least one method")
        if any(not isinstance(d, int) or d < 1 for d in self.densities):
            raise ValueError(f"study densities must be positive integers, got {list(self.densities)}")


def load_config(path: str | Path) -> StudyConfig:
    """The [study] table of a TOML file; unknown keys are an error naming key and file."""
    return read_table(path, "study", StudyConfig)


def _farthest(frame) -> float:
    """The distance from the ego to its farthest other vehicle, metres."""
    e = frame.ego
    return max((math.hypot(a.x - e.x, a.y - e.y) for a in frame.others), default=0.0)


def _methods(config: StudyConfig) -> list[str]:
    symmetric = ["symmetric"] if config.symmetric else []
    return [f"pfnet/{s}" for s in config.samplers] + symmetric + list(config.baselines)


def study_tasks(config: StudyConfig) -> int:
    """The progress bar's total: one step per (situation, density), whatever the number of
    targets (each (target, density) advances 1 / targets of its situation)."""
    return len(config.situations) * len(config.densities)


def study_frame(config: StudyConfig, scenario) -> int:
    """The frame a situation is studied at: config.frame, else the one whose farthest other
    vehicle is nearest the ego (so that all of them are targets)."""
    if config.frame is None:
        return min(range(len(scenario.frames)), key=lambda i: _farthest(scenario.frames[i]))
    if not -len(scenario.frames) <= config.frame < len(scenario.frames):
        raise ValueError(
            f"frame {config.frame} is out of range: the scenario has {len(scenario.frames)} frames"
        )
    return config.frame


def _completion(completer: Completer, method: str, clouds):
    """One method's completion of a target's partial cloud (the scan context for symmetric)."""
    if method.startswith("pfnet/"):
        return completer.complete(clouds.partial, sampler=method.split("/")[1])
    if method == "symmetric":
        return completer.complete(
            clouds.partial,
            sampler="cell_ifps",
            symmetric=True,
            sensor=clouds.sensor,
            ground=0.0,
            scan=clouds.context,
            top_elevation=clouds.top_elevation,
        )
    return complete(clouds.partial, method=method)


def _clearance(cloud: np.ndarray, target, ego):
    """The clearance check of a cloud (n, 3) in the target's vehicle frame, ego passing by."""
    truth = true_footprint(target.x, target.y, target.yaw, target.length, target.width)
    ego_offset = float((np.array([ego.x, ego.y]) - truth.centre) @ heading_axes(target.yaw)[1])
    return check(target.to_world(cloud), truth, target.yaw, ego_offset, ego.width)


def target_rows(
    config: StudyConfig, completer: Completer, clouds, target, ego, base: dict
) -> tuple[list[dict], dict]:
    """(rows, predictions) of one target at one density: a row per method (errors, times,
    clearance) and a ground_truth row; predictions: method -> missing points (m, 3), metres,
    the target's vehicle frame."""
    rows, predictions = [], {}
    for method in _methods(config):
        result = _completion(completer, method, clouds)
        predictions[method] = result.missing
        scores = asdict(errors(result.missing, clouds.missing, clouds.complete))
        times = {"t1_ms": result.t_sample_ms, "t2_ms": result.t_generate_ms, "t3_ms": result.t_total_ms}
        clear = asdict(_clearance(result.completed, target, ego))
        rows.append({**base, "method": method, "sampler": result.sampler or "", **scores, **times, **clear})
    scores = dict.fromkeys((f.name for f in fields(Errors)), math.nan)
    times = dict.fromkeys(("t1_ms", "t2_ms", "t3_ms"), math.nan)
    clear = asdict(_clearance(clouds.complete, target, ego))
    rows.append({**base, "method": "ground_truth", "sampler": "", **scores, **times, **clear})
    return rows, predictions


def _density_rows(
    config: StudyConfig, completer: Completer, world, frame, k: int, density: int, recorder, base: dict
) -> list[dict]:
    """The rows of the k-th other vehicle of `frame` at one density (none when it cannot be
    hit `density` times); its clouds and predictions go to the recorder."""
    from lidar.sensors import sensor as preset
    from lidar.targets import Unscannable, target_clouds

    target = frame.others[k]
    try:
        clouds = target_clouds(
            world,
            frame,
            preset(config.sensor),
            target.id,
            density,
            seed=config.seed + 1000 * k + density,
            gt_samples=config.gt_samples,
        )
    except Unscannable:  # too far or hidden at this density: no target
        return []
    base = {**base, "density": density, "occlusion": clouds.occlusion}
    rows, predictions = target_rows(config, completer, clouds, target, frame.ego, base)
    if recorder is not None:
        recorder.target(base["situation"], target, density, clouds, predictions, rows)
    return rows


def run_situation(
    config: StudyConfig,
    situation: str,
    completer: Completer,
    recorder=None,
    progress: Callable[[float], None] | None = None,
    run_id: str | None = None,
) -> list[dict]:
    """Every row of one situation (module docstring). A target too far or too hidden to be
    hit `density` times is left out at that density (the paper's situations have none)."""
    from lidar.casters import open_world
    from lidar.scan import scan
    from lidar.sensors import sensor as preset
    from scene.generate import make_scenario

    scenario = make_scenario(
        config.backend, situation, seed=config.seed, duration=config.duration, density=config.traffic_density
    )
    index = study_frame(config, scenario)
    frame = scenario.frames[index]
    ego = frame.ego
    near = [a for a in frame.others if math.hypot(a.x - ego.x, a.y - ego.y) <= config.max_distance]
    rows = []
    with _one_torch_thread(), open_world(config.caster) as world:
        revolution = scan(world, frame, preset(config.sensor), seed=config.seed)
        if recorder is not None:
            recorder.scene(situation, scenario, index, revolution)
        if progress and not near:
            progress(len(config.densities))
        for k, target in enumerate(frame.others):
            if target not in near:
                continue
            base = {"run": run_id or situation, **_target_identity(config, situation, index, frame, target)}
            for density in config.densities:
                rows += _density_rows(config, completer, world, frame, k, density, recorder, base)
                if progress:
                    progress(1.0 / len(near))
    return rows


@contextmanager
def _one_torch_thread():
    """t2 of one vehicle at a time on one thread, as the paper times it; the caller's count after."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def _target_identity(config: StudyConfig, situation: str, index: int, frame, target) -> dict:
    """The columns that name a target's rows: the study's settings, the frame and the vehicle."""
    return {
        "sensor": config.sensor,
        "situation": situation,
        "backend": config.backend,
        "seed": config.seed,
        "frame": index,
        "time": frame.time,
        "vehicle": target.id,
        "mesh_id": target.mesh_id,
        "length": target.length,
        "width": target.width,
        "height": target.height,
        "distance": math.hypot(target.x - frame.ego.x, target.y - frame.ego.y),
    }


def run_study(config: StudyConfig, out: str | Path, progress: Callable[[float], None] | None = None) -> Path:
    """Runs the study into the folder `out` (made; an existing run there is refused) and
    returns the report's path. A study that fails or finds no target leaves nothing behind
    (a folder it made is removed), so the corrected command can use the same `out`."""
    out = Path(out)
    if (out / "results.parquet").exists():
        raise ValueError(f"{out} already holds a run; choose another --out")
    made = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    try:
        return _study_into(config, out, progress)
    except BaseException:
        if made:
            shutil.rmtree(out, ignore_errors=True)
        else:
            for name in ("recording.rrd", "results.parquet", "manifest.json"):
                (out / name).unlink(missing_ok=True)
        raise


def _study_into(config: StudyConfig, out: Path, progress: Callable[[float], None] | None) -> Path:
    from experiments.recording import Recorder
    from experiments.report import build_report

    started = time.time()
    completer = Completer.from_pretrained(config.weights)
    recorder = Recorder(out / "recording.rrd") if config.record else None
    rows: list[dict] = []
    try:
        for situation in config.situations:
            rows += run_situation(config, situation, completer, recorder, progress)
        if not rows:
            raise ValueError(
                f"the study found no target: no vehicle within max_distance = {config.max_distance:g} m of "
                f"the ego could be scanned at {list(config.densities)} points in {list(config.situations)}"
            )
        if recorder is not None:
            recorder.results(rows)
    finally:
        if recorder is not None:
            recorder.close()
    write_table(rows, out / "results.parquet")
    write_json(
        {
            "config": asdict(config),
            "weights": str(completer.path),
            "weights_training": completer.training,
            # the symmetric completion's second model, where it has one (completion.api.Completer)
            "mirror_weights": None if completer.mirror_path is None else str(completer.mirror_path),
            "packages": package_versions(),
            "git_revision": git_revision(),
            "started": started,
            "seconds": time.time() - started,
            "rows": len(rows),
        },
        out / "manifest.json",
    )
    return build_report(out)
