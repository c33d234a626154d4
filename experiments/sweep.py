"""`occbench sweep CONFIG.toml`: a grid of studies, in parallel, resumable, local or on Ray.

The [sweep] table lists values per axis; every combination of situation, seed, sensor and
traffic density is one run (experiments.study.run_situation with the other settings: the
densities, samplers and baselines). Runs execute in parallel processes (`workers`, default the
cores) or as Ray tasks (`--executor ray`, on the cluster at `--address`, a local one by
default). Each finished run's rows land in parts/<run>.parquet (whole or not at all) and
results.parquet is rebuilt from all parts, in grid order; a sweep started again on the same
folder runs only the runs without a part, so a kill loses no row and repeats none. Rows get
an `occlusion_level` column from the `occlusion_levels` bin edges. With `record = true`
each run also writes its Rerun recording, recordings/<run>.rrd (`occbench view` lists them).
"""

from __future__ import annotations

import itertools
import json
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from experiments.config_files import read_table
from experiments.result_files import write_json, write_table
from experiments.study import StudyConfig
from lidar.executors import EXECUTORS, completed
from storage.atomic import written_whole
from storage.json_files import read_json

TIMING_COLUMNS = ("t1_ms", "t2_ms", "t3_ms")  # the only columns that differ from run to run


@dataclass(frozen=True)
class SweepConfig:
    situations: tuple[str, ...] = ("following", "overtaking", "oncoming_behind_lead")
    seeds: tuple[int, ...] = (0,)
    sensors: tuple[str, ...] = ("hdl64",)
    traffic_densities: tuple[float, ...] = (20.0,)  # vehicles per km and lane ("random" only)
    densities: tuple[int, ...] = (2048,)
    samplers: tuple[str, ...] = ("cell_ifps",)
    baselines: tuple[str, ...] = ("mirror",)
    symmetric: bool = True  # the default completion too (the study's `symmetric`)
    occlusion_levels: tuple[float, ...] = (0.0, 0.6, 0.7, 0.8, 0.9, 1.0)  # bin edges
    backend: str = "sumo"
    duration: float = 10.0
    weights: str | None = None
    caster: str = "pybullet"
    gt_samples: int = 16384
    max_distance: float = 120.0  # m: vehicles farther from the ego are not targets
    workers: int | None = None
    record: bool = False  # a Rerun recording per run, recordings/<run>.rrd (about 8 MB each)

    def __post_init__(self) -> None:
        for f in fields(self):
            if isinstance(getattr(self, f.name), list):
                object.__setattr__(self, f.name, tuple(getattr(self, f.name)))
        for name in ("situations", "seeds", "sensors", "traffic_densities"):
            values = getattr(self, name)
            if len(set(values)) != len(values):
                raise ValueError(f"sweep {name} repeats a value: {list(values)}")
        if not isinstance(self.record, bool):
            raise ValueError(f"sweep record must be true or false, got {self.record!r}")
        edges = self.occlusion_levels
        if len(edges) < 2 or any(b <= a for a, b in itertools.pairwise(edges)):
            raise ValueError(f"sweep occlusion_levels must be increasing bin edges, got {list(edges)}")
        self.points()  # builds every run's StudyConfig: a bad value fails before any run starts

    def points(self) -> list[tuple[str, StudyConfig, str]]:
        """(run id, study config, situation) of every run, in grid order."""
        out = []
        for situation, seed, sensor, traffic in itertools.product(
            self.situations, self.seeds, self.sensors, self.traffic_densities
        ):
            study = StudyConfig(
                situations=(situation,),
                backend=self.backend,
                seed=seed,
                duration=self.duration,
                sensor=sensor,
                densities=self.densities,
                samplers=self.samplers,
                baselines=self.baselines,
                symmetric=self.symmetric,
                weights=self.weights,
                caster=self.caster,
                gt_samples=self.gt_samples,
                record=False,
                traffic_density=traffic,
                max_distance=self.max_distance,
            )
            run_id = f"{situation}-seed{seed}-{sensor}" + (
                f"-traffic{traffic:g}" if situation == "random" else ""
            )
            if any(p[0] == run_id for p in out):
                if situation != "random":
                    continue  # traffic density only changes random traffic
                raise ValueError(
                    f"sweep traffic_densities {list(self.traffic_densities)} name run {run_id} "
                    "twice: make them differ in their first six digits"
                )
            out.append((run_id, study, situation))
        return out


def load_sweep(path: str | Path) -> SweepConfig:
    """The [sweep] table of a TOML file; unknown keys are an error naming key and file."""
    return read_table(path, "sweep", SweepConfig)


def execute_point(
    run_id: str, study: StudyConfig, situation: str, recording: str | None = None
) -> list[dict]:
    """The rows of one run, and its Rerun recording at `recording` (a path) if given; a plain
    function, so that processes and Ray tasks can run it."""
    import torch

    from completion import Completer
    from experiments.recording import Recorder
    from experiments.study import run_situation

    torch.set_num_threads(1)
    completer = Completer.from_pretrained(study.weights)
    if recording is None:
        return run_situation(study, situation, completer, run_id=run_id)
    with written_whole(Path(recording), suffix=".rrd") as tmp:  # a killed run leaves no cut recording
        recorder = Recorder(tmp)
        try:
            rows = run_situation(study, situation, completer, recorder, run_id=run_id)
            recorder.results(rows)
        finally:
            recorder.close()
    return rows


def recording_path(out: Path, run_id: str) -> Path:
    """Where a recorded sweep keeps the recording of run `run_id`."""
    return Path(out) / "recordings" / f"{run_id}.rrd"


def _level(occlusion: float, edges: tuple[float, ...]) -> str:
    for lo, hi in itertools.pairwise(edges):
        if occlusion <= hi:
            return f"{lo:g}-{hi:g}"
    return f">{edges[-1]:g}"


def _part(out: Path, run_id: str) -> Path:
    return out / "parts" / f"{run_id}.parquet"


def _finish(out: Path, config: SweepConfig, run_id: str, rows: list[dict]) -> None:
    for row in rows:
        row["occlusion_level"] = _level(row["occlusion"], config.occlusion_levels)
    write_table(rows, _part(out, run_id))
    _rebuild(out, config)


def _rebuild(out: Path, config: SweepConfig) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    tables = [pq.read_table(_part(out, r)) for r, _, _ in config.points() if _part(out, r).exists()]
    if tables:
        with written_whole(out / "results.parquet") as tmp:
            pq.write_table(pa.concat_tables(tables, promote_options="default"), tmp)


def run_sweep(
    config: SweepConfig,
    out: str | Path,
    *,
    executor: str = "local",
    address: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> int:
    """Runs (or finishes) the sweep in folder `out`; returns how many runs it executed now."""
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; choose from {EXECUTORS}")
    out = Path(out).resolve()  # Ray's workers start in another folder
    if config.weights is not None:  # every run loads them: a bad file is named before any work
        from completion.weights import load_weights

        load_weights(Path(config.weights))
    made = not out.exists()
    try:
        return _sweep_into(config, out, executor, address, progress)
    except BaseException:
        # a sweep that failed before finishing any run leaves nothing to block the fixed rerun
        if made and not any((out / "parts").glob("*.parquet")):
            shutil.rmtree(out, ignore_errors=True)
        raise


def _sweep_into(
    config: SweepConfig, out: Path, executor: str, address: str | None, progress: Callable[[int], None] | None
) -> int:
    (out / "parts").mkdir(parents=True, exist_ok=True)
    manifest = out / "sweep.json"
    mine = json.loads(json.dumps(asdict(config)))  # as the manifest holds it: tuples become lists
    if manifest.exists():
        # a setting added since that sweep started is as it was then: its default
        defaults = {f.name: getattr(SweepConfig, f.name, None) for f in fields(SweepConfig)}
        try:
            stored = read_json(manifest)
            if not (isinstance(stored, dict) and isinstance(stored.get("config"), dict)):
                raise ValueError("no config object in it")
        except ValueError as error:
            raise ValueError(f"{manifest}: not a readable sweep manifest ({error})") from None
        stored = stored["config"]
        theirs = {**json.loads(json.dumps(defaults)), **stored}
        if mine != theirs:
            differ = sorted(k for k in mine if mine[k] != theirs.get(k))
            raise ValueError(f"{out} holds another sweep (its {', '.join(differ)} differ)")
    write_json({"config": mine}, manifest)
    for stale in [*(out / "parts").glob(".*"), *(out / "recordings").glob(".*")]:  # a killed run's
        stale.unlink(missing_ok=True)
    todo = [p for p in config.points() if not _part(out, p[0]).exists()]
    if progress:
        progress(len(config.points()) - len(todo))
    if not todo:
        _rebuild(out, config)
        return 0
    if config.record:
        recording_path(out, "x").parent.mkdir(exist_ok=True)
    jobs = [(p[0], (*p, str(recording_path(out, p[0])) if config.record else None)) for p in todo]
    for run, rows in completed(
        execute_point, jobs, workers=config.workers, executor=executor, address=address
    ):
        _finish(out, config, run, rows)
        if progress:
            progress(1)
    return len(todo)


def same_results(a, b) -> bool:
    """Whether two sweeps' result tables agree in every column but the timings."""
    keep = [c for c in a.columns if c not in TIMING_COLUMNS]
    return list(a.columns) == list(b.columns) and a[keep].equals(b[keep])
