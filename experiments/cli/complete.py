"""`occbench complete`: a user's cloud file completed."""

from __future__ import annotations

import argparse
from pathlib import Path

from experiments.cli.arguments import user_error


def _complete(args: argparse.Namespace) -> int:
    import numpy as np

    from completion import complete
    from completion.cloud_files import read_cloud, write_cloud
    from scene.pose import yaw_matrix

    if not args.out.parent.is_dir():
        return user_error(f"cannot write {args.out}: its folder does not exist")
    if not np.isfinite(args.yaw):
        return user_error(f"--yaw must be a finite angle in radians, got {args.yaw}")
    if args.top_elevation is not None and not abs(args.top_elevation) < 90:
        return user_error(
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
    except ValueError as error:  # the readers' errors name their file
        return user_error(error)
    try:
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
    except ValueError as error:  # what is wrong with the cloud the file holds
        return user_error(f"{args.input}: {error}")
    try:
        write_cloud(args.out, np.concatenate([points, result.missing @ turn.T]))
    except ValueError as error:
        return user_error(error)
    except OSError as error:
        return user_error(f"cannot write the output: {error}")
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


def register_complete(commands) -> None:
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
