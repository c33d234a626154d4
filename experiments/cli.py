"""The `occbench` console script: argparse subcommands over the Python API."""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path


def _error(message: object) -> int:
    """Reports a user's mistake (bad input, a missing folder) on stderr; the exit status 2."""
    print(f"occbench: error: {message}", file=sys.stderr)
    return 2


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _default(config_class, name: str):
    """A setting's default, read from the dataclass that holds it, so that the command line
    and the Python API cannot disagree."""
    return next(f.default for f in dataclasses.fields(config_class) if f.name == name)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a finite positive number, got {value}")
    return value


def _bench_sampling(args: argparse.Namespace) -> int:
    # Before torch and Open3D load their OpenMP runtimes: their idle worker threads then sleep
    # instead of spinning on the core the methods are timed on (spinning, they made every
    # method 30-75% slower here, and by different amounts).
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    from experiments import sampling_benchmark as bench

    if args.json is not None and not args.json.parent.is_dir():
        return _error(f"the folder for --json does not exist: {args.json.parent}")
    try:
        report = bench.run_sampling_benchmark(
            sizes=args.sizes,
            shapes=args.shapes,
            methods=args.methods,
            repeats=args.repeats,
            seed=args.seed,
            clouds=args.clouds,
            batch_vehicles=args.batch,
            progress=lambda what: print(f"timing {what} ...", file=sys.stderr, flush=True),
        )
    except ValueError as error:
        return _error(error)
    print(bench.format_report(report))
    if args.json is not None:
        bench.write_json(report, args.json)
        print(f"wrote {args.json}")
    return 0


def _register_bench_sampling(benches) -> None:
    from experiments.benchmark_clouds import SHAPES, SIZES

    sampling = benches.add_parser(
        "sampling",
        help="time the paper's n -> 1024 -> 512 downsampling for every sampler",
        description="Times cell_ifps, ifps, PF-Net's own IFPS and, where installed, fpsample and "
        "Open3D on LiDAR-like car scans and box surfaces, on one core, alternating the methods.",
    )
    sampling.add_argument("--sizes", type=_positive_int, nargs="+", default=list(SIZES), help="cloud sizes n")
    sampling.add_argument("--shapes", nargs="+", default=["car_scan", "box_surface"], choices=sorted(SHAPES))
    sampling.add_argument(
        "--methods", nargs="+", default=None, help="methods to run (default: all available)"
    )
    sampling.add_argument("--repeats", type=_positive_int, default=21, help="timed runs per method (median)")
    sampling.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the generated clouds (the scan's rings and the box's points move with it, "
        "and so do the size search's passes and the quality ratios)",
    )
    sampling.add_argument(
        "--clouds",
        type=_positive_int,
        default=1,
        help="time each method round this many clouds (seeds seed, seed+1, ...), a new one each "
        "call as a pipeline sees them, instead of the seed's cloud again and again",
    )
    sampling.add_argument(
        "--batch",
        type=int,
        default=30,
        help="vehicles in the frame timed through the batch call on 1 and 2 threads (0: none)",
    )
    sampling.add_argument("--json", type=Path, default=None, help="also write the figures to this JSON file")
    sampling.set_defaults(handler=_bench_sampling)


def _bench_lidar(args: argparse.Namespace) -> int:
    from experiments import lidar_benchmark as bench

    try:
        rows = bench.run_lidar_benchmark(
            sensor_name=args.sensor,
            casters=args.casters,
            repeats=args.repeats,
            progress=lambda what: print(f"timing {what} ...", file=sys.stderr, flush=True),
        )
    except (ValueError, ImportError) as error:
        return _error(error)
    print(bench.format_report(rows, args.sensor))
    return 0


def _register_bench_lidar(benches) -> None:
    from lidar.casters import CASTERS
    from lidar.sensors import PRESETS

    lidar = benches.add_parser(
        "lidar",
        help="time scanning a frame's targets against a whole revolution",
        description="Casts one frame of each situation twice, alternately: every ray of one "
        "revolution, and only the rays that point at a target; checks the targets' returns agree.",
    )
    lidar.add_argument("--sensor", choices=sorted(PRESETS), default="hdl64")
    lidar.add_argument(
        "--casters",
        nargs="+",
        choices=CASTERS,
        default=None,
        help="ray casters to time (default: all installed)",
    )
    lidar.add_argument("--repeats", type=_positive_int, default=7, help="timed runs per scan (median)")
    lidar.set_defaults(handler=_bench_lidar)


def _bench_completion(args: argparse.Namespace) -> int:
    from experiments import completion_benchmark as bench

    try:
        rows, real, lat = bench.run_completion_benchmark(
            weights=args.weights,
            count=args.count,
            sumo_count=args.sumo_count,
            densities=args.densities,
            repeats=args.repeats,
            real_densities=args.real_densities,
            real_per_mesh=bench.RealViews(
                args.real_per_mesh,
                args.real_first_view,
                args.real_heading_error,
                args.align,
                args.real_crop,
                args.real_strays,
                not args.real_ground_unknown,
            ),
            procedural_per_body=args.procedural_per_body,
            progress=lambda what: print(f"scoring {what} ...", file=sys.stderr, flush=True),
        )
    except ValueError as error:
        return _error(error)
    print(bench.format_report(rows, lat, real))
    return 0


def _register_bench_completion(benches) -> None:
    from lidar.targets import DENSITIES

    bench_completion = benches.add_parser(
        "completion",
        help="score PF-Net against the baselines and time it against PF-Net's own sampler",
        description="Completes held-out simulated vehicles and the sumo-data meshes at the five "
        "densities with every method, scores every real car mesh available (sumo-data, and "
        "trigger-rally-data where installed) in self-occluded and occluded views, and times one "
        "10048-point vehicle on one core.",
    )
    bench_completion.add_argument("--weights", type=Path, default=None, help="default: the shipped weights")
    bench_completion.add_argument(
        "--count", type=_positive_int, default=16, help="held-out vehicles per density"
    )
    bench_completion.add_argument(
        "--sumo-count", type=_positive_int, default=8, help="sumo-data scans per density"
    )
    bench_completion.add_argument("--densities", type=_positive_int, nargs="+", default=list(DENSITIES))
    bench_completion.add_argument("--repeats", type=_positive_int, default=15)
    bench_completion.add_argument(
        "--real-densities", type=_positive_int, nargs="+", default=[2048, 10048], help="of the real-car views"
    )
    bench_completion.add_argument(
        "--real-per-mesh", type=int, default=2, help="views per real mesh, view kind and density (0: none)"
    )
    bench_completion.add_argument(
        "--real-first-view",
        type=int,
        default=0,
        help="the first real-car view's index (the defaults' views, 0 and 1, are the ones the completion was "
        "developed on; later ones it never saw)",
    )
    bench_completion.add_argument(
        "--real-heading-error",
        type=float,
        default=0.0,
        metavar="DEG",
        help="show each real-car view in a frame turned this far off (alternately either way), as a "
        "detector's box gives it",
    )
    bench_completion.add_argument(
        "--align",
        action="store_true",
        help="complete the real-car views aligned to each partial's own footprint (completion.heading)",
    )
    bench_completion.add_argument(
        "--real-crop",
        type=float,
        default=None,
        metavar="M",
        help="give every method a box crop of each real-car view's scan, the car's true box widened by M "
        "metres (the road beside and under the car in it), instead of the car's own returns",
    )
    bench_completion.add_argument(
        "--real-strays",
        type=int,
        default=0,
        metavar="K",
        help="add K stray returns to each real-car view (points pushed 0.3-1.5 m on along their rays, as "
        "mixed pixels at a silhouette's edge)",
    )
    bench_completion.add_argument(
        "--real-ground-unknown",
        action="store_true",
        help="tell the default completion of the real-car views the sensor, the scan's other returns and "
        "its highest beam but not the ground's height: it takes the height the other returns show, as a "
        "caller with a raw scan and no ground gets it",
    )
    bench_completion.add_argument(
        "--procedural-per-body",
        type=int,
        default=1,
        help="held-out procedural cars per body type seen in the same views, the control group (0: none)",
    )
    bench_completion.set_defaults(handler=_bench_completion)


def _bench_shapes(args: argparse.Namespace) -> int:
    from experiments import shape_gap

    try:
        rows = shape_gap.shape_gaps(seeds=args.seeds, samples=args.samples)
    except (ValueError, RuntimeError) as error:
        return _error(error)
    print(shape_gap.format_gaps(rows))
    return 0


def _register_bench_shapes(benches) -> None:
    shapes = benches.add_parser(
        "shapes",
        help="Chamfer distance from each real car mesh to its best-fitting procedural car",
        description="Stretches every procedural candidate (each body type, seeds 0..SEEDS-1) to each real "
        "mesh's dimensions and prints the nearest one's Chamfer distance (cm^2).",
    )
    shapes.add_argument("--seeds", type=_positive_int, default=6, help="candidates per body type")
    shapes.add_argument("--samples", type=_positive_int, default=4096, help="surface points per mesh")
    shapes.set_defaults(handler=_bench_shapes)


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text}")
    return value


PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")  # what matplotlib writes from the name


def _scene(args: argparse.Namespace) -> int:
    from scene.generate import make_scenario
    from scene.plot import plot_top_view
    from scene.scenario_file import save_scenario

    for target in (args.out, args.plot):
        if target is not None and not target.parent.is_dir():
            return _error(f"cannot write {target}: its folder does not exist")
    if args.plot is not None and args.plot.suffix.lower() not in PLOT_SUFFIXES:
        return _error(f"--plot {args.plot}: name a picture file ending in one of {', '.join(PLOT_SUFFIXES)}")
    try:
        scenario = make_scenario(args.backend, args.situation, seed=args.seed, duration=args.duration)
    except ValueError as error:
        return _error(error)
    first = scenario.frames[0]
    print(
        f"{scenario.backend} {args.situation} seed {scenario.seed}: {len(scenario.frames)} frames, "
        f"{scenario.frames[-1].time:.2f} s"
    )
    for a in first.actors:
        print(
            f"  {a.id:<14} {a.kind:<4} x {a.x:8.2f} m  y {a.y:6.2f} m  yaw {a.yaw:+.3f} rad  "
            f"{a.length:.2f} x {a.width:.2f} x {a.height:.2f} m  {a.speed:5.2f} m/s  {a.mesh_id}"
        )
    try:
        if args.out is not None:
            print(f"wrote {save_scenario(scenario, args.out)}")
        if args.plot is not None:
            print(f"wrote {plot_top_view(scenario, args.plot)}")
    except OSError as error:
        return _error(f"cannot write the output: {error}")
    return 0


def _register_scene(commands) -> None:
    from scene.generate import BACKENDS
    from scene.situations import SITUATIONS

    scene = commands.add_parser(
        "scene",
        help="make a two-way road scenario (SUMO or highway-env) and save it as JSON",
        description="Simulates one of the paper's situations, or random traffic, and prints every "
        "actor of the first frame.",
    )
    scene.add_argument("--backend", choices=BACKENDS, default="sumo")
    scene.add_argument("--situation", choices=[*SITUATIONS, "random"], default="following")
    scene.add_argument("--seed", type=int, default=0)
    scene.add_argument("--duration", type=_non_negative_float, default=10.0, help="seconds to simulate")
    scene.add_argument("--out", type=Path, default=None, help="write the scenario JSON here")
    scene.add_argument("--plot", type=Path, default=None, help="draw the top view to this PNG")
    scene.set_defaults(handler=_scene)


def _vehicles(args: argparse.Namespace) -> int:
    from scene.vehicles import export_vehicles

    try:
        files = export_vehicles(args.out, args.count, args.seed)
    except ValueError as error:
        return _error(error)
    for path in files:
        print(f"wrote {path}")
    return 0


def _register_vehicles(commands) -> None:
    vehicles = commands.add_parser(
        "vehicles", help="export generated vehicle meshes (PLY) and a contact sheet (PNG)"
    )
    vehicles.add_argument("--out", type=Path, required=True, help="an existing folder")
    vehicles.add_argument("--count", type=_positive_int, default=10)
    vehicles.add_argument("--seed", type=int, default=0)
    vehicles.set_defaults(handler=_vehicles)


def _scan(args: argparse.Namespace) -> int:
    from lidar.scan_file import save_arrays, scan_frame
    from scene.scenario_file import load_scenario

    if not args.out.parent.is_dir():
        return _error(f"cannot write {args.out}: its folder does not exist")
    try:
        arrays = scan_frame(
            load_scenario(args.scene),
            args.frame,
            args.sensor,
            args.density,
            seed=args.seed,
            caster=args.caster,
            targets=args.targets,
            max_distance=args.max_distance,
        )
    except (ValueError, ImportError) as error:
        return _error(error)
    for vid in arrays["targets"]:
        print(f"  {vid:<14} {args.density} points, occlusion {float(arrays[f'{vid}/occlusion']):.2f}")
    for vid, reason in zip(arrays["skipped"], arrays["skipped_reason"], strict=True):
        print(f"  {vid:<14} skipped: {reason}")
    try:
        print(f"wrote {save_arrays(arrays, args.out)}")
    except OSError as error:
        return _error(f"cannot write the output: {error}")
    return 0


def _register_scan(commands) -> None:
    from lidar.casters import CASTERS
    from lidar.sensors import PRESETS

    scan = commands.add_parser(
        "scan", help="scan a scenario frame and write every target's partial cloud and ground truth"
    )
    scan.add_argument("--scene", type=Path, required=True, help="a scenario JSON (occbench scene --out)")
    scan.add_argument("--frame", type=int, default=0)
    scan.add_argument("--sensor", choices=sorted(PRESETS), default="hdl64")
    scan.add_argument("--density", type=_positive_int, default=2048, help="points per target")
    scan.add_argument("--seed", type=int, default=0)
    scan.add_argument("--out", type=Path, required=True, help="the .npz to write")
    scan.add_argument("--caster", choices=CASTERS, default="pybullet", help="ray caster (embree: the extra)")
    scan.add_argument("--targets", nargs="+", default=None, help="car ids to scan (default: every other car)")
    scan.add_argument(
        "--max-distance",
        type=_non_negative_float,
        default=120.0,
        help="metres: farther cars are skipped (default 120, the HDL-64E's range)",
    )
    scan.set_defaults(handler=_scan)


def _dataset(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from lidar.dataset import DatasetConfig, make_dataset

    try:
        config = DatasetConfig(
            samples=args.samples,
            seed=args.seed,
            shard_size=args.shard_size,
            points=args.points,
            vehicles=args.vehicles,
            caster=args.caster,
        )
        start = time.perf_counter()
        # delay: a run refused at its start (too large for the disk) prints its one line, no bar
        with tqdm(total=args.samples, unit="sample", desc="dataset", file=sys.stderr, delay=1.0) as bar:
            made = make_dataset(
                config,
                args.out,
                workers=args.workers,
                executor=args.executor,
                address=args.address,
                progress=bar.update,
            )
        seconds = time.perf_counter() - start
    except (ValueError, ImportError) as error:
        return _error(error)
    except OSError as error:
        return _error(f"cannot write the dataset: {error}")
    print(
        f"{args.out}: {args.samples} samples in {config.shards} shards; made {made} of them now "
        f"in {seconds:.1f} s ({made / max(seconds, 1e-9):.1f} samples/s)"
    )
    return 0


def _register_dataset(commands) -> None:
    from lidar.casters import CASTERS
    from lidar.dataset import VEHICLE_SETS, DatasetConfig
    from lidar.executors import EXECUTORS

    dataset = commands.add_parser(
        "dataset",
        help="make training data: random vehicles scanned from random viewpoints",
        description="Writes shards of partial clouds with their missing-region and complete ground "
        "truth, in the vehicle frame, and a manifest. Run it again on the same folder to resume.",
    )
    dataset.add_argument("--samples", type=_positive_int, required=True)
    dataset.add_argument("--out", type=Path, required=True, help="the dataset folder (made if missing)")
    dataset.add_argument("--seed", type=int, default=_default(DatasetConfig, "seed"))
    dataset.add_argument(
        "--shard-size",
        type=_positive_int,
        default=_default(DatasetConfig, "shard_size"),
        help="samples per shard",
    )
    dataset.add_argument(
        "--points",
        type=_positive_int,
        default=_default(DatasetConfig, "points"),
        help="partial points per sample",
    )
    dataset.add_argument(
        "--vehicles",
        choices=VEHICLE_SETS,
        default=_default(DatasetConfig, "vehicles"),
        help="generated cars, or the sumo-data meshes (a held-out set)",
    )
    dataset.add_argument("--caster", choices=CASTERS, default=_default(DatasetConfig, "caster"))
    dataset.add_argument("--workers", type=_positive_int, default=None, help="processes (default: cores)")
    dataset.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="local processes, or Ray tasks (pip install 'occbench[ray]'); the folder must be shared",
    )
    dataset.add_argument("--address", default=None, help="a Ray cluster's address (default: a local one)")
    dataset.set_defaults(handler=_dataset)


def _train(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from completion.train import TrainConfig, train

    if not args.out.parent.is_dir():
        return _error(f"cannot write {args.out}: its folder does not exist")
    try:
        config = TrainConfig(
            data=args.data,
            out=args.out,
            epochs=args.epochs,
            width=args.width,
            unit=args.unit,
            batch_size=args.batch_size,
            lr=args.lr,
            sampler=args.sampler,
            seed=args.seed,
            val_data=args.val_data,
            threads=args.threads,
            device=args.device,
            init=args.init,
            keep_epochs=args.keep_epochs,
            scan_weight=args.scan_weight,
            box_weight=args.box_weight,
            extent_weight=args.extent_weight,
            extent_short=args.extent_short,
            mirror_input=args.mirror_input,
            plane_weights=args.plane_weights,
            strays=args.strays,
            as_inferred=args.as_inferred,
        )
        summary = train(
            config,
            log=lambda text: tqdm.write(text, file=sys.stderr),
            progress=lambda items, what: tqdm(items, desc=what, unit="batch", file=sys.stderr, leave=False),
        )
    except ValueError as error:
        return _error(error)
    best = summary["best"]
    print(
        f"wrote {args.out}: best epoch {best['epoch']}, validation Pred->GT {best['pred_gt']:.5f}, "
        f"GT->Pred {best['gt_pred']:.5f} (normalised units)"
    )
    return 0


def _register_train(commands) -> None:
    from completion.inputs import SAMPLERS
    from completion.train_config import TrainConfig

    train = commands.add_parser(
        "train",
        help="train PF-Net on an occbench dataset and write safetensors weights",
        description="Trains the generator and discriminator (Chamfer + adversarial losses), scores "
        "the validation set every epoch, checkpoints beside --out and resumes from that checkpoint.",
    )
    train.add_argument("--data", type=Path, required=True, help="a folder made by occbench dataset")
    train.add_argument(
        "--val-data", type=Path, default=None, help="validation dataset (default: 5%% of --data)"
    )
    train.add_argument("--epochs", type=_positive_int, default=_default(TrainConfig, "epochs"))
    train.add_argument(
        "--width",
        type=float,
        default=_default(TrainConfig, "width"),
        help="channel multiplier (1.0: the authors')",
    )
    train.add_argument(
        "--unit",
        type=float,
        default=_default(TrainConfig, "unit"),
        help="metres per model unit (0: each partial scaled by its own radius, the paper's way)",
    )
    train.add_argument("--batch-size", type=_positive_int, default=_default(TrainConfig, "batch_size"))
    train.add_argument("--lr", type=float, default=_default(TrainConfig, "lr"))
    train.add_argument(
        "--scan-weight",
        type=float,
        default=_default(TrainConfig, "scan_weight"),
        help="weight of the scan-consistency loss (no point below the ground or where the "
        "partial's rays went through); 0: the paper's losses alone",
    )
    train.add_argument(
        "--box-weight",
        type=float,
        default=_default(TrainConfig, "box_weight"),
        help="weight of the box loss (no detail point outside the true vehicle's box); 0: none",
    )
    train.add_argument(
        "--extent-weight",
        type=float,
        default=_default(TrainConfig, "extent_weight"),
        help="weight of the extent loss (the ends of partial + prediction along x and y against "
        "the true vehicle's, either way); 0: none",
    )
    train.add_argument(
        "--extent-short",
        type=float,
        default=_default(TrainConfig, "extent_short"),
        help="how many times more the extent loss charges an end left short than one overshot "
        "(a footprint too small is the unsafe error)",
    )
    train.add_argument(
        "--mirror-input",
        action="store_true",
        help="the encoder sees the partial with its mirror image (needs --scan-weight 0)",
    )
    train.add_argument(
        "--plane-weights",
        type=Path,
        default=None,
        help="with --mirror-input: the weights whose prediction places the mirror planes "
        "(default: the shipped PF-Net)",
    )
    train.add_argument(
        "--strays",
        type=float,
        default=_default(TrainConfig, "strays"),
        help="the share of partials (0-1) given a few stray returns, mixed pixels and spray "
        "(completion.augment)",
    )
    train.add_argument(
        "--as-inferred",
        action="store_true",
        help="train on each partial as the completion gives it to the model: lone returns and the "
        "road's layer left out",
    )
    train.add_argument("--sampler", choices=SAMPLERS, default=_default(TrainConfig, "sampler"))
    train.add_argument("--seed", type=int, default=_default(TrainConfig, "seed"))
    train.add_argument("--threads", type=_positive_int, default=None, help="torch threads (default: cores)")
    train.add_argument("--device", default=None, help="cpu or cuda (default: cuda when present)")
    train.add_argument("--out", type=Path, required=True, help="the weights file (.safetensors)")
    train.add_argument(
        "--init",
        type=Path,
        default=None,
        help="start the generator from these weights (fine-tuning; same --width, any --unit)",
    )
    train.add_argument(
        "--keep-epochs",
        action="store_true",
        help="also write each epoch's weights (<out>.epochN.safetensors)",
    )
    train.set_defaults(handler=_train)


def _complete(args: argparse.Namespace) -> int:
    import numpy as np

    from completion import complete
    from completion.cloud_files import read_cloud, write_cloud
    from scene.pose import yaw_matrix

    if not args.out.parent.is_dir():
        return _error(f"cannot write {args.out}: its folder does not exist")
    if not np.isfinite(args.yaw):
        return _error(f"--yaw must be a finite angle in radians, got {args.yaw}")
    if args.top_elevation is not None and not abs(args.top_elevation) < 90:
        return _error(
            f"--top-elevation must be an angle between -90 and 90 degrees, got {args.top_elevation}"
        )
    try:
        points = read_cloud(args.input)
        turn = yaw_matrix(args.yaw)  # vehicle axes -> the file's
        sensor = args.sensor
        if sensor is None and args.input.suffix.lower() == ".bin":  # KITTI: the velodyne frame's origin
            sensor = [0.0, 0.0, 0.0]
        sensor = None if sensor is None else np.asarray(sensor, dtype=np.float64) @ turn
        if args.scan is not None and sensor is None:
            raise ValueError("--scan needs the sensor's position (--sensor X Y Z; a KITTI .bin's: 0 0 0)")
        scan = None if args.scan is None else read_cloud(args.scan) @ turn
        result = complete(
            points @ turn,
            method=args.method,
            sampler=args.sampler,
            weights=args.weights,
            sensor=sensor,
            ground=args.ground,
            scan=scan,
            top_elevation=None if args.top_elevation is None else np.radians(args.top_elevation),
            align=args.align,
        )
        completed = np.concatenate([points, result.missing @ turn.T])
        write_cloud(args.out, completed)
    except ValueError as error:
        return _error(error)
    except OSError as error:
        return _error(f"cannot write the output: {error}")
    counts = [(int(result.road.sum()), "the road's"), (int(result.strays.sum()), "stray returns")]
    left = " and ".join(f"{count} {what}" for count, what in counts if count)
    # the road's height shown by the scan: along the file's z, which the yaw leaves as it is
    # (+ 0.0: a road a hair below z = 0 reads 0.000, not -0.000)
    shown = (
        f"; the ground at z = {round(result.ground, 3) + 0.0:.3f} m, as the scan's road shows it"
        if args.ground is None and result.ground is not None
        else ""
    )
    print(
        f"{args.input}: {len(points)} points"
        f"{f' (of them {left}, left out of the completion)' if left else ''} + "
        f"{len(result.missing)} predicted ({args.method}"
        f"{', ' + result.sampler if result.sampler else ''}; t1 {result.t_sample_ms:.1f} ms, "
        f"t2 {result.t_generate_ms:.1f} ms){shown}\nwrote {args.out}"
    )
    return 0


def _blend(args: argparse.Namespace) -> int:
    from completion.weights import blend_weights

    if not args.out.parent.is_dir():
        return _error(f"cannot write {args.out}: its folder does not exist")
    try:
        blend_weights(args.first, args.second, args.share, args.out)
    except ValueError as error:
        return _error(error)
    print(f"wrote {args.out}: {1 - args.share:g} x {args.first} + {args.share:g} x {args.second}")
    return 0


def _register_blend(commands) -> None:
    blend = commands.add_parser(
        "blend",
        help="average two weights files of one config (a fine-tune and its start, say) into a third",
    )
    blend.add_argument("first", type=Path, help="weights file (its share: 1 - --share)")
    blend.add_argument("second", type=Path, help="weights file of the same config and sampler")
    blend.add_argument("--share", type=float, required=True, help="the second file's share, 0 to 1")
    blend.add_argument("--out", type=Path, required=True, help="the weights file to write (.safetensors)")
    blend.set_defaults(handler=_blend)


def _register_complete(commands) -> None:
    from completion.inputs import SAMPLERS
    from completion.methods import DEFAULT_METHOD, METHODS

    complete = commands.add_parser(
        "complete",
        help="complete a vehicle's partial cloud from a file (.npy, .ply, .pcd, KITTI .bin)",
        description="Reads a cropped cloud of one vehicle, predicts its missing region and writes "
        "the input points followed by the prediction (.npy, .ply or .pcd).",
    )
    complete.add_argument("input", type=Path, help="the vehicle's points, metres")
    complete.add_argument("--out", type=Path, required=True)
    complete.add_argument(
        "--yaw", type=float, default=0.0, help="the vehicle's heading in the file's frame, radians"
    )
    complete.add_argument(
        "--align",
        action="store_true",
        help="refine --yaw by the partial's own fitted footprint (by at most 10 degrees): for a heading "
        "known only to a few degrees, a detector's box; the completion mirrors about the vehicle's axis",
    )
    complete.add_argument("--method", choices=METHODS, default=DEFAULT_METHOD)
    complete.add_argument(
        "--sensor",
        type=float,
        nargs=3,
        default=None,
        metavar=("X", "Y", "Z"),
        help="the sensor's position in the file's frame, metres (default: the origin for a KITTI .bin, "
        "else unknown); no predicted point then lies where the scan saw through",
    )
    complete.add_argument(
        "--ground",
        type=float,
        default=None,
        help="the ground's height in the file's frame, metres: no predicted point lies below it, and the "
        "returns less than 5 cm above it are the road's, left out of the completion (without it, the "
        "height --scan's road shows, else a dense layer at the cloud's very bottom)",
    )
    complete.add_argument(
        "--scan",
        type=Path,
        default=None,
        metavar="FILE",
        help="the scan's other returns around the vehicle (not the vehicle's own), same frame and formats "
        "as the input (needs the sensor): no predicted point lies where they saw through, and without "
        "--ground the road among them gives the ground's height",
    )
    complete.add_argument(
        "--top-elevation",
        type=float,
        default=None,
        metavar="DEG",
        help="the sensor's highest beam above the horizontal, degrees (KITTI's HDL-64E: 2; needs "
        "the sensor): a car's top seen there may be the field of view's cut, not its roof",
    )
    complete.add_argument(
        "--sampler", choices=SAMPLERS, default=None, help="default: the one the weights were trained with"
    )
    complete.add_argument(
        "--weights", type=Path, default=None, help="weights file (default: the shipped ones)"
    )
    complete.set_defaults(handler=_complete)


def _run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from experiments.study import StudyConfig, load_config, run_study, study_tasks

    try:
        config = load_config(args.config) if args.config is not None else StudyConfig()
        out = args.out or Path("runs") / time.strftime("%Y%m%d-%H%M%S")
        start = time.perf_counter()
        with tqdm(
            total=study_tasks(config),
            unit="step",
            desc="study",
            bar_format="{l_bar}{bar}| {n:.1f}/{total} [{elapsed}<{remaining}]",
            file=sys.stderr,
        ) as bar:
            # fractional steps (1 / targets) add up to a hair past the total in floating point
            report = run_study(config, out, progress=lambda step: bar.update(min(step, bar.total - bar.n)))
    except ValueError as error:
        return _error(error)
    except OSError as error:
        return _error(f"cannot write the run: {error}")
    print(f"study finished in {time.perf_counter() - start:.0f} s\nreport: {report}")
    if (out / "recording.rrd").exists():
        print(f"recording: {out / 'recording.rrd'} (occbench view {out})")
    return 0


def _register_run(commands) -> None:
    run = commands.add_parser(
        "run",
        help="the paper's study end to end: tables, figures, clearance check, Rerun recording",
        description="With no arguments: the three situations on the SUMO road, three targets each, five "
        "densities, PF-Net with the original IFPS and with Cell-IFPS, and the baselines.",
    )
    run.add_argument("--config", type=Path, default=None, help="a study TOML ([study] table)")
    run.add_argument("--out", type=Path, default=None, help="the run folder (default: runs/<date-time>)")
    run.set_defaults(handler=_run)


def _sweep(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from experiments.sweep import load_sweep, run_sweep

    try:
        config = load_sweep(args.config)
        out = args.out or Path("sweeps") / args.config.stem
        with tqdm(total=len(config.points()), unit="run", desc="sweep", file=sys.stderr) as bar:
            made = run_sweep(config, out, executor=args.executor, address=args.address, progress=bar.update)
    except (ValueError, ImportError) as error:
        return _error(error)
    print(f"{out / 'results.parquet'}: {len(config.points())} runs, {made} executed now")
    return 0


def _register_sweep(commands) -> None:
    from lidar.executors import EXECUTORS

    sweep = commands.add_parser(
        "sweep",
        help="run a grid of studies in parallel, appending to results.parquet; resumes after a kill",
    )
    sweep.add_argument("config", type=Path, help="a sweep TOML ([sweep] table)")
    sweep.add_argument(
        "--out", type=Path, default=None, help="the sweep folder (default: sweeps/<config name>)"
    )
    sweep.add_argument("--executor", choices=EXECUTORS, default="local")
    sweep.add_argument("--address", default=None, help="a Ray cluster's address (default: start a local one)")
    sweep.set_defaults(handler=_sweep)


def _regress(args: argparse.Namespace) -> int:
    from completion.api import DEFAULT_WEIGHTS
    from experiments import regression
    from storage.atomic import check_writable

    if args.write_baseline and args.baseline is None:
        # the default is the copy installed with the package: a record written there is lost on
        # the next install and never reaches the repository
        return _error(
            "--write-baseline needs --baseline FILE (the repository's is "
            "experiments/baselines/regress_default.json; the default points into the installed package)"
        )
    try:
        if args.write_baseline:
            check_writable(args.baseline, "the baseline")  # before minutes of measuring
            config = regression.RegressConfig()
            bins = regression.measure(config, args.weights)
            path = regression.write_baseline(args.baseline, config, bins, args.weights or DEFAULT_WEIGHTS)
            print(f"wrote {path}")
            return 0
        passed, table = regression.regress(args.baseline or regression.DEFAULT_BASELINE, args.weights)
    except ValueError as error:
        return _error(error)
    print(table)
    print("\nregression gate: " + ("passed" if passed else "FAILED"))
    return 0 if passed else 1


def _register_regress(commands) -> None:
    regress = commands.add_parser(
        "regress",
        help="compare PF-Net's and the default completion's errors and footprints per occlusion bin "
        "with a committed baseline; fail if worse",
    )
    regress.add_argument(
        "--baseline",
        type=Path,
        default=None,
        help="the baseline JSON (default: the one shipped with the package; --write-baseline needs it)",
    )
    regress.add_argument("--weights", type=Path, default=None, help="weights to check (default: shipped)")
    regress.add_argument("--write-baseline", action="store_true", help="record the current figures instead")
    regress.set_defaults(handler=_regress)


def _report(args: argparse.Namespace) -> int:
    from experiments.report import build_report

    try:
        print(f"report: {build_report(args.run)}")
    except ValueError as error:
        return _error(error)
    return 0


def _register_report(commands) -> None:
    report = commands.add_parser("report", help="rebuild a run's tables and figures from results.parquet")
    report.add_argument("run", type=Path, help="a run folder")
    report.set_defaults(handler=_report)


def _recording_of(target: Path) -> Path:
    """The recording a `view` target names: an .rrd file, a run folder's recording.rrd, or
    the one recording of a recorded sweep; ValueError listing a sweep's runs to pick from."""
    if not target.is_dir():
        return target
    if (target / "recording.rrd").exists() or not (target / "sweep.json").exists():
        return target / "recording.rrd"
    runs = sorted((target / "recordings").glob("*.rrd"))
    if len(runs) == 1:
        return runs[0]
    if not runs:
        raise ValueError(f"{target} is a sweep without recordings: set record = true in its [sweep] table")
    listing = "\n".join(f"  occbench view {run}" for run in runs)
    raise ValueError(f"{target} is a sweep of {len(runs)} recorded runs; pick one:\n{listing}")


def _check_recording(rerun: str, target: Path) -> int:
    import subprocess

    done = subprocess.run([rerun, "rrd", "verify", str(target)], capture_output=True, text=True)
    if done.returncode != 0:  # rerun names the file, then says how many errors: keep the first
        said = [line for line in (done.stdout + done.stderr).splitlines() if line.strip()]
        reason = said[0].split(": ", 1)[-1] if said else f"rerun rrd verify exited {done.returncode}"
        return _error(f"{target}: not a readable recording ({reason})")
    listing = subprocess.run([rerun, "rrd", "print", str(target)], capture_output=True, text=True)
    logged = [
        line for line in listing.stdout.splitlines() if " - data columns: " in line and " - /__" not in line
    ]
    if not logged:  # verify accepts a file that holds nothing but the recording's properties
        return _error(f"{target} holds no logged data")
    return 0


def _view(args: argparse.Namespace) -> int:
    import subprocess

    from experiments.viewer import rerun_command, screenshot, serve_web

    try:
        target = _recording_of(args.target)
        if not target.is_file():
            return _error(f"no recording at {target}")
        if target.stat().st_size == 0:
            return _error(f"{target} is empty: not a recording")
        if args.screenshot is not None and not args.screenshot.parent.is_dir():
            return _error(f"cannot write {args.screenshot}: its folder does not exist")
        rerun = rerun_command()
        if args.check:
            return _check_recording(rerun, target)
        if args.screenshot is not None:
            with serve_web(target) as url:
                path = screenshot(
                    url, args.screenshot, width=args.size[0], height=args.size[1], wait_s=args.wait
                )
            print(f"wrote {path}")
            return 0
        if args.web:
            try:
                with serve_web(target, web_port=args.port) as url:
                    print(f"serving {target}: open {url} (Ctrl-C stops)", flush=True)
                    while True:
                        time.sleep(3600)
            except KeyboardInterrupt:  # the way to stop serving, not an interruption
                print("stopped serving", file=sys.stderr)
                return 0
    except ValueError as error:
        return _error(error)
    try:
        return subprocess.call([rerun, str(target)])
    except OSError as error:
        return _error(f"cannot start the Rerun viewer ({error})")


def _register_view(commands) -> None:
    view = commands.add_parser(
        "view",
        help="open a run's recording in the Rerun viewer, native or in a browser",
        description="Opens the recording in the native Rerun viewer; --web serves it to the web "
        "viewer instead (for machines without a GPU), --screenshot writes a PNG of the web viewer "
        "rendered by headless Chromium.",
    )
    view.add_argument("target", type=Path, help="a run folder, a recorded sweep folder or an .rrd file")
    view.add_argument("--check", action="store_true", help="only verify that the recording loads")
    view.add_argument("--web", action="store_true", help="serve the web viewer and print its address")
    view.add_argument("--port", type=_positive_int, default=9090, help="the web viewer's HTTP port (--web)")
    view.add_argument("--screenshot", type=Path, default=None, help="write a PNG of the web viewer")
    view.add_argument(
        "--wait",
        type=_positive_float,
        default=90.0,
        help="seconds to let the recording load before the screenshot",
    )
    view.add_argument(
        "--size",
        type=_positive_int,
        nargs=2,
        default=[1600, 1000],
        metavar=("W", "H"),
        help="screenshot pixels",
    )
    view.set_defaults(handler=_view)


def build_parser() -> argparse.ArgumentParser:
    """Every command, registered by the function beside its handler (nothing heavy imported)."""
    parser = argparse.ArgumentParser(prog="occbench", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    bench = commands.add_parser("bench", help="benchmarks that print ratios measured side by side")
    benches = bench.add_subparsers(dest="bench", required=True, metavar="BENCHMARK")
    _register_bench_sampling(benches)
    _register_bench_lidar(benches)
    _register_bench_completion(benches)
    _register_bench_shapes(benches)
    _register_scene(commands)
    _register_vehicles(commands)
    _register_scan(commands)
    _register_dataset(commands)
    _register_train(commands)
    _register_blend(commands)
    _register_complete(commands)
    _register_run(commands)
    _register_sweep(commands)
    _register_regress(commands)
    _register_report(commands)
    _register_view(commands)
    return parser


def _stopped(signum, frame) -> None:
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # SIGTERM stops a command as Ctrl-C does: the long commands record what is finished and
    # take their workers with them (lidar.executors) on the way out
    previous = signal.signal(signal.SIGTERM, _stopped)
    try:
        return args.handler(args)
    except KeyboardInterrupt:
        print(
            "occbench: stopped; what was finished is kept, and the same command goes on from there",
            file=sys.stderr,
        )
        return 130
    except BrokenPipeError:
        # `occbench ... | head` ends quietly, as other command-line tools do. (Letting SIGPIPE
        # end the process would also end it when a worker or multiprocessing's tracker dies.)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except ValueError as error:  # a user's mistake that a handler did not word itself
        return _error(error)
    except OSError as error:  # a file that cannot be written or read: read-only, full, a folder
        return _error(f"{error.filename}: {error.strerror}" if error.filename else error)
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
