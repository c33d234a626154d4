"""`occbench scene` and `occbench vehicles`: a scenario's file and plot, the procedural vehicles' meshes."""

from __future__ import annotations

import argparse
from pathlib import Path

from experiments.cli.arguments import non_negative_float, positive_int, user_error

PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")  # what matplotlib writes from the name


def _scene(args: argparse.Namespace) -> int:
    from scene.generate import make_scenario
    from scene.plot import plot_top_view
    from scene.scenario_file import save_scenario

    for target in (args.out, args.plot):
        if target is not None and not target.parent.is_dir():
            return user_error(f"cannot write {target}: its folder does not exist")
    if args.plot is not None and args.plot.suffix.lower() not in PLOT_SUFFIXES:
        return user_error(
            f"--plot {args.plot}: name a picture file ending in one of {', '.join(PLOT_SUFFIXES)}"
        )
    try:
        scenario = make_scenario(args.backend, args.situation, seed=args.seed, duration=args.duration)
    except ValueError as error:
        return user_error(error)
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
        return user_error(f"cannot write the output: {error}")
    return 0


def register_scene(commands) -> None:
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
    scene.add_argument("--duration", type=non_negative_float, default=10.0, help="seconds to simulate")
    scene.add_argument("--out", type=Path, default=None, help="write the scenario JSON here")
    scene.add_argument("--plot", type=Path, default=None, help="draw the top view to this PNG")
    scene.set_defaults(handler=_scene)


def _vehicles(args: argparse.Namespace) -> int:
    from scene.vehicles import export_vehicles

    try:
        files = export_vehicles(args.out, args.count, args.seed)
    except ValueError as error:
        return user_error(error)
    for path in files:
        print(f"wrote {path}")
    return 0


def register_vehicles(commands) -> None:
    vehicles = commands.add_parser(
        "vehicles", help="export generated vehicle meshes (PLY) and a contact sheet (PNG)"
    )
    vehicles.add_argument("--out", type=Path, required=True, help="an existing folder")
    vehicles.add_argument("--count", type=positive_int, default=10)
    vehicles.add_argument("--seed", type=int, default=0)
    vehicles.set_defaults(handler=_vehicles)
