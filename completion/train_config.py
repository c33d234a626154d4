"""What a training run does (`occbench train`'s options), apart from the training itself so
that reading the defaults imports no torch: the command line's help is built from them."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from completion.inputs import check_sampler
from completion.sampling.clouds import check_threads
from storage.atomic import check_writable


def _cuda_available() -> bool:
    import torch

    return torch.cuda.is_available()


# Settings added after checkpoints were already written without them (same_run).
ADDED_AFTER_CHECKPOINTS = ("box_weight", "extent_weight", "extent_short", "strays", "as_inferred")


@dataclass(frozen=True)
class TrainConfig:
    data: Path
    out: Path  # the weights file (.safetensors); the checkpoint goes beside it
    epochs: int = 20
    width: float = 0.125  # PF-Net's channels times this; 1.0 is the authors' model
    unit: float = 0.0  # metres per model unit; 0: each partial's own radius (the paper's)
    batch_size: int = 32
    lr: float = 1e-3  # the authors' 1e-4 suits 201 epochs; a short run needs larger steps
    weight_decay: float = 1e-3  # the authors'
    sampler: str = "cell_ifps"
    seed: int = 0
    val_data: Path | None = None  # another dataset folder; else val_share of data is held out
    val_share: float = 0.05
    threads: int | None = None  # torch threads (default: the cores)
    device: str | None = None  # default: cuda when present, else cpu
    init: Path | None = None  # weights to start the generator from (fine-tuning); same width, any unit
    keep_epochs: bool = False  # also write every epoch's weights, <out stem>.epoch<N>.safetensors
    # weight of the scan-consistency loss (completion.losses.scan_loss: points below the ground
    # or where the partial's rays went through, normalised units squared); 0: the paper's losses.
    # 1.0 raised both validation errors by 30-40% in a fine-tuning epoch; 0.1 left them as
    # without it (docs/history/training.md, "The scan-consistency loss, fine-tuned")
    scan_weight: float = 0.1
    # weight of the box loss (completion.losses.box_loss: detail points outside the true
    # vehicle's box, normalised units squared); 0: none
    box_weight: float = 0.0
    # weight of the extent loss (completion.losses.extent_loss: how far the ends of partial +
    # detail points along x and y lie from the true box's, either way, normalised units
    # squared); 0: none
    extent_weight: float = 0.0
    # how many times more an end the extent loss finds short costs than one past the true end
    extent_short: float = 1.0
    # the encoder sees the partial with its mirror image (PFNetConfig.mirror_input); the scan
    # loss reads the encoder's largest input as the scan's returns, which mirrored points are
    # not, so such a run trains with scan_weight 0
    mirror_input: bool = False
    # the weights whose prediction places a mirror-input run's mirror planes, as at inference
    # (completion.train.mirror_planes); None: the shipped PF-Net
    plane_weights: Path | None = None
    # the share of partials given a few stray returns (completion.augment.training_strays),
    # training and validation alike, and whether each partial is what the completion would
    # give the model (completion.augment.as_inferred: lone returns and the road left out)
    strays: float = 0.0
    as_inferred: bool = False

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 2:
            raise ValueError(f"need epochs >= 1 and batch_size >= 2, got {self.epochs} and {self.batch_size}")
        check_sampler(self.sampler)
        if not 0 < self.val_share < 1:
            raise ValueError(f"val_share must lie in (0, 1), got {self.val_share}")
        if not (math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"lr must be a finite positive number, got {self.lr}")
        for name in ("scan_weight", "box_weight", "extent_weight"):
            weight = getattr(self, name)
            if not (math.isfinite(weight) and weight >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {weight}")
        if not (math.isfinite(self.strays) and 0 <= self.strays <= 1):
            raise ValueError(f"strays must be a share from 0 to 1, got {self.strays}")
        if not (math.isfinite(self.extent_short) and self.extent_short > 0):
            raise ValueError(f"extent_short must be a finite number > 0, got {self.extent_short}")
        if self.mirror_input and self.scan_weight > 0:
            raise ValueError(
                "mirror_input trains without the scan-consistency loss (the mirror image's points are "
                f"no returns of the scan): pass scan_weight 0, got {self.scan_weight}"
            )
        if self.mirror_input and self.extent_weight > 0:
            raise ValueError(
                "mirror_input trains without the extent loss (the encoder's largest input, which it "
                "reads as the partial, holds the mirror image too): pass extent_weight 0, got "
                f"{self.extent_weight}"
            )
        if self.threads is not None:
            check_threads(self.threads)
        if self.device is not None and self.device.startswith("cuda") and not _cuda_available():
            raise ValueError(f"device {self.device!r} was asked for, but this torch sees no CUDA device")
        check_writable(self.out, "the weights")

    def summary(self) -> dict:
        return {k: str(v) if isinstance(v, Path) else v for k, v in asdict(self).items()}

    def same_run(self, stored: dict) -> bool:
        """Whether a checkpoint's stored summary is this run: threads and device say where a run
        goes on and keep_epochs what it leaves behind, not what it computes, so a run resumes on
        another machine or core count."""
        where = ("threads", "device", "keep_epochs")
        mine = {k: v for k, v in self.summary().items() if k not in where}
        # a run from before a setting existed trained as its default does
        defaults = {f.name: f.default for f in fields(self) if f.name in ADDED_AFTER_CHECKPOINTS}
        stored = {**defaults, **stored}
        return mine == {k: v for k, v in stored.items() if k not in where}
