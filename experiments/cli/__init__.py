"""The `occbench` console script: argparse subcommands over the Python API.

Each command is registered and handled in the module of its group: `bench` (bench sampling,
lidar, completion, shapes), `scene` (scene, vehicles), `scans` (scan, dataset), `training`
(train, blend), `complete`, `studies` (run, sweep, regress, report) and `view`; `arguments`
holds what they share (the error line, the argument types). None imports anything heavy
before its command runs."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Sequence

from experiments.cli.arguments import user_error
from experiments.cli.bench import (
    register_bench_completion,
    register_bench_lidar,
    register_bench_sampling,
    register_bench_shapes,
)
from experiments.cli.complete import register_complete
from experiments.cli.scans import register_dataset, register_scan
from experiments.cli.scene import register_scene, register_vehicles
from experiments.cli.studies import register_regress, register_report, register_run, register_sweep
from experiments.cli.training import register_blend, register_train
from experiments.cli.view import register_view

DESCRIPTION = "The occbench commands: argparse subcommands over the Python API."


def build_parser() -> argparse.ArgumentParser:
    """Every command, registered by the function beside its handler (nothing heavy imported)."""
    parser = argparse.ArgumentParser(prog="occbench", description=DESCRIPTION)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    bench = commands.add_parser("bench", help="benchmarks that print ratios measured side by side")
    benches = bench.add_subparsers(dest="bench", required=True, metavar="BENCHMARK")
    register_bench_sampling(benches)
    register_bench_lidar(benches)
    register_bench_completion(benches)
    register_bench_shapes(benches)
    register_scene(commands)
    register_vehicles(commands)
    register_scan(commands)
    register_dataset(commands)
    register_train(commands)
    register_blend(commands)
    register_complete(commands)
    register_run(commands)
    register_sweep(commands)
    register_regress(commands)
    register_report(commands)
    register_view(commands)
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
        return user_error(error)
    except OSError as error:  # a file that cannot be written or read: read-only, full, a folder
        return user_error(f"{error.filename}: {error.strerror}" if error.filename else error)
    finally:
        signal.signal(signal.SIGTERM, previous)
