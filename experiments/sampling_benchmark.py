"""`occbench bench sampling`: the paper's two-stage downsampling, timed side by side.

Every method reduces a cloud of n points to 1024 and then those to 512 (PF-Net's input
scales). Methods run alternately in one process pinned to one core, so that the machine's
noise hits them alike; each time is the median of ``repeats`` runs after a warm-up, and a
method faster than WARM_BELOW_MS is run once untimed right before each timed run. Quality
is measured on the same outputs: the coverage radius (largest distance from an input point to
its nearest sample) and the Chamfer distance to the input, both as ratios to exact IFPS.

With ``clouds`` > 1 the timed runs go round that many clouds of the shape and size (seeds
seed, seed + 1, ...), each method's untimed run on the cloud before the timed one, as a
pipeline samples a new vehicle each call: a branch predictor that has learnt one cloud's
passes (the same cloud called back to back) makes Cell-IFPS up to 1.8x faster than it is on
the next vehicle. Quality is still judged on the first cloud (seed).
"""

from __future__ import annotations

import json
import os
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree

from completion.sampling import (
    CELL_IFPS_PHASES,
    cell_ifps,
    cell_ifps_details,
    cell_ifps_stages,
    fps_kernel,
    ifps,
    ifps_reference,
)
from experiments.benchmark_clouds import SHAPES, SIZES
from experiments.pinning import one_core
from experiments.provenance import package_versions
from storage.atomic import written_whole

STAGES = (1024, 512)
PROFILE_CLOUDS = 8  # the clouds phase_profile goes round, as a pipeline meets new vehicles

# A method this fast runs once untimed before each timed run: otherwise the method before it
# in the rotation has left the caches full of its own data (after 0.15 s of PF-Net's loop a
# 0.3 ms call takes twice as long), which a pipeline that samples a frame's vehicles one after
# another never sees. Slower methods amortise that themselves.
WARM_BELOW_MS = 20.0

# A method is prepared once per cloud (work that is not sampling: wrapping the array for a
# library, choosing Open3D's voxel sizes) and then timed as a call with no arguments that
# returns the samples of each stage: ((1024, 3), (512, 3)).
Stages = tuple[np.ndarray, np.ndarray]
Method = Callable[[np.ndarray], Callable[[], Stages]]


def _by_indices(sample: Callable[[np.ndarray, int], np.ndarray]) -> Method:
    def prepare(points: np.ndarray) -> Callable[[], Stages]:
        def run() -> Stages:
            # np.take gathers 1024 rows in about 4 us, indexing (points[indices]) in 16: the
            # gather between the stages is the harness's, the same for every method
            first = np.take(points, sample(points, STAGES[0]), axis=0)
            return first, np.take(first, sample(first, STAGES[1]), axis=0)

        return run

    return prepare


def _cell_ifps(points: np.ndarray) -> Callable[[], Stages]:
    def run() -> Stages:  # both stages in one call, as a user of the pyramid calls it
        first, second = cell_ifps_stages(points, STAGES)
        return np.take(points, first, axis=0), np.take(points, second, axis=0)

    return run


def _ifps_reference(points: np.ndarray) -> Callable[[], Stages]:
    xyz = torch.from_numpy(points)

    def run() -> Stages:  # PF-Net's flags: RAN=True for the first scale, False for the second
        first = xyz[torch.from_numpy(ifps_reference(xyz, STAGES[0]))]
        second = first[torch.from_numpy(ifps_reference(first, STAGES[1], ran=False))]
        return first.numpy(), second.numpy()

    return run


def available_methods() -> dict[str, Method]:
    """Our samplers always; fpsample and Open3D where installed (the `bench` extra)."""
    methods: dict[str, Method] = {
        "cell_ifps": _cell_ifps,
        "ifps": _by_indices(lambda p, k: ifps(p, k, start=0)),
        "ifps_reference": _ifps_reference,
    }
    try:
        import fpsample
    except ImportError:
        pass
    else:
        methods["fpsample_bucket"] = _by_indices(lambda p, k: fpsample.bucket_fps_kdline_sampling(p, k, h=5))
        methods["fpsample_plain"] = _by_indices(lambda p, k: fpsample.fps_sampling(p, k))
    try:
        import open3d as o3d
    except (ImportError, OSError):  # OSError: the wheel's shared libraries are missing
        pass
    else:
        methods["open3d_fps"] = _open3d_fps(o3d)
        methods["open3d_voxel"] = _open3d_voxel(o3d)
    return methods


def _open3d_fps(o3d) -> Method:
    def prepare(points: np.ndarray) -> Callable[[], Stages]:
        def run() -> Stages:
            cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
            first = cloud.farthest_point_down_sample(STAGES[0])
            second = first.farthest_point_down_sample(STAGES[1])
            return np.asarray(first.points), np.asarray(second.points)

        return run

    return prepare


def _open3d_voxel(o3d) -> Method:
    """Open3D's voxel grid, with voxel sizes found beforehand to land near each stage's count."""

    def voxel_size_for(cloud, n: int) -> float:
        lo, hi = 1e-4, 10.0
        for _ in range(40):  # geometric bisection on the count
            mid = (lo * hi) ** 0.5
            lo, hi = (mid, hi) if len(cloud.voxel_down_sample(mid).points) > n else (lo, mid)
        return hi

    def prepare(points: np.ndarray) -> Callable[[], Stages]:
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        size1 = voxel_size_for(cloud, STAGES[0])
        size2 = voxel_size_for(cloud.voxel_down_sample(size1), STAGES[1])

        def run() -> Stages:
            first = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points)).voxel_down_sample(size1)
            second = first.voxel_down_sample(size2)
            return np.asarray(first.points), np.asarray(second.points)

        return run

    return prepare


@dataclass(frozen=True)
class Quality:
    """How well samples stand for the input, in metres (squared metres for Chamfer)."""

    coverage: float  # largest distance from an input point to its nearest sample
    chamfer: float  # mean squared NN distance input->samples plus samples->input


def quality(points: np.ndarray, samples: np.ndarray) -> Quality:
    """Coverage radius and Chamfer distance of ``samples`` (m, 3) for ``points`` (n, 3)."""
    to_samples, _ = cKDTree(samples).query(points)
    to_points, _ = cKDTree(points).query(samples)
    return Quality(float(to_samples.max()), float(np.mean(to_samples**2) + np.mean(to_points**2)))


@dataclass(frozen=True)
class Row:
    """One method on one cloud: its median time and its quality relative to exact IFPS."""

    shape: str
    n: int
    method: str
    median_ms: float
    runs: int
    counts: tuple[int, int]  # samples at each stage (exact methods: 1024 and 512)
    coverage_ratio: tuple[float, float]  # per stage, to exact IFPS
    chamfer_ratio: tuple[float, float]
    speedup_of_cell_ifps: float = 0.0  # this method's time / cell_ifps's time


@dataclass(frozen=True)
class Target:
    description: str
    measured: str
    met: bool


@dataclass(frozen=True)
class BatchThroughput:
    """A frame's vehicles through one batch call of both stages (n -> 1024 -> 512), on 1 and 2 threads.

    per_second: vehicles a second on each thread count (median of the timed frames).
    """

    vehicles: int
    points: int
    threads: tuple[int, ...]
    per_second: tuple[float, ...]
    runs: int

    @property
    def scaling(self) -> float:
        return self.per_second[-1] / self.per_second[0]


@dataclass(frozen=True)
class PhaseRow:
    """Where one stage of cell_ifps spends its time on one shape and size: the median of each
    phase (completion.sampling.CELL_IFPS_PHASES) and of the whole call as Python sees it (the
    checks, the binding and the result's conversion on top of the phases), microseconds."""

    shape: str
    n: int
    stage: int  # 0: n -> 1024, 1: 1024 -> 512
    clouds: int  # the clouds the calls went round
    phases_us: dict[str, float]
    call_us: float
    runs: int


@dataclass(frozen=True)
class Report:
    rows: list[Row]
    targets: list[Target]
    environment: dict[str, str] = field(default_factory=dict)
    batch: BatchThroughput | None = None
    phases: list[PhaseRow] = field(default_factory=list)


def _check_arguments(sizes, shapes, methods, repeats, clouds, batch_vehicles, table) -> list[str]:
    """The methods to run; ValueError naming whatever cannot work."""
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    if clouds < 1:
        raise ValueError(f"clouds must be at least 1, got {clouds}")
    if batch_vehicles < 0 or batch_vehicles == 1:
        raise ValueError(f"batch_vehicles must be 0 (no batch) or at least 2, got {batch_vehicles}")
    unknown_shapes = set(shapes) - set(SHAPES)
    if unknown_shapes:
        raise ValueError(f"unknown shape(s) {sorted(unknown_shapes)}; choose from {sorted(SHAPES)}")
    for n in sizes:
        if n < STAGES[0]:
            raise ValueError(f"every size must be at least {STAGES[0]} points, got {n}")
    chosen = list(table) if methods is None else list(methods)
    missing = [m for m in chosen if m not in table]
    if missing:
        raise ValueError(f"method(s) {missing} are not available here; available: {sorted(table)}")
    if "cell_ifps" not in chosen or "ifps" not in chosen:
        raise ValueError("the benchmark needs 'cell_ifps' (the ratios' base) and 'ifps' (the quality base)")
    return chosen


def _time_alternately(
    runners: dict[str, list[Callable[[], Stages]]], warmup: int, repeats: int
) -> tuple[dict[str, list[float]], dict[str, Stages]]:
    """Each method's timed runs (ms) and its last output on the first cloud, the methods taking
    turns. runners: per method, one runner per cloud; run r is timed on cloud r % clouds."""
    times: dict[str, list[float]] = {m: [] for m in runners}
    outputs: dict[str, Stages] = {}
    for run in range(warmup + repeats):
        for m, per_cloud in runners.items():
            at = run % len(per_cloud)
            if not times[m] or times[m][-1] < WARM_BELOW_MS:
                # untimed: its own data in cache, not the last method's; on the cloud before,
                # so that nothing it learnt of the timed cloud is left over
                per_cloud[at - 1]()
            start = time.perf_counter()
            out = per_cloud[at]()
            elapsed = time.perf_counter() - start
            if at == 0:
                outputs[m] = out
            if run >= warmup:
                times[m].append(elapsed * 1e3)
    return times, outputs


def _rows(shape: str, points: np.ndarray, times: dict, outputs: dict, repeats: int) -> list[Row]:
    """One row per method: its median time and its outputs' quality as ratios to exact IFPS."""
    exact = [quality(points, s) for s in outputs["ifps"]]
    base_ms = statistics.median(times["cell_ifps"])
    rows = []
    for m, out in outputs.items():
        q = [quality(points, s) for s in out]
        median = statistics.median(times[m])
        rows.append(
            Row(
                shape=shape,
                n=len(points),
                method=m,
                median_ms=median,
                runs=repeats,
                counts=(len(out[0]), len(out[1])),
                coverage_ratio=tuple(a.coverage / b.coverage for a, b in zip(q, exact, strict=True)),
                chamfer_ratio=tuple(a.chamfer / b.chamfer for a, b in zip(q, exact, strict=True)),
                speedup_of_cell_ifps=median / base_ms,
            )
        )
    return rows


def run_sampling_benchmark(
    *,
    sizes: Sequence[int] = SIZES,
    shapes: Sequence[str] = ("car_scan", "box_surface"),
    methods: Sequence[str] | None = None,
    repeats: int = 21,
    warmup: int = 2,
    seed: int = 0,
    clouds: int = 1,
    batch_vehicles: int = 0,
    phases: bool = False,
    progress: Callable[[str], None] | None = None,
) -> Report:
    """Times every method on every (shape, n) and scores its output; see the module docstring.
    clouds: how many clouds (seeds seed, seed + 1, ...) the timed runs go round.
    With batch_vehicles, also times a frame of that many 10048-point vehicles through the
    batch call on 1 and 2 threads (run_batch_benchmark). With phases, then profiles cell_ifps
    on every (shape, n) going round PROFILE_CLOUDS clouds and on one (phase_profile)."""
    table = available_methods()
    chosen = _check_arguments(sizes, shapes, methods, repeats, clouds, batch_vehicles, table)
    rows: list[Row] = []
    with one_core() as pinned:
        for shape in shapes:
            for n in sizes:
                each = [SHAPES[shape](n, seed=seed + c) for c in range(clouds)]
                if progress:
                    progress(f"{shape} n={n}")
                runners = {m: [table[m](points) for points in each] for m in chosen}
                times, outputs = _time_alternately(runners, warmup, repeats)
                rows += _rows(shape, each[0], times, outputs, repeats)
    environment = {
        "clouds": f"seed {seed}"
        if clouds == 1
        else f"seeds {seed}-{seed + clouds - 1} in turn (quality on seed {seed})",
        "cores": pinned,
        # read when the OpenMP runtimes load: `occbench bench sampling` sets PASSIVE first
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY", "unset"),
        "fps_kernel": fps_kernel(),
        **package_versions(("occbench", "numpy", "torch", "fpsample", "open3d")),
    }
    batch = None
    if batch_vehicles:
        if progress:
            progress(f"a frame of {batch_vehicles} vehicles on 1 and 2 threads")
        batch = run_batch_benchmark(vehicles=batch_vehicles, repeats=repeats)
        if batch is None:
            environment["batch"] = "not run: this process may use fewer than 2 cores"
    profile: list[PhaseRow] = []
    if phases:
        for shape in shapes:
            for n in sizes:
                if progress:
                    progress(f"cell_ifps's phases on {shape} n={n}")
                for count in (PROFILE_CLOUDS, 1):
                    profile += phase_profile(shape, n, clouds=count, repeats=repeats, seed=seed)
    return Report(rows, check_targets(rows, batch), environment, batch, profile)


def phase_profile(shape: str, n: int, *, clouds: int = 8, repeats: int = 21, seed: int = 0) -> list[PhaseRow]:
    """cell_ifps's phases on both stages (n -> 1024, then the first stage's 1024 points ->
    512), each the median of `repeats` calls going round `clouds` clouds of the shape (seeds
    seed, seed + 1, ...), each call right after an untimed one on the cloud before it, as the
    benchmark's timed runs; clouds=1 calls one cloud again and again, so that the branch
    predictors learn it (what that is worth is the difference). One pinned core."""
    if repeats < 1 or clouds < 1:
        raise ValueError(f"the profile needs at least 1 repeat and 1 cloud, got {repeats} and {clouds}")
    firsts = [SHAPES[shape](n, seed=seed + c) for c in range(clouds)]
    inputs = [firsts, [points[cell_ifps(points, STAGES[0])] for points in firsts]]
    rows = []
    with one_core():
        for stage, (clouds_in, k) in enumerate(zip(inputs, STAGES, strict=True)):
            phases: dict[str, list[float]] = {name: [] for name in CELL_IFPS_PHASES}
            calls: list[float] = []
            for run in range(1 + repeats):  # the first round untimed
                at = run % clouds
                cell_ifps_details(clouds_in[at - 1], k)
                start = time.perf_counter()
                details = cell_ifps_details(clouds_in[at], k)
                elapsed = time.perf_counter() - start
                if run:
                    calls.append(elapsed * 1e6)
                    for name, us in details.phases_us.items():
                        phases[name].append(us)
            medians = {name: statistics.median(v) for name, v in phases.items()}
            rows.append(PhaseRow(shape, n, stage, clouds, medians, statistics.median(calls), repeats))
    return rows


def run_batch_benchmark(
    *, vehicles: int = 30, points: int = 10048, repeats: int = 11
) -> BatchThroughput | None:
    """Times a frame of ``vehicles`` car scans through cell_ifps_stages's batch call on one thread and
    on two (alternating, each on its own two cores' worth of affinity); None on a machine with
    fewer than two cores for this process."""
    if vehicles < 2 or repeats < 1:
        raise ValueError(f"the batch needs at least 2 vehicles and 1 repeat, got {vehicles} and {repeats}")
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if len(cores) < 2:
        return None
    rng = np.random.default_rng(0)
    frame = [  # vehicles seen from around the ego, as in a frame of traffic
        SHAPES["car_scan"](points, seed=i, sensor=(*rng.uniform([-15, -10], [15, 10]), 1.73))
        for i in range(vehicles)
    ]

    def through(threads: int) -> None:
        cell_ifps_stages(frame, STAGES, threads=threads)

    affinity = os.sched_getaffinity(0)
    os.sched_setaffinity(0, set(cores[:2]))
    try:
        times: dict[int, list[float]] = {1: [], 2: []}
        for run in range(1 + repeats):
            for threads in times:
                through(threads)  # untimed, as for the single clouds
                start = time.perf_counter()
                through(threads)
                if run:
                    times[threads].append(time.perf_counter() - start)
    finally:
        os.sched_setaffinity(0, affinity)
    per_second = tuple(vehicles / statistics.median(times[t]) for t in times)
    return BatchThroughput(vehicles, points, tuple(times), per_second, repeats)


def check_targets(rows: Sequence[Row], batch: BatchThroughput | None = None) -> list[Target]:
    """The issue's targets, judged on the rows of one run."""
    by = {(r.shape, r.n, r.method): r for r in rows}
    targets: list[Target] = []
    shapes = sorted({r.shape for r in rows})
    sizes = sorted({r.n for r in rows})

    def speed(shape: str, n: int, other: str, factor: float, subject: str = "cell_ifps") -> None:
        a, b = by.get((shape, n, subject)), by.get((shape, n, other))
        if a is None or b is None:
            return
        ratio = b.median_ms / a.median_ms
        targets.append(
            Target(
                f"{shape} n={n}: {subject} >= {factor:g}x faster than {other}",
                f"{ratio:.1f}x ({a.median_ms:.3f} ms vs {b.median_ms:.3f} ms)",
                ratio >= factor,
            )
        )

    for shape in shapes:
        speed(shape, 10048, "fpsample_bucket", 10)
        speed(shape, 10048, "ifps_reference", 500)
        speed(shape, 100000, "fpsample_bucket", 10)
        for n in sizes:
            speed(shape, n, "fpsample_plain", 2, subject="ifps")
            row = by.get((shape, n, "cell_ifps"))
            if row is not None:  # judged on n -> 1024; see the README on the second stage
                cov, cd = row.coverage_ratio[0], row.chamfer_ratio[0]
                targets.append(
                    Target(
                        f"{shape} n={n}: cell_ifps coverage <= 1.10x and Chamfer <= 1.05x of IFPS",
                        f"coverage {cov:.3f}x, Chamfer {cd:.3f}x (n -> 1024)",
                        cov <= 1.10 and cd <= 1.05,
                    )
                )
    if batch is not None:
        targets.append(
            Target(
                f"a frame of {batch.vehicles} vehicles: 2 threads >= 1.7x the throughput of 1",
                f"{batch.scaling:.2f}x ({batch.per_second[0]:.0f} and {batch.per_second[-1]:.0f} vehicles/s)",
                batch.scaling >= 1.7,
            )
        )
    return targets


def format_report(report: Report) -> str:
    """The report as plain-text tables, one per (shape, n), then the targets."""
    lines = [
        "Two-stage downsampling n -> 1024 -> 512, one core, median of "
        f"{report.rows[0].runs if report.rows else 0} runs; "
        "quality ratios are to exact IFPS (stage 1024 / stage 512).",
        "environment: " + ", ".join(f"{k} {v}" for k, v in report.environment.items()),
    ]
    header = f"{'method':<16}{'ms':>10}{'x cell_ifps':>13}{'counts':>12}{'coverage':>16}{'chamfer':>16}"
    for key in dict.fromkeys((r.shape, r.n) for r in report.rows):
        lines += ["", f"{key[0]}, n = {key[1]}", header]
        for r in (r for r in report.rows if (r.shape, r.n) == key):
            lines.append(
                f"{r.method:<16}{r.median_ms:>10.3f}{r.speedup_of_cell_ifps:>12.1f}x"
                f"{f'{r.counts[0]}/{r.counts[1]}':>12}"
                f"{f'{r.coverage_ratio[0]:.3f}/{r.coverage_ratio[1]:.3f}':>16}"
                f"{f'{r.chamfer_ratio[0]:.3f}/{r.chamfer_ratio[1]:.3f}':>16}"
            )
    if report.batch is not None:
        b = report.batch
        rates = ", ".join(
            f"{t} thread{'s' * (t > 1)} {v:.0f}" for t, v in zip(b.threads, b.per_second, strict=True)
        )
        lines += [
            "",
            f"a frame of {b.vehicles} vehicles of {b.points} points, one batch call of both stages, "
            f"vehicles/s: {rates} ({b.scaling:.2f}x)",
        ]
    if report.phases:
        names = CELL_IFPS_PHASES
        lines += [
            "",
            "where cell_ifps's time goes, us (median per phase; 'call' as Python times it):",
            f"{'cloud':<22}{'stage':>12}" + "".join(f"{name:>17}" for name in names) + f"{'call':>10}",
        ]
        for p in report.phases:
            stage = f"{p.n if p.stage == 0 else STAGES[0]} -> {STAGES[p.stage]}"
            cloud = f"{p.shape} x{p.clouds}"
            lines.append(
                f"{cloud:<22}{stage:>12}"
                + "".join(f"{p.phases_us[name]:>17.1f}" for name in names)
                + f"{p.call_us:>10.1f}"
            )
    lines += ["", "targets:"]
    for t in report.targets:
        lines.append(f"  [{'met' if t.met else 'MISSED'}] {t.description}: {t.measured}")
    return "\n".join(lines)


def write_json(report: Report, path: Path) -> None:
    """Writes the report as JSON (rows, targets, environment); the file appears whole or not at all."""
    with written_whole(path) as tmp:
        tmp.write_text(json.dumps(asdict(report), indent=2))
