"""The `occbench` console script: argparse subcommands over the Python API."""

from __future__ import annotations

import argparse
import sys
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
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
