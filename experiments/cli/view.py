"""`occbench view`: a run's Rerun recording opened or shot."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from experiments.cli.arguments import positive_float, positive_int, user_error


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
        return user_error(f"{target}: not a readable recording ({reason})")
    listing = subprocess.run([rerun, "rrd", "print", str(target)], capture_output=True, text=True)
    logged = [
        line for line in listing.stdout.splitlines() if " - data columns: " in line and " - /__" not in line
    ]
    if not logged:  # verify accepts a file that holds nothing but the recording's properties
        return user_error(f"{target} holds no logged data")
    return 0


def _view(args: argparse.Namespace) -> int:
    import subprocess

    from experiments.viewer import rerun_command, screenshot, serve_web

    try:
        target = _recording_of(args.target)
        if not target.is_file():
            return user_error(f"no recording at {target}")
        if target.stat().st_size == 0:
            return user_error(f"{target} is empty: not a recording")
        if args.screenshot is not None and not args.screenshot.parent.is_dir():
            return user_error(f"cannot write {args.screenshot}: its folder does not exist")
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
        return user_error(error)
    try:
        return subprocess.call([rerun, str(target)])
    except OSError as error:
        return user_error(f"cannot start the Rerun viewer ({error})")


def register_view(commands) -> None:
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
    view.add_argument("--port", type=positive_int, default=9090, help="the web viewer's HTTP port (--web)")
    view.add_argument("--screenshot", type=Path, default=None, help="write a PNG of the web viewer")
    view.add_argument(
        "--wait",
        type=positive_float,
        default=90.0,
        help="seconds to let the recording load before the screenshot",
    )
    view.add_argument(
        "--size",
        type=positive_int,
        nargs=2,
        default=[1600, 1000],
        metavar=("W", "H"),
        help="screenshot pixels",
    )
    view.set_defaults(handler=_view)
