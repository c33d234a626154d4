"""`occbench train` and `occbench blend`: PF-Net's training, and weights averaged."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from experiments.cli.arguments import config_default, positive_int, user_error


def _train(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from completion.train import TrainConfig, train

    if not args.out.parent.is_dir():
        return user_error(f"cannot write {args.out}: its folder does not exist")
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
        return user_error(error)
    best = summary["best"]
    print(
        f"wrote {args.out}: best epoch {best['epoch']}, validation Pred->GT {best['pred_gt']:.5f}, "
        f"GT->Pred {best['gt_pred']:.5f} (normalised units)"
    )
    return 0


def register_train(commands) -> None:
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
    train.add_argument("--epochs", type=positive_int, default=config_default(TrainConfig, "epochs"))
    train.add_argument(
        "--width",
        type=float,
        default=config_default(TrainConfig, "width"),
        help="channel multiplier (1.0: the authors')",
    )
    train.add_argument(
        "--unit",
        type=float,
        default=config_default(TrainConfig, "unit"),
        help="metres per model unit (0: each partial scaled by its own radius, the paper's way)",
    )
    train.add_argument("--batch-size", type=positive_int, default=config_default(TrainConfig, "batch_size"))
    train.add_argument("--lr", type=float, default=config_default(TrainConfig, "lr"))
    train.add_argument(
        "--scan-weight",
        type=float,
        default=config_default(TrainConfig, "scan_weight"),
        help="weight of the scan-consistency loss (no point below the ground or where the "
        "partial's rays went through); 0: the paper's losses alone",
    )
    train.add_argument(
        "--box-weight",
        type=float,
        default=config_default(TrainConfig, "box_weight"),
        help="weight of the box loss (no detail point outside the true vehicle's box); 0: none",
    )
    train.add_argument(
        "--extent-weight",
        type=float,
        default=config_default(TrainConfig, "extent_weight"),
        help="weight of the extent loss (the ends of partial + prediction along x and y against "
        "the true vehicle's, either way); 0: none",
    )
    train.add_argument(
        "--extent-short",
        type=float,
        default=config_default(TrainConfig, "extent_short"),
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
        default=config_default(TrainConfig, "strays"),
        help="the share of partials (0-1) given a few stray returns, mixed pixels and spray "
        "(completion.augment)",
    )
    train.add_argument(
        "--as-inferred",
        action="store_true",
        help="train on each partial as the completion gives it to the model: lone returns and the "
        "road's layer left out",
    )
    train.add_argument("--sampler", choices=SAMPLERS, default=config_default(TrainConfig, "sampler"))
    train.add_argument("--seed", type=int, default=config_default(TrainConfig, "seed"))
    train.add_argument("--threads", type=positive_int, default=None, help="torch threads (default: cores)")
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


def _blend(args: argparse.Namespace) -> int:
    from completion.weights import blend_weights

    if not args.out.parent.is_dir():
        return user_error(f"cannot write {args.out}: its folder does not exist")
    try:
        blend_weights(args.first, args.second, args.share, args.out)
    except ValueError as error:
        return user_error(error)
    print(f"wrote {args.out}: {1 - args.share:g} x {args.first} + {args.share:g} x {args.second}")
    return 0


def register_blend(commands) -> None:
    blend = commands.add_parser(
        "blend",
        help="average two weights files of one config (a fine-tune and its start, say) into a third",
    )
    blend.add_argument("first", type=Path, help="weights file (its share: 1 - --share)")
    blend.add_argument("second", type=Path, help="weights file of the same config and sampler")
    blend.add_argument("--share", type=float, required=True, help="the second file's share, 0 to 1")
    blend.add_argument("--out", type=Path, required=True, help="the weights file to write (.safetensors)")
    blend.set_defaults(handler=_blend)
