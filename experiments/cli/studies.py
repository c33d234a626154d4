"""`occbench run`, `sweep`, `regress` and `report`: the study, its sweeps, the regression gate and the
report of a finished run."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from experiments.cli.arguments import user_error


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
        return user_error(error)
    except OSError as error:
        return user_error(f"cannot write the run: {error}")
    print(f"study finished in {time.perf_counter() - start:.0f} s\nreport: {report}")
    if (out / "recording.rrd").exists():
        print(f"recording: {out / 'recording.rrd'} (occbench view {out})")
    return 0


def register_run(commands) -> None:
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
        return user_error(error)
    print(f"{out / 'results.parquet'}: {len(config.points())} runs, {made} executed now")
    return 0


def register_sweep(commands) -> None:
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
        return user_error(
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
        return user_error(error)
    print(table)
    print("\nregression gate: " + ("passed" if passed else "FAILED"))
    return 0 if passed else 1


def register_regress(commands) -> None:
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
        return user_error(error)
    return 0


def register_report(commands) -> None:
    report = commands.add_parser("report", help="rebuild a run's tables and figures from results.parquet")
    report.add_argument("run", type=Path, help="a run folder")
    report.set_defaults(handler=_report)
