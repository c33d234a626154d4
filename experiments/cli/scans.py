"""`occbench scan` and `occbench dataset`: a frame's LiDAR scan with its targets' clouds, and
training sets."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from experiments.cli.arguments import config_default, non_negative_float, positive_int, user_error


def _scan(args: argparse.Namespace) -> int:
    from lidar.scan_file import save_arrays, scan_frame
    from scene.scenario_file import load_scenario

    if not args.out.parent.is_dir():
        return user_error(f"cannot write {args.out}: its folder does not exist")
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
        return user_error(error)
    for vid in arrays["targets"]:
        print(f"  {vid:<14} {args.density} points, occlusion {float(arrays[f'{vid}/occlusion']):.2f}")
    for vid, reason in zip(arrays["skipped"], arrays["skipped_reason"], strict=True):
        print(f"  {vid:<14} skipped: {reason}")
    try:
        print(f"wrote {save_arrays(arrays, args.out)}")
    except OSError as error:
        return user_error(f"cannot write the output: {error}")
    return 0


def register_scan(commands) -> None:
    from lidar.casters import CASTERS
    from lidar.sensors import PRESETS

    scan = commands.add_parser(
        "scan", help="scan a scenario frame and write every target's partial cloud and ground truth"
    )
    scan.add_argument("--scene", type=Path, required=True, help="a scenario JSON (occbench scene --out)")
    scan.add_argument("--frame", type=int, default=0)
    scan.add_argument("--sensor", choices=sorted(PRESETS), default="hdl64")
    scan.add_argument("--density", type=positive_int, default=2048, help="points per target")
    scan.add_argument("--seed", type=int, default=0)
    scan.add_argument("--out", type=Path, required=True, help="the .npz to write")
    scan.add_argument("--caster", choices=CASTERS, default="pybullet", help="ray caster (embree: the extra)")
    scan.add_argument("--targets", nargs="+", default=None, help="car ids to scan (default: every other car)")
    scan.add_argument(
        "--max-distance",
        type=non_negative_float,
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
        return user_error(error)
    except OSError as error:
        return user_error(f"cannot write the dataset: {error}")
    print(
        f"{args.out}: {args.samples} samples in {config.shards} shards; made {made} of them now "
        f"in {seconds:.1f} s ({made / max(seconds, 1e-9):.1f} samples/s)"
    )
    return 0


def register_dataset(commands) -> None:
    from lidar.casters import CASTERS
    from lidar.dataset import VEHICLE_SETS, DatasetConfig
    from lidar.executors import EXECUTORS

    dataset = commands.add_parser(
        "dataset",
        help="make training data: random vehicles scanned from random viewpoints",
        description="Writes shards of partial clouds with their missing-region and complete ground "
        "truth, in the vehicle frame, and a manifest. Run it again on the same folder to resume.",
    )
    dataset.add_argument("--samples", type=positive_int, required=True)
    dataset.add_argument("--out", type=Path, required=True, help="the dataset folder (made if missing)")
    dataset.add_argument("--seed", type=int, default=config_default(DatasetConfig, "seed"))
    dataset.add_argument(
        "--shard-size",
        type=positive_int,
        default=config_default(DatasetConfig, "shard_size"),
        help="samples per shard",
    )
    dataset.add_argument(
        "--points",
        type=positive_int,
        default=config_default(DatasetConfig, "points"),
        help="partial points per sample",
    )
    dataset.add_argument(
        "--vehicles",
        choices=VEHICLE_SETS,
        default=config_default(DatasetConfig, "vehicles"),
        help="generated cars, or the sumo-data meshes (a held-out set)",
    )
    dataset.add_argument("--caster", choices=CASTERS, default=config_default(DatasetConfig, "caster"))
    dataset.add_argument("--workers", type=positive_int, default=None, help="processes (default: cores)")
    dataset.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="local processes, or Ray tasks (pip install 'occbench[ray]'); the folder must be shared",
    )
    dataset.add_argument("--address", default=None, help="a Ray cluster's address (default: a local one)")
    dataset.set_defaults(handler=_dataset)
