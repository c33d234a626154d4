"""`occbench bench sampling | lidar | completion | shapes`: the benchmarks that print ratios measured
side by side."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from experiments.cli.arguments import positive_int, user_error


def _bench_sampling(args: argparse.Namespace) -> int:
    # Before torch and Open3D load their OpenMP runtimes: their idle worker threads then sleep
    # instead of spinning on the core the methods are timed on (spinning, they made every
    # method 30-75% slower here, and by different amounts).
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    from experiments import sampling_benchmark as bench

    if args.json is not None and not args.json.parent.is_dir():
        return user_error(f"the folder for --json does not exist: {args.json.parent}")
    try:
        report = bench.run_sampling_benchmark(
            sizes=args.sizes,
            shapes=args.shapes,
            methods=args.methods,
            repeats=args.repeats,
            seed=args.seed,
            clouds=args.clouds,
            batch_vehicles=args.batch,
            phases=args.phases,
            progress=lambda what: print(f"timing {what} ...", file=sys.stderr, flush=True),
        )
    except ValueError as error:
        return user_error(error)
    print(bench.format_report(report))
    if args.json is not None:
        bench.write_json(report, args.json)
        print(f"wrote {args.json}")
    return 0


def register_bench_sampling(benches) -> None:
    from experiments.benchmark_clouds import SHAPES, SIZES

    sampling = benches.add_parser(
        "sampling",
        help="time the paper's n -> 1024 -> 512 downsampling for every sampler",
        description="Times cell_ifps, ifps, PF-Net's own IFPS and, where installed, fpsample and "
        "Open3D on LiDAR-like car scans and box surfaces, on one core, alternating the methods.",
    )
    sampling.add_argument("--sizes", type=positive_int, nargs="+", default=list(SIZES), help="cloud sizes n")
    sampling.add_argument("--shapes", nargs="+", default=["car_scan", "box_surface"], choices=sorted(SHAPES))
    sampling.add_argument(
        "--methods", nargs="+", default=None, help="methods to run (default: all available)"
    )
    sampling.add_argument("--repeats", type=positive_int, default=21, help="timed runs per method (median)")
    sampling.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the generated clouds (the scan's rings and the box's points move with it, "
        "and so do the size search's passes and the quality ratios)",
    )
    sampling.add_argument(
        "--clouds",
        type=positive_int,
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
    sampling.add_argument(
        "--phases",
        action="store_true",
        help="then show where cell_ifps's time goes: each phase's median on both stages, going round "
        "8 clouds of each shape and size and on one",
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
        return user_error(error)
    print(bench.format_report(rows, args.sensor))
    return 0


def register_bench_lidar(benches) -> None:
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
    lidar.add_argument("--repeats", type=positive_int, default=7, help="timed runs per scan (median)")
    lidar.set_defaults(handler=_bench_lidar)


def _real_meshes(args: argparse.Namespace) -> list[str] | None:
    """The mesh ids of --real-meshes (files or ids, scene.vehicles.mesh_id_for), the files'
    axes and unit as --real-up, --real-forward and --real-unit declare them; None: the
    built-in set."""
    declared = {"up": args.real_up, "forward": args.real_forward, "unit": args.real_unit}
    files = [Path(g).is_file() for g in args.real_meshes or ()]
    # a declaration no file takes would be dropped without a word: a mesh id carries its own
    if any(v not in (None, "auto") for v in declared.values()) and not any(files):
        given = "" if args.real_meshes is None else f"; none of {' '.join(args.real_meshes)} is a file"
        raise ValueError(
            f"--real-up, --real-forward and --real-unit declare the files of --real-meshes{given}"
        )
    if args.real_meshes is None:
        return None
    from scene.vehicles import mesh_id_for

    return [
        mesh_id_for(g, **declared) if f else mesh_id_for(g)
        for g, f in zip(args.real_meshes, files, strict=True)
    ]


def _unit(text: str) -> str:
    """--real-unit: "auto" or a positive number of metres per file unit (kept as given, as a mesh
    id writes it)."""
    try:
        if text == "auto" or float(text) > 0:
            return text
    except ValueError:
        pass
    raise argparse.ArgumentTypeError(f"expected auto or a positive number of metres, got {text!r}")


def _add_real_meshes(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--real-meshes",
        nargs="+",
        default=None,
        metavar="MESH",
        help="score these real meshes instead of the ones available here (sumo-data's, "
        "trigger-rally-data's where installed): mesh files (OBJ, PLY, STL, GLB, OFF, AC3D; axes and unit "
        "detected) or mesh ids such as builtin:car-normal",
    )
    for axis, example in (("up", "+y"), ("forward", "-z")):
        parser.add_argument(
            f"--real-{axis}",
            default=None,
            metavar="AXIS",
            help=f"the {axis} axis of the --real-meshes files, e.g. {example} (default: detected)",
        )
    parser.add_argument(
        "--real-unit",
        type=_unit,
        default="auto",
        metavar="METRES",
        help="metres per unit of the --real-meshes files, e.g. 0.01 for centimetres "
        "(default: auto, 1 for a car-sized mesh)",
    )


def _bench_completion(args: argparse.Namespace) -> int:
    from experiments import completion_benchmark as bench

    try:
        real_meshes = _real_meshes(args)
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
            real_meshes=real_meshes,
        )
    except ValueError as error:
        return user_error(error)
    print(bench.format_report(rows, lat, real, real_meshes))
    return 0


def register_bench_completion(benches) -> None:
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
        "--count", type=positive_int, default=16, help="held-out vehicles per density"
    )
    bench_completion.add_argument(
        "--sumo-count", type=positive_int, default=8, help="sumo-data scans per density"
    )
    bench_completion.add_argument("--densities", type=positive_int, nargs="+", default=list(DENSITIES))
    bench_completion.add_argument("--repeats", type=positive_int, default=15)
    bench_completion.add_argument(
        "--real-densities", type=positive_int, nargs="+", default=[2048, 10048], help="of the real-car views"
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
    _add_real_meshes(bench_completion)
    bench_completion.set_defaults(handler=_bench_completion)


def _bench_shapes(args: argparse.Namespace) -> int:
    from experiments import shape_gap

    try:
        rows = shape_gap.shape_gaps(seeds=args.seeds, samples=args.samples, real_meshes=_real_meshes(args))
    except (ValueError, RuntimeError) as error:
        return user_error(error)
    print(shape_gap.format_gaps(rows))
    return 0


def register_bench_shapes(benches) -> None:
    shapes = benches.add_parser(
        "shapes",
        help="Chamfer distance from each real car mesh to its best-fitting procedural car",
        description="Stretches every procedural candidate (each body type, seeds 0..SEEDS-1) to each real "
        "mesh's dimensions and prints the nearest one's Chamfer distance (cm^2).",
    )
    shapes.add_argument("--seeds", type=positive_int, default=6, help="candidates per body type")
    shapes.add_argument("--samples", type=positive_int, default=4096, help="surface points per mesh")
    _add_real_meshes(shapes)
    shapes.set_defaults(handler=_bench_shapes)
