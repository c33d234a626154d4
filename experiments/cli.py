"""The `occbench` console script: argparse subcommands over the Python API."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _bench_sampling(args: argparse.Namespace) -> int:
    from experiments import sampling_benchmark as bench

    if args.json is not None and not args.json.parent.is_dir():
        print(f"occbench: error: the folder for --json does not exist: {args.json.parent}", file=sys.stderr)
        return 2
    try:
        report = bench.run_sampling_benchmark(
            sizes=args.sizes,
            shapes=args.shapes,
            methods=args.methods,
            repeats=args.repeats,
            progress=lambda what: print(f"timing {what} ...", file=sys.stderr, flush=True),
        )
    except ValueError as error:
        print(f"occbench: error: {error}", file=sys.stderr)
        return 2
    print(bench.format_report(report))
    if args.json is not None:
        bench.write_json(report, args.json)
        print(f"wrote {args.json}")
    return 0


def _bench_lidar(args: argparse.Namespace) -> int:
    from experiments import lidar_benchmark as bench

    try:
        rows = bench.run_lidar_benchmark(
            sensor_name=args.sensor, casters=args.casters, repeats=args.repeats,
            progress=lambda what: print(f"timing {what} ...", file=sys.stderr, flush=True),
        )  # fmt: skip
    except (ValueError, ImportError) as error:
        print(f"occbench: error: {error}", file=sys.stderr)
        return 2
    print(bench.format_report(rows, args.sensor))
    return 0


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text}")
    return value


def _scene(args: argparse.Namespace) -> int:
    from scene.generate import make_scenario
    from scene.plot import plot_top_view
    from scene.scenario_file import save_scenario

    for target in (args.out, args.plot):
        if target is not None and not target.parent.is_dir():
            print(f"occbench: error: cannot write {target}: its folder does not exist", file=sys.stderr)
            return 2
    try:
        scenario = make_scenario(args.backend, args.situation, seed=args.seed, duration=args.duration)
    except ValueError as error:
        print(f"occbench: error: {error}", file=sys.stderr)
        return 2
    first = scenario.frames[0]
    print(f"{scenario.backend} {args.situation} seed {scenario.seed}: {len(scenario.frames)} frames, "
          f"{scenario.frames[-1].time:.2f} s")  # fmt: skip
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
        print(f"occbench: error: cannot write the output: {error}", file=sys.stderr)
        return 2
    return 0


def _vehicles(args: argparse.Namespace) -> int:
    from scene.vehicles import export_vehicles

    try:
        files = export_vehicles(args.out, args.count, args.seed)
    except ValueError as error:
        print(f"occbench: error: {error}", file=sys.stderr)
        return 2
    for path in files:
        print(f"wrote {path}")
    return 0


def _scan(args: argparse.Namespace) -> int:
    from lidar.scan_file import save_arrays, scan_frame
    from scene.scenario_file import load_scenario

    if not args.out.parent.is_dir():
        print(f"occbench: error: cannot write {args.out}: its folder does not exist", file=sys.stderr)
        return 2
    try:
        arrays = scan_frame(load_scenario(args.scene), args.frame, args.sensor, args.density, seed=args.seed)
    except ValueError as error:
        print(f"occbench: error: {error}", file=sys.stderr)
        return 2
    for vid in arrays["targets"]:
        print(f"  {vid:<14} {args.density} points, occlusion {float(arrays[f'{vid}/occlusion']):.2f}")
    try:
        print(f"wrote {save_arrays(arrays, args.out)}")
    except OSError as error:
        print(f"occbench: error: cannot write the output: {error}", file=sys.stderr)
        return 2
    return 0


def _dataset(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from lidar.dataset import DatasetConfig, make_dataset

    try:
        config = DatasetConfig(samples=args.samples, seed=args.seed, shard_size=args.shard_size,
                               points=args.points, vehicles=args.vehicles, caster=args.caster)  # fmt: skip
        start = time.perf_counter()
        with tqdm(total=args.samples, unit="sample", desc="dataset", file=sys.stderr) as bar:
            made = make_dataset(config, args.out, workers=args.workers, progress=bar.update)
        seconds = time.perf_counter() - start
    except (ValueError, ImportError) as error:
        print(f"occbench: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"occbench: error: cannot write the dataset: {error}", file=sys.stderr)
        return 2
    print(f"{args.out}: {args.samples} samples in {config.shards} shards; made {made} of them now "
          f"in {seconds:.1f} s ({made / max(seconds, 1e-9):.1f} samples/s)")  # fmt: skip
    return 0


def build_parser() -> argparse.ArgumentParser:
    from experiments.benchmark_clouds import SHAPES
    from experiments.sampling_benchmark import SIZES

    parser = argparse.ArgumentParser(prog="occbench", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    bench = commands.add_parser("bench", help="benchmarks that print ratios measured side by side")
    benches = bench.add_subparsers(dest="bench", required=True, metavar="BENCHMARK")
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
    sampling.add_argument("--json", type=Path, default=None, help="also write the figures to this JSON file")
    sampling.set_defaults(handler=_bench_sampling)

    from lidar.sensors import PRESETS
    from lidar.world import CASTERS

    lidar = benches.add_parser(
        "lidar",
        help="time scanning a frame's targets against a whole revolution",
        description="Casts one frame of each situation twice, alternately: every ray of one "
        "revolution, and only the rays that point at a target; checks the targets' returns agree.",
    )
    lidar.add_argument("--sensor", choices=sorted(PRESETS), default="hdl64")
    lidar.add_argument("--casters", nargs="+", choices=CASTERS, default=None,
                       help="ray casters to time (default: all installed)")  # fmt: skip
    lidar.add_argument("--repeats", type=_positive_int, default=7, help="timed runs per scan (median)")
    lidar.set_defaults(handler=_bench_lidar)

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

    vehicles = commands.add_parser(
        "vehicles", help="export generated vehicle meshes (PLY) and a contact sheet (PNG)"
    )
    vehicles.add_argument("--out", type=Path, required=True, help="an existing folder")
    vehicles.add_argument("--count", type=_positive_int, default=10)
    vehicles.add_argument("--seed", type=int, default=0)
    vehicles.set_defaults(handler=_vehicles)

    scan = commands.add_parser(
        "scan", help="scan a scenario frame and write every target's partial cloud and ground truth"
    )
    scan.add_argument("--scene", type=Path, required=True, help="a scenario JSON (occbench scene --out)")
    scan.add_argument("--frame", type=int, default=0)
    scan.add_argument("--sensor", choices=sorted(PRESETS), default="hdl64")
    scan.add_argument("--density", type=_positive_int, default=2048, help="points per target")
    scan.add_argument("--seed", type=int, default=0)
    scan.add_argument("--out", type=Path, required=True, help="the .npz to write")
    scan.set_defaults(handler=_scan)

    from lidar.dataset import VEHICLE_SETS

    dataset = commands.add_parser(
        "dataset",
        help="make training data: random vehicles scanned from random viewpoints",
        description="Writes shards of partial clouds with their missing-region and complete ground "
        "truth, in the vehicle frame, and a manifest. Run it again on the same folder to resume.",
    )
    dataset.add_argument("--samples", type=_positive_int, required=True)
    dataset.add_argument("--out", type=Path, required=True, help="the dataset folder (made if missing)")
    dataset.add_argument("--seed", type=int, default=0)
    dataset.add_argument("--shard-size", type=_positive_int, default=256, help="samples per shard")
    dataset.add_argument("--points", type=_positive_int, default=2048, help="partial points per sample")
    dataset.add_argument("--vehicles", choices=VEHICLE_SETS, default="procedural",
                         help="generated cars, or the sumo-data meshes (a held-out set)")  # fmt: skip
    dataset.add_argument("--caster", choices=CASTERS, default="pybullet")
    dataset.add_argument("--workers", type=_positive_int, default=None, help="processes (default: cores)")
    dataset.set_defaults(handler=_dataset)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    if hasattr(signal, "SIGPIPE"):  # `occbench ... | head` ends quietly, as other command-line tools do
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    args = build_parser().parse_args(argv)
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
